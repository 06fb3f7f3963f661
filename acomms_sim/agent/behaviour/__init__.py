"""Agent behaviours: each agent's decision logic, run as its own SimPy process.

``base.py`` holds the interface (``Behaviour``, ``AgentContext`` and what it delivers);
``paper.py`` the built-in behaviour ``paper``. A scenario picks one per agent
(``agents.behaviour``, ``agents.list[].behaviour``); a plug-in subclasses ``Behaviour``
(docs/extending.md). This file imports nothing, so importing the interface does not import the
paper agent's models.
"""

from __future__ import annotations

__all__: list[str] = []

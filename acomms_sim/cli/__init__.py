"""The ``acomms-sim`` command line: a thin layer of typer commands over the Python API.

Each sub-command lives in its own module of this package and registers itself on ``app``
(``run.py``, ``trace.py``, ``vehicle.py``, ...). Nothing here does work that cannot be called
from Python: commands parse, load, call the API and write.
"""

from __future__ import annotations

from acomms_sim.cli.app import app, main

__all__ = ["app", "main"]

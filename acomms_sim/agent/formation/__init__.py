"""Formation strategies: where on the tracking circle each agent should be.

Pure functions of positions (what one agent knows: its own position, its estimates of the
others, its fix of the target), chosen by name: ``paper_score`` (``scoring.py``) and
``assignment`` (``assignment.py``). Each returns a full ``Assignment`` (every agent's slot as
this agent computes it), so that agreement between agents can be measured.
"""

from acomms_sim.agent.formation.assignment import assign_slots
from acomms_sim.agent.formation.base import Assignment, candidates_on_circle
from acomms_sim.agent.formation.scoring import paper_score

STRATEGIES = {"paper_score": paper_score, "assignment": assign_slots}
"""Strategy name -> ``f(positions, target, radius, **options) -> Assignment``."""

__all__ = ["STRATEGIES", "Assignment", "assign_slots", "candidates_on_circle", "paper_score"]

"""acomms-sim: a discrete-event simulator of acoustic communication between cooperating AUVs.

The public API::

    import acomms_sim
    scenario = acomms_sim.load_scenario("aloha-ring", overrides=["comms.loss.p=0.1"])
    results = acomms_sim.run(scenario, out="runs/aloha")
    results.metrics["comms"]["pdr"]

``import acomms_sim`` does not import matplotlib.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = ["Results", "Scenario", "ScenarioError", "__version__", "load_scenario", "run"]

if TYPE_CHECKING:
    from acomms_sim.runner import Results, run
    from acomms_sim.scenario import Scenario, ScenarioError, load_scenario


def __getattr__(name: str) -> Any:
    # Lazy, so that `import acomms_sim` stays cheap (pydantic and simpy load on first use).
    if name in ("run", "Results"):
        from acomms_sim import runner

        return getattr(runner, name)
    if name in ("load_scenario", "Scenario", "ScenarioError"):
        from acomms_sim import scenario

        return getattr(scenario, name)
    raise AttributeError(f"module 'acomms_sim' has no attribute {name!r}")

"""Scenario files: schema, loading (with located errors) and building a World."""

from acomms_sim.scenario.load import (
    Issue,
    ScenarioError,
    ScenarioWarning,
    bundled_scenarios,
    dump_resolved,
    load,
    load_scenario,
)
from acomms_sim.scenario.schema import Scenario

__all__ = [
    "Issue",
    "Scenario",
    "ScenarioError",
    "ScenarioWarning",
    "bundled_scenarios",
    "dump_resolved",
    "load",
    "load_scenario",
]

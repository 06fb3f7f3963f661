"""Shared helpers: small scenarios built from dicts, run in memory."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from acomms_sim.scenario.schema import Scenario


def scenario(**sections: Any) -> Scenario:
    """A comms-only scenario of static nodes; keyword arguments replace whole sections,
    and ``comms`` is merged into the defaults below."""
    base: dict[str, Any] = {
        "version": 1, "name": "test", "seed": 1, "duration": 10.0,
        "agents": {"count": 3, "vehicle": "static"},
        "formation": {"radius": 10.0},
        "comms": {"byte_rate": 100.0, "broadcast_period": 1.0, "broadcast_phase": 0.0},
    }
    comms = sections.pop("comms", {})
    data = copy.deepcopy(base)
    data.update(sections)
    data["comms"] = {**base["comms"], **comms}
    return Scenario.model_validate(data)


@pytest.fixture
def make_scenario():
    return scenario

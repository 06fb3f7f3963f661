"""``vehicle_info``: the figures behind ``acomms-sim vehicle info``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from acomms_sim.agent.control.lqr import LQRWeights, design_lqr
from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.vehicle_info import vehicle_info


@pytest.fixture(scope="module")
def info():
    return vehicle_info(simulate_speeds=False)


def test_contract_keys_and_json(info):
    assert set(info["top_speed_mps"]) == {"surge", "sway", "heave"}
    assert isinstance(info["settling_time_s"], float)
    assert len(info["poles"]) == 12 and set(info["poles"][0]) == {"re", "im"}
    assert json.loads(json.dumps(info)) == info


def test_poles_are_the_design_models(info):
    poles = np.array([p["re"] + 1j * p["im"] for p in info["poles"]])
    assert np.allclose(np.sort_complex(poles), np.sort_complex(design_lqr(VehicleParams()).poles))
    assert all(p["re"] < 0 for p in info["poles"])
    assert info["slowest_pole_time_constant_s"] == pytest.approx(-1 / poles.real.max())
    assert info["discrete_pole_max_modulus"] < 1.0  # the 20 Hz sampled loop is stable


def test_weight_and_trim_figures(info):
    assert info["in_water_weight_N"] == pytest.approx(31.75 * 9.81 - 998.2 * 0.0193 * 9.81)
    assert sum(info["trim_thrust_N"]) == pytest.approx(info["in_water_weight_N"])
    assert info["trim_thrust_N"][:4] == [0.0, 0.0, 0.0, 0.0]
    assert info["heave_thrust_margin_N"]["up"] == pytest.approx(
        2 * 5.24504 * 9.80665 * (1 + 0.2201 / 0.3705) - info["in_water_weight_N"], rel=1e-6)


def test_a_scenario_change_shows_up():
    heavier = vehicle_info(VehicleParams(mass_kg=33.0), LQRWeights(), simulate_speeds=False)
    assert heavier["in_water_weight_N"] > 122.5
    assert heavier["top_speed_mps"]["heave"] < 0.385

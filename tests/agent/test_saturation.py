"""Far set-points saturate the thrusters: the attitude must survive it."""

from __future__ import annotations

import numpy as np
import pytest

from acomms_sim.agent.control.autopilot import simulate
from acomms_sim.agent.control.lqr import LQRWeights, design_lqr, setpoint
from acomms_sim.agent.dynamics.params import VehicleParams

P = VehicleParams()
X0 = np.r_[0, 0, -10, np.zeros(9)]


@pytest.mark.parametrize(("prioritise", "capsizes"), [(True, False), (False, True)])
def test_a_set_point_100_m_to_port(prioritise, capsizes):
    gains = design_lqr(P, LQRWeights(prioritise_attitude=prioritise))
    res = simulate(X0, setpoint(0, 100, -10, 0), gains, P, 30.0)
    tilt = np.degrees(np.abs(res.x[:, 3:5]).max())
    if capsizes:
        assert tilt > 90
    else:
        assert tilt < 3
        assert np.abs(res.x[:, 2] + 10).max() < 0.5
        speed = np.hypot(*np.diff(res.x[-21:, :2], axis=0).mean(axis=0)) * 20
        assert speed > 0.8  # under way at close to the sway top speed (1.13 m/s)


def test_a_half_turn_astern_holds_roll_and_pitch():
    res = simulate(X0, setpoint(-10, 3, -8, np.pi), design_lqr(P), P, 40.0)
    assert np.degrees(np.abs(res.x[:, 3:5]).max()) < 2
    assert np.abs(res.x[-1, :3] - [-10, 3, -8]).max() < 0.05

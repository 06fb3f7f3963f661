"""The paper's Fig. 3 step (rest -> x = 2 m, y = 1 m) under the default autopilot."""

from __future__ import annotations

import numpy as np
import pytest

from acomms_sim.agent.vehicle_info import settling_time, step_response


@pytest.fixture(scope="module")
def step():
    return step_response()


def test_settles_in_15_to_25_s_like_the_paper(step):
    # The paper reports about 20 s. Band: 2 % of each axis's step (4 cm on x, 2 cm on y).
    assert 15.0 <= step.settling_time_s <= 25.0
    after = step.t >= step.settling_time_s
    assert np.all(np.abs(step.x[after, 0] - 2.0) <= 0.04)
    assert np.all(np.abs(step.x[after, 1] - 1.0) <= 0.02)
    before = step.t < step.settling_time_s
    last_out = (np.abs(step.x[before, 0] - 2.0) > 0.04) | (np.abs(step.x[before, 1] - 1.0) > 0.02)
    assert last_out[-1]  # the sample just before was outside: the first time it stays in


def test_depth_moves_then_returns_and_attitude_stays_small(step):
    z = step.x[:, 2]
    assert np.abs(z).max() > 1e-4  # a transient in depth: the coupling the paper describes
    assert abs(z[-1]) < 1e-5  # and back at depth
    assert np.degrees(np.abs(step.x[:, 3:6]).max()) < 2.0  # small roll/pitch/yaw excursions
    assert np.degrees(np.abs(step.x[:, 3:6]).max(axis=0)).min() > 0.01  # but not none


def test_no_thruster_saturates_in_this_small_step(step):
    from acomms_sim.agent.dynamics.thrusters import load_t200_curve

    c = load_t200_curve()
    assert step.thrust.max() < c.max_forward_N and step.thrust.min() > c.max_reverse_N


def test_settling_time_definition_on_a_hand_made_signal():
    t = np.arange(0, 10.0, 1.0)
    x = np.zeros((10, 12))
    x[:, 0] = [0, 1.0, 1.9, 2.1, 2.05, 1.97, 2.0, 2.03, 2.0, 2.0]  # 2 m step: band 0.04 m
    x[:, 1] = 1.0
    ref = np.r_[2.0, 1.0, np.zeros(10)]
    # last sample outside is t = 4 (|2.05 - 2| = 0.05), so it settles at the next, t = 5
    assert settling_time(t, x, np.zeros(12), ref) == 5.0
    x[-1, 1] = 1.03  # y leaves its 0.02 m band at the end: never settled
    assert settling_time(t, x, np.zeros(12), ref) == float("inf")

"""Top speed per axis: the drag balance solved by hand against the model and the simulation."""

from __future__ import annotations

import numpy as np
import pytest

from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.vehicle_info import (
    autopilot_speeds,
    horizontal_speed,
    simulated_top_speeds,
    steady_speed,
    top_speeds,
)

F_MAX = 5.24504 * 9.80665  # N per T200 at 16 V, 1900 us
F_REV = 4.06948 * 9.80665  # N, 1100 us
W_NET = (31.75 - 998.2 * 0.0193) * 9.81


def quadratic_root(force, d_l, d_q):
    # D_l s + D_q s^2 = F  ->  s = (-D_l + sqrt(D_l^2 + 4 D_q F)) / (2 D_q)
    return (-d_l + np.sqrt(d_l**2 + 4 * d_q * force)) / (2 * d_q)


@pytest.fixture(scope="module")
def speeds():
    return top_speeds(VehicleParams())


def test_surge_is_about_1_1_m_s(speeds):
    # X_u = 0, X_uu = 85.625: 2 F_max = 85.625 u^2.
    assert speeds["surge"] == pytest.approx(np.sqrt(2 * F_MAX / 85.625), rel=1e-9)
    assert speeds["surge"] == pytest.approx(1.10, abs=0.01)
    assert speeds["detail"]["surge_reverse"] == pytest.approx(np.sqrt(2 * F_REV / 85.625))


def test_sway(speeds):
    assert speeds["sway"] == pytest.approx(np.sqrt(2 * F_MAX / 80.0), rel=1e-9)
    assert speeds["detail"]["sway_starboard"] == pytest.approx(np.sqrt(2 * F_REV / 80.0))


def test_heave_up_carries_the_weight_and_is_the_smaller(speeds):
    # Moment-free heave thrust: the rear pair saturated, the front pair at 0.2201/0.3705 of it.
    up = 2 * F_MAX * (1 + 0.2201 / 0.3705) - W_NET
    down = 2 * F_REV * (1 + 0.2201 / 0.3705) + W_NET
    assert speeds["detail"]["heave_up"] == pytest.approx(quadratic_root(up, 50, 150), rel=1e-6)
    assert speeds["detail"]["heave_down"] == pytest.approx(quadratic_root(down, 50, 150),
                                                           rel=1e-6)
    assert speeds["heave"] == speeds["detail"]["heave_up"] == pytest.approx(0.385, abs=0.001)


def test_open_loop_full_thrust_reaches_the_analytic_speeds(speeds):
    sim = simulated_top_speeds(VehicleParams())
    for key, value in speeds["detail"].items():
        assert sim[key] == pytest.approx(value, rel=1e-4), key


def test_the_autopilot_gets_close_to_the_top_surge_speed(speeds):
    got = autopilot_speeds(VehicleParams(), distance_m=50.0, duration=30.0)
    assert got["surge_forward"] == pytest.approx(speeds["surge"], rel=0.05)
    assert got["heave_up"] == pytest.approx(speeds["heave"], rel=0.05)


def test_a_quarter_of_the_surge_drag_would_reach_the_papers_2_2_m_s():
    # docs/vehicle-model.md: X_uu <= 2 F_max / 2.2^2 = 21.25 reconciles the formation claim.
    x_uu = 2 * F_MAX / 2.2**2
    assert x_uu == pytest.approx(21.25, abs=0.01)
    p = VehicleParams(damping_quadratic=np.array([x_uu, 80, 150, 0, 0, 15]))
    assert top_speeds(p)["surge"] == pytest.approx(2.2, rel=1e-9)


def test_fastest_horizontal_direction_crabs_with_both_pairs(speeds):
    p = VehicleParams()
    assert horizontal_speed(p, 0.0) == pytest.approx(speeds["surge"], rel=1e-6)
    assert horizontal_speed(p, np.pi / 2) == pytest.approx(speeds["sway"], rel=1e-6)
    assert horizontal_speed(p, np.pi) == pytest.approx(speeds["detail"]["surge_reverse"],
                                                        rel=1e-6)
    best, direction = speeds["horizontal"]["speed"], speeds["horizontal"]["direction_deg"]
    grid = [horizontal_speed(p, a) for a in np.radians(np.arange(0, 360, 3.0))]
    assert max(grid) <= best + 1e-9 and best > max(speeds["surge"], speeds["sway"])
    # Both pairs cannot saturate together (the sway pair's 10.8 N m yaw moment needs a
    # surge-thrust difference), so it is below the sqrt(u^2 + v^2) of both saturated.
    assert best < np.hypot(speeds["surge"], speeds["sway"])
    assert 0 < direction < 90  # forward and to port: both pairs' strong direction


def test_steady_speed_edge_cases():
    assert steady_speed(-1.0, 1.0, 1.0) == 0.0
    assert steady_speed(10.0, 5.0, 0.0) == 2.0
    assert steady_speed(10.0, 0.0, 0.0) == float("inf")
    assert steady_speed(100.0, 50.0, 150.0) == pytest.approx(quadratic_root(100.0, 50, 150))

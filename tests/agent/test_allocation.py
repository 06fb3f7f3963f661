"""The allocation matrix L reconstructed from the paper's garbled eq. 13."""

from __future__ import annotations

import numpy as np
import pytest

from acomms_sim.agent.control.lqr import design_lqr, trim_thrust
from acomms_sim.agent.dynamics.params import PAPER_ALLOCATION, VehicleParams
from acomms_sim.agent.vehicle_info import max_axis_thrust

L = np.array(PAPER_ALLOCATION)
F_MAX = 5.24504 * 9.80665  # the T200 at 16 V, 1900 us (acoustics.md section 3)
F_REV = -4.06948 * 9.80665  # 1100 us


def test_rank_six_so_every_force_and_moment_can_be_commanded():
    assert L.shape == (6, 8)
    assert np.linalg.matrix_rank(L) == 6


def test_each_column_is_a_thruster_force_and_its_moment_about_the_cb():
    # A thruster along unit d at r gives [d; r x d]: the moment must be perpendicular to d.
    for col in L.T:
        d, moment = col[:3], col[3:]
        assert np.count_nonzero(d) == 1 and np.linalg.norm(d) == 1.0
        assert moment @ d == 0.0


def test_implied_lever_arms_are_mirror_symmetric_about_the_centre_line():
    # From [K, M, N] = r x d: surge (d = x): M = z, N = -y; sway (d = y): K = -z, N = x;
    # heave (d = z): K = y, M = -x.
    y_surge = -L[5, :2]
    z_surge = L[4, :2]
    x_sway = L[5, 2:4]
    z_sway = -L[3, 2:4]
    y_heave, x_heave = L[3, 4:], -L[4, 4:]
    assert y_surge[0] == -y_surge[1] and z_surge[0] == z_surge[1] == 0.0302
    assert z_sway[0] == z_sway[1] == -0.0222 and x_sway.tolist() == [0.5178, -0.3078]
    # 5 rear-port, 6 front-port, 7 front-starboard, 8 rear-starboard
    assert x_heave.tolist() == [-0.2201, 0.3705, 0.3705, -0.2201]
    assert y_heave.tolist() == [0.2169, 0.2046, -0.2046, -0.2169]


def test_trim_carries_the_in_water_weight_with_no_moment():
    p = VehicleParams()
    f = trim_thrust(np.zeros(12), design_lqr(p))
    tau = L @ f
    assert np.allclose(tau, [0, 0, p.in_water_weight_N, 0, 0, 0], atol=1e-9)
    # By hand: f5 = f8 = a, f6 = f7 = b, 2a + 2b = W - B, 0.2201 a = 0.3705 b.
    b = p.in_water_weight_N / 2.0 / (1.0 + 0.3705 / 0.2201)
    a = 0.3705 / 0.2201 * b
    assert f[4:] == pytest.approx([a, b, b, a])
    assert a == pytest.approx(38.4, abs=0.05) and b == pytest.approx(22.8, abs=0.05)


def test_all_four_heave_thrusters_saturated_pitch_the_vehicle():
    # 4 x 51.4 N up gives M = F (2 x 0.2201 - 2 x 0.3705) = -15.5 N m, far more than the
    # surge pair can cancel (2 x 51.4 x 0.0302 = 3.1 N m), hence the moment-free maximum.
    f = np.r_[0, 0, 0, 0, F_MAX, F_MAX, F_MAX, F_MAX]
    assert (L @ f)[4] == pytest.approx(F_MAX * (2 * 0.2201 - 2 * 0.3705))
    assert abs((L @ f)[4]) > 2 * F_MAX * 0.0302


def test_largest_moment_free_heave_force_by_hand():
    p = VehicleParams()
    up, f_up = max_axis_thrust(p, 2, +1.0)
    # rear pair saturated, front pair balancing the pitch moment: f6 + f7 = 2 F 0.2201/0.3705
    thrust_up = 2 * F_MAX * (1 + 0.2201 / 0.3705)
    assert up == pytest.approx(thrust_up - p.in_water_weight_N, rel=1e-6)
    assert np.allclose(L @ f_up, [0, 0, thrust_up, 0, 0, 0], atol=1e-6)
    down, _ = max_axis_thrust(p, 2, -1.0)
    assert down == pytest.approx(-2 * F_REV * (1 + 0.2201 / 0.3705) + p.in_water_weight_N,
                                 rel=1e-6)


@pytest.mark.parametrize(("axis", "sign", "force"), [
    (0, 1.0, 2 * F_MAX), (0, -1.0, -2 * F_REV), (1, 1.0, 2 * F_MAX), (1, -1.0, -2 * F_REV)])
def test_surge_and_sway_maxima_are_both_thrusters_of_the_axis_saturated(axis, sign, force):
    got, f = max_axis_thrust(VehicleParams(), axis, sign)
    assert got == pytest.approx(force, rel=1e-6)
    cols = [0, 1] if axis == 0 else [2, 3]
    assert f[cols] == pytest.approx([sign * force / 2] * 2, rel=1e-6)

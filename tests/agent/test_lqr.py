"""The paper's linearisation (eqs. 14-17), the Riccati gains, and the control law's details."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import solve_continuous_are

from acomms_sim.agent.control.lqr import (
    LQRWeights,
    design_lqr,
    heading_deg_to_yaw,
    linearise,
    lqr_thrust,
    setpoint,
    tracking_error,
    trim_thrust,
    wrap_angle,
)
from acomms_sim.agent.dynamics.params import PAPER_ALLOCATION, VehicleParams

P = VehicleParams()


def test_design_model_is_eqs_14_and_15_with_c_identity():
    a, b = linearise(P)
    m = np.array([31.75, 31.75, 31.75, 2.03, 2.13, 0.7625])
    d_l = np.array([0, 0, 50, 0, 0, 10.0])
    assert np.array_equal(a[:6, :6], np.zeros((6, 6))) and np.array_equal(a[:6, 6:], np.eye(6))
    assert np.allclose(a[6:, 6:], np.diag(-(1.0 + d_l) / m))  # -M^-1 (C + D), C = I
    assert np.array_equal(b[:6], np.zeros((6, 8)))
    assert np.allclose(b[6:], np.array(PAPER_ALLOCATION) / m[:, None])


def test_gains_solve_the_riccati_equation_and_stabilise():
    g = design_lqr(P)
    w = LQRWeights()
    p = solve_continuous_are(g.A, g.B, np.diag(w.q_diag), np.diag(w.r_diag))
    assert np.allclose(g.K, np.diag(1 / np.array(w.r_diag)) @ g.B.T @ p)
    assert g.K.shape == (8, 12)
    assert np.all(g.poles.real < 0)
    closed = np.linalg.eigvals(g.A - g.B @ g.K)
    assert np.allclose(np.sort_complex(g.poles), np.sort_complex(closed))


def test_horizontal_poles_set_by_the_position_to_speed_weight():
    # In the design model surge is m xdd = F - xd; with weights q_x, q_u and R = 1 on each of
    # the two surge thrusters, the two slowest poles are close to -sqrt(q_x / q_u) = -0.224.
    g = design_lqr(P)
    assert g.poles.real.max() == pytest.approx(-np.sqrt(100 / 2000), rel=0.01)


def test_at_the_set_point_the_command_is_the_trim():
    g = design_lqr(P)
    ref = setpoint(3.0, -2.0, -10.0, 1.0)
    assert np.allclose(lqr_thrust(ref, ref, g), trim_thrust(ref, g), atol=1e-12)
    assert lqr_thrust(ref, ref, g, P).shape == (8,)
    with pytest.raises(ValueError, match="different vehicle"):
        lqr_thrust(ref, ref, g, VehicleParams(mass_kg=30.0))


def test_position_error_is_taken_in_yaw_aligned_axes():
    # Facing north (yaw 90 deg) with the set-point 1 m north: the error is 1 m behind the
    # nose, i.e. surge error -1 and no sway error, so the surge thrusters push forward.
    x = setpoint(0.0, 0.0, 0.0, np.pi / 2)
    ref = setpoint(0.0, 1.0, 0.0, np.pi / 2)
    e = tracking_error(x, ref)
    assert e[:3] == pytest.approx([-1.0, 0.0, 0.0], abs=1e-15)
    f = lqr_thrust(x, ref, design_lqr(P))
    assert f[0] > 0 and f[1] > 0
    assert abs(f[2] + f[3]) < 0.1 * (f[0] + f[1])  # hardly any sway


def test_yaw_error_wraps_across_pi():
    x = setpoint(0, 0, 0, np.radians(179.0))
    ref = setpoint(0, 0, 0, np.radians(-179.0))
    assert tracking_error(x, ref)[5] == pytest.approx(np.radians(-2.0))
    g = design_lqr(P)
    # Same command as for the equivalent small error (no 358 deg turn the long way round).
    small = lqr_thrust(setpoint(0, 0, 0, np.radians(-1.0)), setpoint(0, 0, 0, np.radians(1.0)), g)
    big = lqr_thrust(x, ref, g)
    assert np.allclose(small, big, atol=1e-6)


@given(st.floats(-50, 50))
def test_wrap_angle_range(a):
    w = wrap_angle(a)
    assert -np.pi <= w < np.pi
    assert np.isclose(np.cos(w), np.cos(a)) and np.isclose(np.sin(w), np.sin(a), atol=1e-9)


def test_compass_heading_to_yaw():
    assert heading_deg_to_yaw([0, 90, 180, 270]) == pytest.approx(
        [np.pi / 2, 0.0, -np.pi / 2, -np.pi])


def test_batched_control_equals_one_agent_at_a_time():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(6, 12)) * [5, 5, 2, 0.1, 0.1, 3, 0.5, 0.5, 0.2, 0.2, 0.2, 0.5]
    ref = setpoint(rng.normal(size=6) * 5, rng.normal(size=6) * 5, -10.0, rng.normal(size=6))
    g = design_lqr(P)
    batched = lqr_thrust(x, ref, g)
    for i in range(6):
        assert np.allclose(batched[i], lqr_thrust(x[i], ref[i], g))


def test_saturation_priority_keeps_the_attitude_part_and_the_limits():
    g = design_lqr(P)
    x = setpoint(0, 0, -10, 0)
    far = setpoint(0, 100, -10, 0)  # 100 m to port: the sway pair would want kilonewtons
    f = lqr_thrust(x, far, g)
    hi, lo = g.thrust_limits_N
    assert f.max() <= hi + 1e-9 and f.min() >= lo - 1e-9
    assert np.isclose(f, hi).any() or np.isclose(f, lo).any()
    plain = lqr_thrust(x, far, design_lqr(P, LQRWeights(prioritise_attitude=False)))
    assert plain.max() > 10 * hi


def test_weights_are_validated():
    with pytest.raises(ValueError):
        LQRWeights(q_diag=(1.0,) * 11)
    with pytest.raises(ValueError):
        LQRWeights(r_diag=(0.0,) * 8)
    with pytest.raises(ValueError, match="thrusters"):
        design_lqr(P, LQRWeights(r_diag=(1.0,) * 6))

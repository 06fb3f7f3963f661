"""The rigid-body equations: kinematics at known attitudes, force terms, the fast kernel."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.dynamics.rigid_body import (
    coriolis_forces,
    damping_forces,
    euler_rate_matrix,
    kinematics_matrix,
    restoring_forces,
    rhs,
    rotation_matrix,
)

P = VehicleParams()
angles = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0)).filter(
    lambda e: abs(np.cos(e[1])) > 0.05)  # away from the pitch singularity
vectors = arrays(np.float64, 6, elements=st.floats(-3.0, 3.0))


@given(angles)
def test_rotation_is_proper_orthogonal(e):
    r = rotation_matrix(e)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)


@given(angles)
def test_euler_rate_matrix_inverts_to_fossens_closed_form(e):
    # Fossen (2021) eq. 2.42: T^-1 = [[1, 0, -s th], [0, c ph, c th s ph], [0, -s ph, c th c ph]].
    ph, th = e[0], e[1]
    t_inv = np.array([[1, 0, -np.sin(th)],
                      [0, np.cos(ph), np.cos(th) * np.sin(ph)],
                      [0, -np.sin(ph), np.cos(th) * np.cos(ph)]])
    assert np.allclose(euler_rate_matrix(e) @ t_inv, np.eye(3), atol=1e-9)


def test_kinematics_at_yaw_90_deg_sends_surge_north():
    # z up, yaw counter-clockwise from east: at yaw 90 deg the nose points north (+y).
    j = kinematics_matrix([0, 0, 0, 0, 0, np.pi / 2])
    eta_dot = j @ np.array([1.0, 0, 0, 0, 0, 0])
    assert eta_dot[:3] == pytest.approx([0, 1, 0], abs=1e-15)
    assert (j @ np.array([0, 1.0, 0, 0, 0, 0]))[:3] == pytest.approx([-1, 0, 0], abs=1e-15)


def test_kinematics_at_a_known_pitch_and_roll():
    # Pitch +30 deg (nose down in this z-up frame): surge at 1 m/s descends at sin 30 = 0.5.
    j = kinematics_matrix([0, 0, 0, 0, np.radians(30), 0])
    assert (j @ np.r_[1.0, 0, 0, 0, 0, 0])[:3] == pytest.approx([np.sqrt(3) / 2, 0, -0.5])
    # Roll +90 deg: body y (port) points up, body z points to starboard (-y world).
    j = kinematics_matrix([0, 0, 0, np.pi / 2, 0, 0])
    assert (j @ np.r_[0, 1.0, 0, 0, 0, 0])[:3] == pytest.approx([0, 0, 1], abs=1e-15)
    assert (j @ np.r_[0, 0, 1.0, 0, 0, 0])[:3] == pytest.approx([0, -1, 0], abs=1e-15)
    # Pitched 30 deg, a yaw rate turns into psi_dot = r / cos(theta).
    j = kinematics_matrix([0, 0, 0, 0, np.radians(30), 0])
    assert (j @ np.r_[0, 0, 0, 0, 0, 1.0])[5] == pytest.approx(1 / np.cos(np.radians(30)))


def test_restoring_force_level_is_the_in_water_weight_down():
    g = restoring_forces(np.zeros(6), P)
    assert g == pytest.approx([0, 0, -(31.75 - 998.2 * 0.0193) * 9.81, 0, 0, 0])
    # Pitched 90 deg nose down the net weight pulls along body +x.
    g = restoring_forces([0, 0, 0, 0, np.pi / 2, 0], P)
    assert g[:3] == pytest.approx([P.in_water_weight_N, 0, 0], abs=1e-9)


def test_damping_is_linear_plus_quadratic():
    nu = np.array([1.0, -0.5, 0.2, 0.0, 0.0, -2.0])
    expected = [85.625 * 1.0, -80 * 0.25, 50 * 0.2 + 150 * 0.04, 0, 0, -(10 * 2 + 15 * 4)]
    assert damping_forces(nu, P) == pytest.approx(expected)


def test_coriolis_of_a_turning_vehicle_is_the_centripetal_force():
    # Surging at u while yawing at r: C(nu) nu = m (w x v) = [0, m u r, 0] on the left side,
    # i.e. the sway acceleration -u r that keeps the body-frame velocity turning.
    nu = np.array([1.0, 0, 0, 0, 0, 0.5])
    assert coriolis_forces(nu, P) == pytest.approx([0, 31.75 * 0.5, 0, 0, 0, 0])
    assert rhs(0, np.r_[np.zeros(6), nu], np.zeros(6), P)[7] == pytest.approx(-0.5)


@given(vectors)
def test_coriolis_does_no_work(nu):
    assert nu @ coriolis_forces(nu, P) == pytest.approx(0.0, abs=1e-9)


def _reference_rhs(x, tau, p):
    eta, nu = x[:6], x[6:]
    force = tau - coriolis_forces(nu, p) - damping_forces(nu, p) + restoring_forces(eta, p)
    return np.r_[kinematics_matrix(eta) @ nu, np.linalg.solve(p.mass_matrix, force)]


PARAMS = [P, VehicleParams(added_mass=np.diag([3.0, 8.0, 9.0, 0.2, 0.3, 0.1]),
                           cg_offset_m=np.array([0.01, 0.0, -0.02]),
                           cb_offset_m=np.array([0.0, 0.005, 0.0])),
          VehicleParams(coriolis=False)]


@settings(max_examples=60)
@given(vectors, angles, vectors, arrays(np.float64, 6, elements=st.floats(-50, 50)),
       st.sampled_from(range(len(PARAMS))))
def test_fast_kernel_equals_the_matrix_form(pos_rates, euler, nu, tau, which):
    p = PARAMS[which]
    x = np.r_[pos_rates[:3], euler, nu]
    assert np.allclose(rhs(0.0, x, tau, p), _reference_rhs(x, tau, p), rtol=1e-10, atol=1e-10)


def test_batched_rhs_equals_one_agent_at_a_time():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(5, 12)) * 0.5
    tau = rng.normal(size=(5, 6)) * 20
    batched = rhs(0.0, x, tau, P)
    assert batched.shape == (5, 12)
    for i in range(5):
        assert np.allclose(batched[i], rhs(0.0, x[i], tau[i], P), rtol=1e-13, atol=1e-13)
    # one tau broadcast over every agent
    assert np.allclose(rhs(0.0, x, tau[0], P)[2], rhs(0.0, x[2], tau[0], P))

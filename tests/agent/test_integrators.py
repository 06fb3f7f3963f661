"""The batched RK4 against scipy's DOP853 on the same closed loop, with thrusters saturating."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from acomms_sim.agent.control.autopilot import simulate
from acomms_sim.agent.control.lqr import design_lqr, lqr_thrust, setpoint
from acomms_sim.agent.dynamics.integrators import advance, auto_substeps, rk4_step
from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.dynamics.rigid_body import rhs
from acomms_sim.agent.dynamics.thrusters import delivered_thrust

P = VehicleParams()
DT = 0.05


def test_sixty_seconds_with_saturation_stay_within_a_millimetre_of_dop853():
    # 10 m east, 5 m north, 2 m deeper and a quarter turn: both surge thrusters saturate.
    gains = design_lqr(P)
    x0 = np.r_[0, 0, -10, np.zeros(9)]
    ref = setpoint(10, 5, -12, np.pi / 2)
    x, ref_traj, saturated = x0.copy(), [x0], 0
    for _ in range(int(60 / DT)):
        f = delivered_thrust(lqr_thrust(x, ref, gains), P.thruster_curve)
        saturated += bool(np.any(np.isclose(f, P.thruster_curve.max_forward_N)))
        tau = P.allocation @ f
        sol = solve_ivp(lambda t, y, tau=tau: rhs(t, y, tau, P), (0.0, DT), x,
                        method="DOP853", rtol=1e-10, atol=1e-12)
        x = sol.y[:, -1]
        ref_traj.append(x)
    exact = np.array(ref_traj)
    assert saturated >= 5  # periods with a thruster at its limit
    ours = simulate(x0, ref, gains, P, 60.0).x
    err = np.linalg.norm(ours[:, :3] - exact[:, :3], axis=1)
    assert err.max() < 1e-3
    assert np.abs(exact[-1, :3] - [10, 5, -12]).max() < 0.01  # and it got there


def test_rk4_is_fourth_order():
    # Halving the step divides the one-step error by about 2^5 = 32 (local error O(h^5)).
    x0 = np.r_[0, 0, 0, 0.2, -0.1, 0.3, 0.8, -0.3, 0.2, 0.4, -0.2, 0.5]
    tau = np.r_[20.0, -10, 130, 1, -2, 3]

    def exact(h):
        return solve_ivp(lambda t, y: rhs(t, y, tau, P), (0, h), x0, method="DOP853",
                         rtol=1e-13, atol=1e-14).y[:, -1]

    e1 = np.abs(rk4_step(x0, tau, 0.01, P) - exact(0.01)).max()
    e2 = np.abs(rk4_step(x0, tau, 0.005, P) - exact(0.005)).max()
    assert 24 < e1 / e2 < 40


def test_advance_takes_thrusts_or_body_forces_and_batches():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 12)) * 0.3
    f = rng.uniform(-30, 40, size=(4, 8))
    by_thrust = advance(x, f, DT, 2, P)
    by_tau = advance(x, f @ P.allocation.T, DT, 2, P)
    assert np.allclose(by_thrust, by_tau, rtol=1e-13, atol=1e-13)
    for i in range(4):
        assert np.allclose(advance(x[i], f[i], DT, 2, P), by_thrust[i], rtol=1e-13, atol=1e-13)
    with pytest.raises(ValueError):
        advance(x, np.zeros((4, 5)), DT, 1, P)


def test_auto_substeps_follow_the_yaw_damping():
    # Coasting at yaw rate r: r_dot = -(N_r r + N_rr r^2) / I_z, the speed estimate is
    # max(r, |r + dt r_dot|), lambda = (N_r + 2 N_rr speed) / I_z, steps = ceil(lambda dt / 2).
    for r, expected in ((0.0, 1), (0.5, 1), (1.0, 2), (1.7, 3), (4.0, 15)):
        speed = max(r, abs(r - DT * (10 * r + 15 * r * r) / 0.7625))
        lam = (10 + 2 * 15 * speed) / 0.7625
        assert int(np.ceil(lam * DT / 2.0)) == expected
        assert auto_substeps(np.r_[np.zeros(11), r], DT, P) == expected
    # From rest with a full yaw moment (75 N m): r_dot = 98 rad/s^2, speed 4.9 rad/s.
    tau = np.r_[0, 0, P.in_water_weight_N, 0, 0, 75.0]
    lam = (10 + 2 * 15 * DT * 75.0 / 0.7625) / 0.7625
    assert auto_substeps(np.zeros(12), DT, P, tau) == int(np.ceil(lam * DT / 2.0))


def test_a_fast_spin_stays_stable_with_automatic_substeps():
    # Spinning at 3 rad/s: one 0.05 s RK4 step is unstable for lambda = 131 1/s.
    x = np.r_[np.zeros(11), 3.0]
    auto, one = x.copy(), x.copy()
    with np.errstate(all="ignore"):  # the single step blows up, as it should
        for _ in range(40):
            auto = advance(auto, np.zeros(6), DT, None, P)
            one = advance(one, np.zeros(6), DT, 1, P)
    assert 0 < auto[11] < 0.3  # decayed (15 r^2 + 10 r drag) without blowing up
    assert not (np.isfinite(one[11]) and abs(one[11]) < 3.0)

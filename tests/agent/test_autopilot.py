"""The one autopilot law: LQR plus the drag feed-forward, through the T200 curve, held over a
control period; the plant, ``simulate`` and the closed-loop estimator all run it."""

from __future__ import annotations

import numpy as np

from acomms_sim.agent.control import (
    autopilot_step,
    autopilot_thrust,
    design_lqr,
    feedforward_thrust,
    force_to_thrust,
    lqr_thrust,
    setpoint,
)
from acomms_sim.agent.dynamics import VehicleParams, advance, body_forces, delivered_thrust
from acomms_sim.agent.estimation import closed_loop
from acomms_sim.agent.estimation.closed_loop import closed_loop_f, constrain

P = VehicleParams()
G = design_lqr(P)


def test_feedforward_holds_the_reference_speed_against_drag():
    # surge at 0.5 m/s: X = (D_l,u + D_q,u |u|) u = (0 + 85.625 * 0.5) * 0.5 = 21.40625 N,
    # and the thrusts make that force and nothing else (L L^+ = I: L has full row rank)
    ref = setpoint(0.0, 0.0, -5.0, 0.0)
    ref[6] = 0.5
    tau = body_forces(feedforward_thrust(ref, P), P)
    assert np.allclose(tau, [21.40625, 0, 0, 0, 0, 0], atol=1e-12)
    # heave down at 0.2 m/s: Z = (50 + 150 * 0.2) * -0.2 = -16 N
    ref[6], ref[8] = 0.0, -0.2
    assert np.allclose(body_forces(feedforward_thrust(ref, P), P), [0, 0, -16.0, 0, 0, 0],
                       atol=1e-12)


def test_feedforward_is_zero_for_a_reference_at_rest():
    ref = setpoint([1.0, 2.0], [3.0, 4.0], -5.0, [0.0, 1.0])
    assert np.array_equal(feedforward_thrust(ref, P), np.zeros((2, 8)))
    assert np.array_equal(feedforward_thrust(ref, P, force_to_thrust(P)), np.zeros((2, 8)))


def test_the_law_is_lqr_plus_feedforward_through_the_curve():
    rng = np.random.default_rng(3)
    x = rng.normal(0.0, 0.3, (5, 12))
    ref = setpoint(rng.normal(0, 20, 5), rng.normal(0, 20, 5), -5.0, 0.0)
    ref[:, 6:9] = rng.normal(0.0, 0.4, (5, 3))
    expected = delivered_thrust(lqr_thrust(x, ref, G) + feedforward_thrust(ref, P),
                                P.thruster_curve)
    assert np.array_equal(autopilot_thrust(x, ref, G), expected)
    # autopilot_step runs the compiled kernel: the same arithmetic, summed in another order
    x_next, thrust = autopilot_step(x, ref, G, P, 0.05)
    assert np.allclose(thrust, expected, rtol=0, atol=1e-12)
    assert np.allclose(x_next, advance(x, expected, 0.05, None, P), rtol=0, atol=1e-13)
    # one vehicle, 1-D arrays
    one, f1 = autopilot_step(x[0], ref[0], G, P, 0.05)
    assert one.shape == (12,) and f1.shape == (8,)
    assert np.allclose(one, x_next[0], atol=1e-12)


def test_the_closed_loop_estimator_runs_the_same_law():
    rng = np.random.default_rng(4)
    x = rng.normal(0.0, 0.3, (4, 12))
    ref = setpoint(rng.normal(0, 10, 4), rng.normal(0, 10, 4), -5.0, 0.3)
    ref[:, 6] = 0.5
    for method in ("euler", "rk4"):
        ours = closed_loop_f(x, ref, P, G, 0.05, force_to_thrust(P), method)
        law, _ = autopilot_step(constrain(x.copy()), ref, G, P, 0.05, method=method)
        assert np.array_equal(ours, law)
        # and that is the readable numpy law, to rounding
        xc = constrain(x.copy())
        spec = advance(xc, autopilot_thrust(xc, ref, G), 0.05, None, P, method)
        assert np.allclose(ours, spec, rtol=0, atol=1e-13)


def test_the_old_import_path_still_works():
    assert closed_loop.feedforward_thrust is feedforward_thrust
    assert closed_loop.force_to_thrust is force_to_thrust

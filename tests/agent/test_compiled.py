"""The compiled kernels against the readable numpy forms they implement.

The plant's kernel is the same arithmetic as ``autopilot_thrust`` + ``integrators.advance``
summed in another order, so the two agree to rounding (1e-12 here, on states of order 1-100).
The closed-loop estimator's Jacobian is in closed form where the numpy form takes central
differences (step 1e-4): those carry an error of order eps^2 times the third derivative
(about 1e-8 here), so the two agree to 1e-6; and a whole run's estimates, which differ only by
that Jacobian, agree to 0.1 mm in position and 1 % in covariance (the stated tolerance,
docs/performance.md).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import acomms_sim
from acomms_sim.agent.control import autopilot_step, autopilot_thrust, design_lqr, setpoint
from acomms_sim.agent.control import compiled as C
from acomms_sim.agent.dynamics import VehicleParams, advance
from acomms_sim.agent.estimation.closed_loop import (
    STATE_BOUNDS,
    closed_loop_step,
    closed_loop_substeps,
)
from acomms_sim.agent.planner import moving_setpoint
from acomms_sim.scenario.build import build_world

P = VehicleParams()
G = design_lqr(P)
LAW = C.law_constants(G)


def _states(rng: np.random.Generator, n: int, spread: float) -> np.ndarray:
    x = rng.normal(0.0, 0.1, (n, 12))
    x[:, :3] = rng.normal(0.0, spread, (n, 3))
    x[:, 5] = rng.uniform(-np.pi, np.pi, n)
    x[:, 6:9] = rng.normal(0.0, 0.4, (n, 3))
    return x


@pytest.mark.parametrize("method", ["rk4", "euler"])
@pytest.mark.parametrize("spread", [0.5, 50.0])  # small errors, and saturated thrusters
def test_the_plant_kernel_is_the_numpy_law(method, spread):
    rng = np.random.default_rng(7)
    x = _states(rng, 6, spread)
    ref = setpoint(rng.normal(0, 1, 6), rng.normal(0, 1, 6), -5.0, 0.2)
    ref[:, 6:9] = rng.normal(0.0, 0.3, (6, 3))
    thrust = autopilot_thrust(x, ref, G)
    if spread > 1:
        assert np.any(np.isclose(np.abs(thrust), [[39.9]], atol=0.1)
                      | np.isclose(thrust, 51.4, atol=0.1))  # the limits are reached
    for substeps in (None, 3):
        ours, f = autopilot_step(x, ref, G, P, 0.05, substeps, method=method)
        spec = advance(x, thrust, 0.05, substeps, P, method)
        assert np.allclose(f, thrust, rtol=0, atol=1e-12)
        assert np.allclose(ours, spec, rtol=0, atol=1e-12)


def test_a_spinning_vehicle_takes_the_same_automatic_step_count():
    x = np.zeros((2, 12))
    x[0, 11] = 1.8  # yaw rate: the stiffest damping mode needs several RK4 steps
    ref = setpoint([0.0, 0.0], [0.0, 0.0], 0.0, [np.pi / 2, 0.0])
    ours, _ = autopilot_step(x, ref, G, P, 0.05)
    spec = advance(x, autopilot_thrust(x, ref, G), 0.05, None, P)
    assert np.allclose(ours, spec, rtol=0, atol=1e-13)


def test_the_position_offset_is_the_navigation_error_the_autopilot_sees():
    rng = np.random.default_rng(8)
    x = _states(rng, 3, 5.0)
    ref = setpoint([1.0, 2.0, 3.0], 0.0, -5.0, 0.0)
    err = rng.normal(0.0, 0.2, (3, 3))
    ours, _ = autopilot_step(x, ref, G, P, 0.05, position_offset=err)
    seen = x.copy()
    seen[:, :3] += err
    spec, _ = autopilot_step(seen, ref, G, P, 0.05)
    spec[:, :3] -= err
    assert np.allclose(ours, spec, rtol=0, atol=1e-12)


def test_moving_setpoints_is_the_fleets_formula_bit_for_bit():
    # the planner runs the kernel in place of the numpy form: the same operations in the
    # same order (no fastmath), so the same bits
    rng = np.random.default_rng(9)
    for n in (1, 4, 24):
        slot, vel, face = (rng.normal(0, 5, (n, 3)) for _ in range(3))
        psi, lead = rng.uniform(-3, 3, n), rng.uniform(0, 2, n)
        ref = np.zeros((n, 12))
        C.moving_setpoints(ref, slot, vel, face, lead, psi)
        assert np.array_equal(
            ref, moving_setpoint(np.zeros((n, 12)), slot, vel, face, lead[:, None], psi))
    # by hand: a slot at (1, 2, 3) moving at (1, 0, 0) for 2 s is at (3, 2, 3), facing a
    # point at (3, 5, 3) (moved to (5, 5, 3)): yaw atan2(3, 2); body velocity at yaw 0: (1, 0, 0)
    ref = np.zeros((1, 12))
    C.moving_setpoints(ref, np.array([[1.0, 2, 3]]), np.array([[1.0, 0, 0]]),
                       np.array([[3.0, 5, 3]]), np.array([2.0]), np.array([0.0]))
    assert ref[0, :3].tolist() == [3.0, 2.0, 3.0]
    assert ref[0, 5] == pytest.approx(math.atan2(3, 2))
    assert ref[0, 6:9].tolist() == [1.0, 0.0, 0.0]


def test_the_planners_update_at_is_its_update_bit_for_bit():
    # update_at(t, x) is update(t, x[:, 5]) in one call: the same bits, with a fixed yaw held
    # too. By hand: vehicle 0 commanded at t0 = 2 s to a slot at (1, 2, 3) moving at (0, 1, 0),
    # facing (1, 10, 3): at t = 5 s its set-point is at (1, 5, 3), the point faced at (1, 13,
    # 3), so its yaw is pi/2; at yaw 0 the body velocity is (0, 1, 0)
    from acomms_sim.agent.planner import Planner

    rng = np.random.default_rng(3)
    x = _states(rng, 3, 5.0)
    x[0, 5] = 0.0
    face0 = rng.normal(0, 5, (3, 3))
    planners = [Planner(x, face0, P) for _ in range(2)]
    for pl in planners:
        pl.command(0, np.array([1.0, 2, 3]), np.array([0.0, 1, 0]), np.array([1.0, 10, 3]),
                   None, 2.0)
        pl.command(2, np.array([4.0, 4, 4]), np.zeros(3), None, 0.7, 1.0)  # a fixed yaw
    planners[0].update(5.0, x[:, 5])
    planners[1].update_at(5.0, x)
    assert np.array_equal(planners[0].ref, planners[1].ref)
    ref = planners[1].ref
    assert ref[0, :3].tolist() == [1.0, 5.0, 3.0]
    assert ref[0, 5] == pytest.approx(math.pi / 2)
    assert ref[0, 6:9].tolist() == [0.0, 1.0, 0.0]
    assert ref[2, 5] == 0.7 and ref[2, :3].tolist() == [4.0, 4.0, 4.0]


def test_plan_slots_are_the_assignments_points_bit_for_bit():
    # a paper agent's plan in one call: Assignment.points (numpy) for the slots, bit for bit,
    # and the plan's copies. By hand: agent 0 at angle 0 on a 10 m circle about (1, 2, -5) is
    # at (11, 2, -5); agent 2 at pi is at (1 - 10, 2 + 10 sin(pi), -5)
    from acomms_sim.agent.formation.base import Assignment

    rng = np.random.default_rng(6)
    for n in (3, 7):
        angles = rng.uniform(-math.pi, math.pi, n)
        angles[0], angles[2] = 0.0, math.pi
        centre, vel = np.array([1.0, 2.0, -5.0]), rng.normal(0, 0.5, 3)
        points = Assignment(angles).points(centre, 10.0)
        me = 1
        rows = np.array([i for i in range(n) if i != me], dtype=np.int64)
        slot, slot_vel, face = (np.full((n - 1, 3), np.nan) for _ in range(3))
        t_rows, mine = np.full(n - 1, np.nan), np.empty(3)
        C.plan_slots(angles, centre, 10.0, rows, vel, slot, slot_vel, face, t_rows, 4.5, me,
                     mine)
        assert np.array_equal(mine, points[me])
        assert np.array_equal(slot, points[rows])
        assert (slot_vel == vel).all() and (face == centre).all() and (t_rows == 4.5).all()
        assert slot[0].tolist() == [11.0, 2.0, -5.0]
        assert slot[1].tolist() == [-9.0, 2.0 + 10.0 * math.sin(math.pi), -5.0]


@pytest.mark.parametrize("substeps", [None, 2])
def test_track_and_advance_is_the_planners_update_then_the_plants_step(substeps):
    # one call for the references at t and the step (the fleet's control period): the same
    # bits as update_at then step; the state after the step is returned, not taken. With a
    # fixed yaw held, or a vehicle thrust directly, it does nothing and says so (None).
    # By hand: vehicle 0's slot commanded at t0 = 1 s at (2, 0, -5) moving at (0, 0.5, 0)
    # is at (2, 1.5, -5) at t = 4 s
    from acomms_sim.agent.planner import Planner
    from acomms_sim.agent.plant import Plant

    rng = np.random.default_rng(8)
    x = _states(rng, 3, 5.0)
    nav = rng.normal(0.0, 0.2, (3, 3))
    plants = [Plant(x, P, G, substeps) for _ in range(2)]
    face0 = rng.normal(0, 5, (3, 3))
    planners = [Planner(x, face0, P) for _ in range(2)]
    for pl in planners:
        pl.command(0, np.array([2.0, 0, -5]), np.array([0.0, 0.5, 0]), np.array([9.0, 9, -5]),
                   None, 1.0)
    planners[0].update_at(4.0, plants[0].x)
    plants[0].step(nav, planners[0].ref, None, 0.05)
    before = plants[1].x
    x_next = plants[1].track_and_advance(planners[1], nav, 4.0, 0.05)
    assert x_next is not None and plants[1].x is before  # not taken yet
    assert np.array_equal(planners[1].ref, planners[0].ref)
    assert np.array_equal(x_next, plants[0].x)
    assert planners[1].ref[0, :3].tolist() == [2.0, 1.5, -5.0]
    assert planners[1].lead[0] == 3.0
    # a fixed yaw: the two calls (update_at then sets the yaw after the references)
    planners[1].command(2, np.array([4.0, 4, 4]), np.zeros(3), None, 0.7, 1.0)
    assert planners[1].fixed_yaw
    assert plants[1].track_and_advance(planners[1], nav, 4.05, 0.05) is None
    # a vehicle thrust directly: the two calls too
    plants[0].command_thrust(1, np.zeros(P.allocation.shape[1]))
    assert plants[0].track_and_advance(planners[0], nav, 4.05, 0.05) is None


@pytest.mark.parametrize("method", ["euler", "rk4"])
@pytest.mark.parametrize("spread", [1.0, 30.0])
def test_the_closed_form_jacobian_is_the_central_difference(method, spread):
    rng = np.random.default_rng(10)
    m = 8
    X = _states(rng, m, spread)[:, :, None]
    Pm = np.repeat(np.diag(rng.uniform(0.01, 0.3, 12))[None], m, 0)
    Q = np.eye(12) * 1e-3
    slot, vel = rng.normal(0, 10, (m, 3)), rng.normal(0, 0.5, (m, 3))
    face = rng.normal(0, 1, (m, 3))
    refs = moving_setpoint(np.zeros((m, 12)), slot, vel, face, 0.3, X[:, 5, 0])
    x_next, F = closed_loop_step(X[:, :, 0].copy(), refs, P, G, 0.05, LAW.ff_map,
                                 method=method)
    X2, P2 = X.copy(), Pm.copy()
    C.closed_loop_predict(X2, P2, Q, slot, vel, face, 0.3, 0.05, LAW, STATE_BOUNDS,
                          rk4=method == "rk4")
    assert np.allclose(X2[:, :, 0], x_next, rtol=0, atol=1e-12)
    assert np.allclose(P2, F @ Pm @ np.transpose(F, (0, 2, 1)) + Q, rtol=0, atol=1e-6)


def test_a_state_on_its_bound_gets_the_central_differences_half():
    x = np.zeros((1, 12))
    x[0, 3] = STATE_BOUNDS[3]  # roll exactly at its bound: the projection's kink
    X, Pm = x[:, :, None].copy(), np.eye(12)[None].copy()
    ref = np.zeros((1, 12))
    _, F = closed_loop_step(x.copy(), ref, P, G, 0.05, LAW.ff_map)
    C.closed_loop_predict(X, Pm, np.zeros((12, 12)), np.zeros((1, 3)), np.zeros((1, 3)),
                          np.array([[1.0, 0.0, 0.0]]), 0.0, 0.05, LAW, STATE_BOUNDS)
    spec = F[0] @ F[0].T
    # the roll column is halved in both; what is left is the differences' own error, larger
    # here (a rolled vehicle's restoring moment curves sharply): 6e-6 of the largest entry
    assert np.abs(Pm[0] - spec).max() < 1e-5 * np.abs(spec).max()
    assert np.allclose(Pm[0][3, 3], spec[3, 3], rtol=1e-6)


def _estimates(finite_differences: bool) -> list[tuple]:
    s = acomms_sim.load_scenario("paper-fig6", ["duration=60", "comms.dropouts=[{node: auv1, "
                                                "start: 20}]"])
    world = build_world(s)
    if finite_differences:  # the numpy path: central differences for the Jacobian
        (predictor,) = world.fleet.services
        predictor.law = None
    world.run()
    return world.fleet.estimate_blocks


def test_a_runs_estimates_do_not_depend_on_which_jacobian():
    ours, spec = _estimates(False), _estimates(True)
    assert len(ours) == len(spec)
    pos = np.array([float(np.abs(a[3] - b[3]).max()) for a, b in zip(ours, spec, strict=True)])
    worst_cov = max(float((np.abs(a[4] - b[4]) / np.abs(b[4]).max()).max())
                    for a, b in zip(ours, spec, strict=True))
    # measured: 1.8e-4 m at worst, for 2.6 s from 14.4 s, where a filter's rate sits at the
    # edge of Euler's limit and its own step count (1 or 2) differs between the two forms,
    # their states 1e-6 m apart; 95 % of the samples within 1e-6 m. And 1.7e-3 for the
    # covariance (a silent subject's, where a central difference now and then straddles a
    # thruster's saturation and averages the two sides)
    assert pos.max() < 1e-3  # m
    assert np.quantile(pos, 0.95) < 1e-5
    assert worst_cov < 1e-2  # relative to the largest covariance entry of the block


def test_the_prediction_does_not_depend_on_the_block_a_filter_is_in():
    # 70 filters: a block of SOA_BLOCK (64) and one of 6; the same filters in reverse order
    # put each in another block and another place in it (the step count, the largest over
    # all, is the same): every filter's arithmetic is the same, so the results are the same
    # bits
    rng = np.random.default_rng(4)
    m = 70
    X = _states(rng, m, 5.0)[:, :, None]
    Pm = np.repeat(np.diag(rng.uniform(0.01, 0.3, 12))[None], m, 0)
    Q = np.eye(12) * 1e-3
    slot, vel = rng.normal(0, 5, (m, 3)), rng.normal(0, 0.5, (m, 3))
    face = rng.normal(0, 1, (m, 3))
    lead = rng.uniform(0, 1, m)
    assert C.SOA_BLOCK < m
    for rk4 in (False, True):
        Xa, Pa = X.copy(), Pm.copy()
        C.closed_loop_predict(Xa, Pa, Q, slot, vel, face, lead, 0.05, LAW, STATE_BOUNDS, rk4)
        r = slice(None, None, -1)
        Xb, Pb = X[r].copy(), Pm[r].copy()
        C.closed_loop_predict(Xb, Pb, Q, slot[r].copy(), vel[r].copy(), face[r].copy(),
                              lead[r].copy(), 0.05, LAW, STATE_BOUNDS, rk4)
        assert np.array_equal(Xa, Xb[r]) and np.array_equal(Pa, Pb[r])
        assert not np.array_equal(Pa, Pm)  # (it did predict)


def test_each_filter_is_integrated_in_its_own_step_count():
    # 40 filters (side by side in one block) near rest, and one of them turning at 0.5 rad/s,
    # where yaw's quadratic damping makes one Euler step of 0.05 s unstable (lambda h > 1).
    # By hand, with the bundled vehicle's damping rate constants (D_l + 2 D_q |r|) / I_z: at
    # rest the stiffest is yaw's, 13.1 /s, below 1 / 0.05 s: one step; turning, 13.1 + 39.3 x
    # 0.5 = 32.8 /s (the rate slows over the step, so 0.5 rad/s is its largest): ceil(32.8 x
    # 0.05) = 2 steps. The others' predictions are the same bits with the turning filter in
    # the call or not: a filter's step count is its own, not the largest of the call
    rng = np.random.default_rng(6)
    m, spin = 40, 7
    x = _states(rng, m, 1.0) * 0.1
    x[:, 5] = rng.uniform(-np.pi, np.pi, m)
    x[spin, 11] = 0.5
    # each set-point where its vehicle is, facing the way it faces (small errors)
    lead, vel = rng.uniform(0, 1, m), rng.normal(0, 0.02, (m, 3))
    slot = x[:, :3] - vel * lead[:, None]
    face = slot + np.stack([np.cos(x[:, 5]), np.sin(x[:, 5]), np.zeros(m)], axis=1)
    ref = np.zeros((m, 12))
    C.moving_setpoints(ref, slot, vel, face, lead, x[:, 5].copy())
    steps = closed_loop_substeps(x, ref, P, G, 0.05, LAW.ff_map, "euler")
    assert steps[spin] == 2 and (np.delete(steps, spin) == 1).all()
    Pm = np.repeat(np.diag(rng.uniform(0.01, 0.3, 12))[None], m, 0)
    Q = np.eye(12) * 1e-3
    Xa, Pa = x[:, :, None].copy(), Pm.copy()
    C.closed_loop_predict(Xa, Pa, Q, slot, vel, face, lead, 0.05, LAW, STATE_BOUNDS)
    keep = np.delete(np.arange(m), spin)
    Xb, Pb = x[keep, :, None].copy(), Pm[keep].copy()
    C.closed_loop_predict(Xb, Pb, Q, slot[keep], vel[keep], face[keep], lead[keep], 0.05, LAW,
                          STATE_BOUNDS)
    assert np.array_equal(Xa[keep], Xb) and np.array_equal(Pa[keep], Pb)
    # and the spinning filter's prediction is the numpy form's in its own count
    x_next, _ = closed_loop_step(x, ref, P, G, 0.05, LAW.ff_map)
    assert np.allclose(Xa[:, :, 0], x_next, rtol=0, atol=1e-12)


def _prepared(m: int) -> tuple[np.ndarray, ...]:
    """The prepared filters' arrays ``xc, mask, b, db, k1, steps, fac`` as
    ``predict_closed_loop`` makes them (indexed [filter, ...], stored filter index last): so
    the internal kernels called here are the ones the prediction calls, already compiled (and
    the layouts they run on are the ones tested)."""
    return (np.empty((12, m)).T, np.empty((12, m)).T, np.empty((6, m)).T,
            np.empty((6, 12, m)).transpose((2, 0, 1)), np.empty((12, m)).T,
            np.empty(m, dtype=np.int64), np.empty((20, m)).T)


def test_one_filter_at_a_time_and_side_by_side_are_the_same_bits():
    # the propagation of 40 prepared filters: one block side by side, two blocks of 20, and
    # blocks of 8 (fewer than SOA_MIN: one filter at a time)
    rng = np.random.default_rng(5)
    m = 40
    X = _states(rng, m, 5.0)[:, :, None]
    Pm = np.repeat(np.diag(rng.uniform(0.01, 0.3, 12))[None], m, 0)
    Q = np.eye(12) * 1e-3
    ref = np.zeros((m, 12))
    C.moving_setpoints(ref, rng.normal(0, 5, (m, 3)), rng.normal(0, 0.5, (m, 3)),
                       rng.normal(0, 1, (m, 3)), rng.uniform(0, 1, m), X[:, 5, 0].copy())
    split, ff_map, drag, allocation, minv, tw, tr, ga, rate, limits = C.kernel_args(LAW)
    xc, mask, b, db, k1, steps, fac = _prepared(m)
    C._prepare(0, m, X, ref, 0.05, STATE_BOUNDS, split, ff_map, drag, allocation, minv,
               C._ml(minv, allocation), tw, tr, ga, rate, limits, xc, mask, b, db, k1, 1.0,
               steps, fac)
    assert 8 < C.SOA_MIN <= 20
    for rk4, substeps in ((False, 1), (False, 3), (True, 2)):
        out = []
        for block in (40, 20, 8):
            Xo, Po = X.copy(), Pm.copy()
            C._propagate_blocks(Xo, Po, Q, np.full(m, substeps), 0.05, rk4, C._FACTOR_STATE,
                                tw, tr, ga, xc, mask, b, db, k1, fac, block,
                                *C.patterns(LAW, rk4))
            out.append((Xo, Po))
        for Xo, Po in out[1:]:
            assert np.array_equal(Xo, out[0][0]) and np.array_equal(Po, out[0][1])


@pytest.mark.parametrize("spread", [0.5, 5.0, 50.0])  # small errors; saturated thrusters
def test_the_preparation_side_by_side_is_one_filter_at_a_times_bits(spread):
    # _prepare_soa (blocks of filters side by side) against _prepare (one at a time): every
    # output the same bits, whichever block a filter is in (one of 45, or 16 + 16 + 13);
    # among the filters: states on and beyond their bounds (the clip and its 1/2), yaw and
    # roll exactly 0 (sines of exactly 0: terms _thrust_jacobian skips) and, at the larger
    # spreads, thrusters saturated (alpha < 1, some clipped)
    rng = np.random.default_rng(11)
    m = 45
    X = _states(rng, m, spread)[:, :, None]
    X[0, 3, 0] = STATE_BOUNDS[3]
    X[1, 4, 0] = -STATE_BOUNDS[4] * 1.5
    X[2, 3:6, 0] = 0.0
    X[3, :, 0] = 0.0
    ref = np.zeros((m, 12))
    C.moving_setpoints(ref, rng.normal(0, spread, (m, 3)), rng.normal(0, 0.5, (m, 3)),
                       rng.normal(0, 1, (m, 3)), rng.uniform(0, 1, m), X[:, 5, 0].copy())
    ref[3] = 0.0
    split, ff_map, drag, allocation, minv, tw, tr, ga, rate, limits = C.kernel_args(LAW)
    ML = C._ml(minv, allocation)

    def outputs():
        return _prepared(m)

    one = outputs()
    xc, mask, b, db, k1, steps, fac = one
    C._prepare(0, m, X, ref, 0.05, STATE_BOUNDS, split, ff_map, drag, allocation, minv, ML,
               tw, tr, ga, rate, limits, xc, mask, b, db, k1, 1.0, steps, fac)
    per = C.PREP_WORK_FIXED + C.PREP_WORK_PER_THRUSTER * allocation.shape[1]
    for block in (45, 16):
        side = outputs()
        xc, mask, b, db, k1, steps, fac = side
        work, which = np.empty(per * block), np.empty(block, dtype=np.int64)
        for lo in range(0, m, block):
            C._prepare_soa(lo, min(lo + block, m), X, ref, 0.05, STATE_BOUNDS, split, ff_map,
                           drag, allocation, minv, ML, tw, tr, ga, rate, limits, xc, mask, b,
                           db, k1, 1.0, steps, fac, work, which)
        for a, e in zip(side, one, strict=True):
            assert np.array_equal(a, e)
    assert (one[1] == 0.5).any() and (one[1] == 0.0).any()  # on a bound, and beyond one
    n = allocation.shape[1]
    alphas = []
    for i in range(m):  # the saturation factor of each filter's law
        ff = np.empty(n)
        C._feedforward(ref[i], ff_map, drag, ff)
        alphas.append(C._thrust(one[0][i], ref[i], ff, split, limits, np.empty(15),
                                np.empty(2 * n), np.empty(n)))
    if spread == 50.0:  # the saturation's branches ran: alpha strictly inside (0, 1)
        assert any(0.0 < a < 1.0 for a in alphas)


def test_the_navigation_errors_recursion_is_numpys_step_by_step():
    # e[k] = a e[k-1] + b n[k]: the compiled block, element for element numpy's a * e + b * n
    # (the same two products and sum); and by hand for one element: a = 0.5, b = 2, e0 = 1,
    # n = 1, -1: e1 = 0.5 + 2 = 2.5, e2 = 1.25 - 2 = -0.75
    rng = np.random.default_rng(8)
    e0, draws = rng.normal(0, 0.2, (4, 3)), rng.standard_normal((50, 4, 3))
    a, b = math.exp(-0.05 / 60.0), 0.2 * math.sqrt(1 - math.exp(-0.1 / 60.0))
    out = np.empty_like(draws)
    C.gauss_markov(e0, draws, a, b, out)
    e = e0
    for k in range(50):
        e = a * e + b * draws[k]
        assert np.array_equal(out[k], e)
    one = np.empty((2, 1, 1))
    C.gauss_markov(np.ones((1, 1)), np.array([1.0, -1.0]).reshape(2, 1, 1), 0.5, 2.0, one)
    assert one.ravel().tolist() == [2.5, -0.75]


def test_the_packed_law_unpacks_to_the_same_arrays():
    # what track_and_advance reads back from packed_law's two arrays: each of kernel_args'
    # arrays, the same shape and values; and the sizes by hand: the paper's vehicle has
    # m = 8 thrusters and T terms, so 30m + 3m + 6 + 6m + 36 + T + 12 + 3 floats, 2 + 5T ints
    law = C.law_constants(design_lqr(VehicleParams()), VehicleParams())
    floats, ints = C.packed_law(law)
    m, T = int(ints[0]), int(ints[1])
    assert m == 8 and T == len(law.term_weight)
    assert len(floats) == 39 * m + 57 + T and len(ints) == 2 + 5 * T
    for a, b in zip(C._unpacked(floats, ints), C.kernel_args(law), strict=True):
        assert a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b)
    assert C.packed_law(law)[0] is floats  # built once
    with pytest.raises(ValueError, match="shape"):
        C.packed_law(dataclasses.replace(law, limits=np.zeros(4)))


def test_known_positions_by_hand():
    # agent 1 of three knows itself at (7, 8, 9) and estimates agents 0 and 2 (filters 0, 1)
    X = np.zeros((2, 6, 1))
    X[0, :3, 0], X[1, :3, 0] = (1.0, 2.0, 3.0), (4.0, 5.0, 6.0)
    out = np.full((3, 3), np.nan)
    C.known_positions(X, np.array([0, 2]), 1, np.array([7.0, 8.0, 9.0]), out)
    assert out.tolist() == [[1.0, 2.0, 3.0], [7.0, 8.0, 9.0], [4.0, 5.0, 6.0]]


def test_a_kernels_entry_is_its_compiled_function_for_those_types():
    # one filter, position 1 m moving at 2 m/s, predicted 0.5 s: x = 1 + 2 * 0.5 = 2 m; P = F P F'
    # + Q with P = I, F = [[1, 0.5], [0, 1]]: [[1.25 + q, 0.5], [0.5, 1 + q]] by hand
    F, Q = np.array([[1.0, 0.5], [0.0, 1.0]]), np.eye(2) * 0.01
    X, Pm = np.array([[[1.0], [2.0]]]), np.eye(2)[None].copy()
    fn = C.entry(C.linear_predict, (X, Pm, F, Q))
    assert fn is C.linear_predict.overloads[tuple(C.linear_predict.typeof_pyval(a)
                                                  for a in (X, Pm, F, Q))].entry_point
    fn(X, Pm, F, Q)
    np.testing.assert_array_equal(X[0, :, 0], [2.0, 2.0])
    np.testing.assert_array_equal(Pm[0], [[1.26, 0.5], [0.5, 1.01]])
    # the closed-loop prediction bound once (ClosedLoopPredictor's) is the dispatcher's bits
    rng = np.random.default_rng(4)
    x = _states(rng, 5, 20.0)
    Xa, Pa = x[:, :, None].copy(), np.tile(np.eye(12) * 0.1, (5, 1, 1))
    Xb, Pb = Xa.copy(), Pa.copy()
    slot, vel = rng.normal(0.0, 10.0, (5, 3)), rng.normal(0.0, 0.5, (5, 3))
    face, lead = rng.normal(0.0, 10.0, (5, 3)), rng.uniform(0.0, 1.0, 5)
    Qc = np.eye(12) * 1e-3
    kernel, args = C.closed_loop_call(Xa, Pa, Qc, slot, vel, face, lead, 0.05, LAW, STATE_BOUNDS)
    assert kernel is not C.predict_closed_loop
    kernel(*args)
    C.predict_closed_loop(Xb, Pb, *args[2:])
    np.testing.assert_array_equal(Xa, Xb)
    np.testing.assert_array_equal(Pa, Pb)
    assert not np.array_equal(Xa, x[:, :, None])  # (it moved them)


def test_linear_predict_of_constant_velocity_by_hand_and_as_the_full_products():
    # one axis, tau = 2 s: x = [p + 2 v, v] = [1 + 2 * 3, 3] = [7, 3]; with P = [[a, b], [b, c]]
    # = [[1, 0.5], [0.5, 0.25]], F P F' = [[a + 2 tau b + tau^2 c, b + tau c], [b + tau c, c]]
    # = [[1 + 2 + 1, 0.5 + 0.5], [1, 0.25]] = [[4, 1], [1, 0.25]], then + Q
    from acomms_sim.agent.estimation.motion import constant_velocity_FQ

    F, Q = np.array([[1.0, 2.0], [0.0, 1.0]]), np.array([[0.125, 0.0625], [0.0625, 0.5]])
    assert C._cv_step(F) == 2.0
    X, Pm = np.array([[[1.0], [3.0]]]), np.array([[[1.0, 0.5], [0.5, 0.25]]])
    C.linear_predict(X, Pm, F, Q)
    assert X[0, :, 0].tolist() == [7.0, 3.0]
    assert Pm[0].tolist() == [[4.125, 1.0625], [1.0625, 0.75]]
    # not of that form: the full products (numpy's F P F' + Q to rounding)
    G = np.array([[1.0, 2.0], [0.5, 1.0]])
    assert math.isnan(C._cv_step(G)) and math.isnan(C._cv_step(np.eye(3)))
    X, Pm = np.array([[[1.0], [3.0]]]), np.array([[[1.0, 0.5], [0.5, 0.25]]])
    C.linear_predict(X, Pm, G, Q)
    np.testing.assert_allclose(X[0, :, 0], [7.0, 3.5])
    P0 = np.array([[1.0, 0.5], [0.5, 0.25]])
    np.testing.assert_allclose(Pm[0], G @ P0 @ G.T + Q, rtol=1e-15)
    # three axes: the bits of the full sums (C._mm, from +0.0 in ascending order), exact zeros
    # and negative zeros among the entries
    rng = np.random.default_rng(7)
    for T in (0.05, 0.5, 3.7):
        F, Q = constant_velocity_FQ(T, 0.3)
        assert C._cv_step(F) == T
        X = rng.normal(size=(4, 6, 1))
        A = rng.normal(size=(4, 6, 6))
        Pm = A @ A.transpose(0, 2, 1)
        Pm[:, 0, 1], Pm[:, 1, 0], Pm[:, 4, 2], X[:, 3, 0] = 0.0, -0.0, -0.0, -0.0
        Xa, Pa = X.copy(), Pm.copy()
        C.linear_predict(Xa, Pa, F, Q)
        xn, FP = np.empty((6, 1)), np.empty((6, 6))
        for i in range(4):
            C._mm(F, X[i], xn)
            X[i] = xn
            C._mm(F, Pm[i], FP)
            C._mm(FP, F.T, Pm[i])
            Pm[i] += Q
        assert Xa.tobytes() == X.tobytes() and Pa.tobytes() == Pm.tobytes()


def test_record_sample_is_the_three_kernels():
    rng = np.random.default_rng(8)
    from acomms_sim.agent.estimation.motion import constant_velocity_FQ

    F, Q = constant_velocity_FQ(0.5, 0.05)
    X, A = rng.normal(size=(6, 6, 1)), rng.normal(size=(6, 6, 6))
    Pm = A @ A.transpose(0, 2, 1)
    x, ref = rng.normal(size=(3, 12)), rng.normal(size=(3, 12))
    rows = np.array([1, 2, 0, 2, 0, 1], dtype=np.intp)
    target = (1.0, 2.0, -10.0, 0.5, 0.25, 0.0)
    for predict in (True, False):
        Xa, Pa, Xb, Pb = X.copy(), Pm.copy(), X.copy(), Pm.copy()
        got = [np.empty((4, 16)), np.empty((6, 3)), np.empty((6, 6)), np.empty((6, 3))]
        want = [np.empty((4, 16)), np.empty((6, 3)), np.empty((6, 6)), np.empty((6, 3))]
        C.record_sample(Xa, Pa, F, Q, predict, x, ref, rows, *target, *got)
        if predict:
            C.linear_predict(Xb, Pb, F, Q)
        C.gather_estimates(Xb, Pb, x, rows, *want[1:])
        C.sample_rows(x, ref, *target, want[0])
        assert Xa.tobytes() == Xb.tobytes() and Pa.tobytes() == Pb.tobytes()
        for g, w in zip(got, want, strict=True):
            assert g.tobytes() == w.tobytes()
    # the truths are the subjects' rows of x, the target's row the floats (its set-point NaN)
    assert got[3].tolist() == x[rows, :3].tolist()
    assert got[0][3, :3].tolist() == [1.0, 2.0, -10.0] and np.isnan(got[0][3, 12:]).all()


def test_rhs_sums_each_row_in_term_order_rows_listed_in_any_order():
    # three terms w * f[a] f[b] f[c] f[d] into rows 1, 0, 1 (a row that comes back later):
    # factors f[0] = 2, f[1] = 3, f[2] = 5, f[19] = 1 (the padding); input rates b add to rows
    # 6..11. Row 1: 0.5 * 2 * 3 + 4 * 5 = 23; row 0: 3 * 2 * 2 * 5 = 60; row 6: b[0] = 7
    f = np.ones(20)
    f[:3] = 2.0, 3.0, 5.0
    weight = np.array([0.5, 3.0, 4.0])
    row = np.array([1, 0, 1], dtype=np.int64)
    gathers = np.array([[0, 0, 2], [1, 0, 19], [19, 2, 19], [19, 19, 19]], dtype=np.int64)
    b = np.array([7.0, 0.0, 0.0, 0.0, 0.0, -1.0])
    out = np.full(12, np.nan)
    C._rhs_from(b, weight, row, gathers, f, out)
    assert out.tolist() == [60.0, 23.0, *[0.0] * 4, 7.0, 0.0, 0.0, 0.0, 0.0, -1.0]


def test_the_planners_arrays_are_views_of_its_packed_array_in_order():
    # two vehicles: ref (2, 12) at 0..23, slot, vel, face (2, 3) at 24..29, 30..35, 36..41,
    # t0 (2, 1) at 42..43, lead (2,) at 44..45; the start values copied in
    from acomms_sim.agent.planner import Planner

    x0 = np.arange(24, dtype=float).reshape(2, 12)
    face0 = np.array([[7.0, 8.0, 9.0], [-1.0, -2.0, -3.0]])
    p = Planner(x0, face0, P)
    assert p.packed.shape == (46,)
    assert p.packed[:24].tolist() == list(range(24))
    assert p.packed[24:30].tolist() == [0.0, 1.0, 2.0, 12.0, 13.0, 14.0]  # the start positions
    assert p.packed[30:36].tolist() == [0.0] * 6
    assert p.packed[36:42].tolist() == [7.0, 8.0, 9.0, -1.0, -2.0, -3.0]
    p.command(1, np.array([1.0, 2.0, 3.0]), np.array([0.5, 0.0, 0.0]), None, None, 4.0)
    p.update_at(6.0, x0)
    assert p.packed[27:30].tolist() == [1.0, 2.0, 3.0] and p.packed[33:36].tolist() == [0.5, 0, 0]
    assert p.packed[42:46].tolist() == [0.0, 4.0, 6.0, 2.0]  # t0, then lead = 6 - t0
    assert p.ref[1, :2].tolist() == [2.0, 2.0]  # 1 + 0.5 x 2 s, 2
    assert p.packed[12:14].tolist() == [2.0, 2.0]

"""The target tracker: filterpy's constant-velocity Kalman filter, compiled in place."""

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from acomms_sim.agent.estimation.motion import constant_velocity_FQ
from acomms_sim.agent.tracking import TargetTracker


def test_a_prediction_by_hand():
    # start at (1, 2, -3) at rest, P = I, q = 0.2 m^2/s^3, predicted 0.5 s: the position stays;
    # per axis P = F P F' + Q, F = [[1, 0.5], [0, 1]]:
    # pos var = 1 + 0.5^2 + q 0.5^3 / 3, cov = 0.5 + q 0.5^2 / 2, vel var = 1 + q 0.5
    tr = TargetTracker(np.array([1.0, 2.0, -3.0]), 0.1, 0.2)
    kf = tr.kf
    x_before, P_before = kf.x, kf.P
    pos, vel = tr.estimate(0.5)
    assert pos.tolist() == [1.0, 2.0, -3.0] and vel.tolist() == [0.0, 0.0, 0.0]
    q = 0.2
    for a in range(3):
        np.testing.assert_allclose(kf.P[a, a], 1.25 + q * 0.125 / 3, rtol=1e-15)
        np.testing.assert_allclose(kf.P[a, 3 + a], 0.5 + q * 0.125, rtol=1e-15)
        np.testing.assert_allclose(kf.P[3 + a, 3 + a], 1.0 + q * 0.5, rtol=1e-15)
    assert kf.P[0, 1] == 0.0 and kf.P[0, 4] == 0.0
    # in place: the filter's arrays are the ones it started with
    assert kf.x is x_before and kf.P is P_before
    assert tr.t == 0.5
    tr.predict_to(0.5)  # there already: nothing
    np.testing.assert_allclose(kf.P[0, 0], 1.25 + q * 0.125 / 3, rtol=1e-15)


def test_fixes_and_predictions_are_filterpys_predict_and_update():
    # a track of 40 fixes at uneven intervals against filterpy's KalmanFilter.predict and
    # update with the same F, Q, H and R (the update is filterpy's Joseph form)
    rng = np.random.default_rng(12)
    start = np.array([3.0, -4.0, -10.0])
    tr = TargetTracker(start, 0.13, 0.05)
    kf = KalmanFilter(dim_x=6, dim_z=3)
    kf.x = np.zeros((6, 1))
    kf.x[:3, 0] = start
    kf.P = np.eye(6)
    kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
    kf.R = np.eye(3) * 0.13
    t = 0.0
    for _ in range(40):
        dt = float(rng.uniform(0.2, 1.5))
        t += dt
        z = start + np.array([0.4, 0.1, 0.0]) * t + rng.normal(0.0, 0.02, 3)
        tr.update(t, z)
        kf.F, kf.Q = constant_velocity_FQ(dt, 0.05)
        kf.predict()
        kf.update(z.reshape(3, 1))
        np.testing.assert_allclose(tr.kf.x, kf.x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(tr.kf.P, kf.P, rtol=1e-12, atol=1e-12)
    pos, vel = tr.estimate(t)
    # it has found the target's velocity, 0.4 m/s east and 0.1 north (fixes with 2 cm noise)
    np.testing.assert_allclose(vel, [0.4, 0.1, 0.0], atol=0.02)


def test_a_fix_is_the_prediction_then_the_joseph_update_bit_for_bit():
    # track_fix (one call) against linear_predict then joseph_update with z - x[:3]
    from acomms_sim.agent.control.compiled import joseph_update, linear_predict, track_fix

    rng = np.random.default_rng(2)
    H = np.hstack([np.eye(3), np.zeros((3, 3))])
    R = np.eye(3) * 0.13
    F, Q = constant_velocity_FQ(0.7, 0.05)
    X = rng.normal(size=(1, 6, 1))
    A = rng.normal(size=(6, 6))
    P = (A @ A.T + np.eye(6))[None]
    z = rng.normal(size=3)
    for predict in (True, False):
        X1, P1, X2, P2 = X.copy(), P.copy(), X.copy(), P.copy()
        track_fix(X1, P1, F, Q, predict, z, H, R)
        if predict:
            linear_predict(X2, P2, F, Q)
        joseph_update(X2[0], P2[0], z - X2[0, :3, 0], H, R)
        assert np.array_equal(X1, X2) and np.array_equal(P1, P2)
    # a fix exactly where the filter is leaves the state where it is
    X3, P3 = X.copy(), P.copy()
    track_fix(X3, P3, F, Q, False, X[0, :3, 0].copy(), H, R)
    assert np.array_equal(X3, X)


def test_a_batch_of_trackers_is_each_trackers_update_bit_for_bit():
    # three trackers sharing one F, Q cache: fixes at the same times through the batch (one
    # compiled call a ping) against three trackers updated one by one; then one tracker
    # predicted ahead (to a plan) and the batch falls back to each update
    from acomms_sim.agent.tracking import TrackerBatch

    rng = np.random.default_rng(3)
    starts = rng.normal(0.0, 5.0, (3, 3))
    cache: dict = {}
    batched = [TargetTracker(s, 0.13, 0.05, cache) for s in starts]
    alone = [TargetTracker(s, 0.13, 0.05, {}) for s in starts]
    batch = TrackerBatch.batch(batched)
    assert batch is not None
    assert TrackerBatch.batch(batched[:1]) is None  # one alone: nothing to batch
    assert TrackerBatch.batch([*batched[:2], TargetTracker(starts[2], 0.13, 0.07, cache)]) is None
    assert TrackerBatch.batch([*batched[:2], TargetTracker(starts[2], 0.13, 0.05, {})]) is None
    for k in range(1, 30):
        t = 0.7 * k
        if k == 20:  # one tracker predicted ahead of the others, within the next interval
            for group in (batched, alone):
                group[1].estimate(t - 0.3)
        Z = rng.normal(0.0, 5.0, (3, 3))
        batch.update(t, Z)
        for tr, z in zip(alone, Z, strict=True):
            tr.update(t, z)
        for a, b in zip(batched, alone, strict=True):
            assert a.kf.x.tobytes() == b.kf.x.tobytes() and a.kf.P.tobytes() == b.kf.P.tobytes()
            assert a.t == b.t == t
    # the trackers' filters are views of the batch's arrays
    assert all(np.shares_memory(tr.kf.P, batch.P) for tr in batched)


def test_a_fix_at_the_trackers_time_by_hand():
    # no prediction (the fix at the track's time): per axis P = 1, R = 1, so the gain on the
    # position is K = 1 / (1 + 1) = 1/2: x = 0 + (z - 0) / 2; Joseph form P = (1 - K)^2 1 + K^2 R
    # = 1/2; the velocity's gain K_v = P_pv / (P + R) = 0 (no correlation yet): it stays 0
    from acomms_sim.agent.tracking import TrackerBatch

    cache: dict = {}
    trackers = [TargetTracker(np.zeros(3), 1.0, 0.05, cache) for _ in range(2)]
    batch = TrackerBatch.batch(trackers)
    assert batch is not None
    batch.update(0.0, np.array([[2.0, 4.0, 6.0], [-2.0, 0.0, 8.0]]))
    assert trackers[0].kf.x[:, 0].tolist() == [1.0, 2.0, 3.0, 0.0, 0.0, 0.0]
    assert trackers[1].kf.x[:, 0].tolist() == [-1.0, 0.0, 4.0, 0.0, 0.0, 0.0]
    assert np.diag(trackers[0].kf.P).tolist() == [0.5, 0.5, 0.5, 1.0, 1.0, 1.0]


def test_the_pingers_fixes_are_its_relative_fixes_and_the_navigated_sum():
    from acomms_sim.agent.tracking import Pinger
    from acomms_sim.target import segments_path

    target = segments_path((1.0, 2.0, -10.0), [(100.0, 0.5, 30.0, 1.0)])
    x, err = np.random.default_rng(1).normal(0.0, 10.0, (4, 12)), np.full((4, 3), 0.25)
    a, b = (Pinger(target, 0.3, np.random.default_rng(9)) for _ in range(2))
    rel, world = np.empty((4, 3)), np.empty((4, 3))
    a.fixes(42.0, x, err, rel, world)
    want = b.relative(42.0, x[:, :3])
    assert rel.tobytes() == want.tobytes()
    assert world.tobytes() == ((x[:, :3] + err) + want).tobytes()
    # by hand: the target's true position is the fix plus the vehicle's true position, less the
    # noise (of standard deviation 0.3 m: within 2 m)
    tpos, _ = target.state(42.0)
    assert np.abs((rel + x[:, :3]) - tpos).max() < 2.0


@pytest.mark.filterwarnings("ignore::acomms_sim.scenario.ScenarioWarning")
def test_a_fleet_fixes_through_the_batch_with_the_same_bits(monkeypatch):
    # paper-fig6 for 20 s: the pinger's 21 fixes through the batch, then the same run with each
    # agent's on_target_fix: the same tables
    import acomms_sim
    from acomms_sim.agent.behaviour.paper import PaperAgent
    from acomms_sim.agent.tracking import TrackerBatch

    s = acomms_sim.load_scenario("paper-fig6", overrides=["duration=20"])
    calls = []
    update = TrackerBatch.update
    monkeypatch.setattr(TrackerBatch, "update",
                        lambda self, t, Z: (calls.append(t), update(self, t, Z)))
    batched = acomms_sim.run(s)
    assert calls == [float(k) for k in range(21)]
    monkeypatch.setattr(PaperAgent, "batch_fixes", classmethod(lambda cls, agents: None))
    each = acomms_sim.run(s)
    assert len(calls) == 21
    for a, b in ((batched.states(), each.states()), (batched.estimates(), each.estimates())):
        assert a.equals(b)
        for c in a.columns:
            if a[c].dtype.kind == "f":
                assert a[c].to_numpy().tobytes() == b[c].to_numpy().tobytes(), c


def test_agents_that_change_what_a_fix_does_are_not_batched():
    from acomms_sim.agent.behaviour.base import Behaviour
    from acomms_sim.agent.behaviour.paper import PaperAgent

    class Own(PaperAgent):
        def on_target_fix(self, ctx, fix):  # type: ignore[no-untyped-def]
            pass

    cache: dict = {}
    agents = [object.__new__(PaperAgent), object.__new__(PaperAgent), object.__new__(Own)]
    for a in agents:
        a.tracker = TargetTracker(np.zeros(3), 0.1, 0.05, cache)
    assert PaperAgent.batch_fixes(agents[:2]) is not None
    assert PaperAgent.batch_fixes(agents) is None
    assert Behaviour.batch_fixes(agents) is None  # the default: each agent's on_target_fix

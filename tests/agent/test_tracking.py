"""The target tracker: filterpy's constant-velocity Kalman filter, compiled in place."""

import numpy as np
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

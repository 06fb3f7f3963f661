"""The compiled measurement update is filterpy's ExtendedKalmanFilter.update."""

from __future__ import annotations

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from acomms_sim.agent.control.compiled import joseph_update


def test_a_scalar_update_by_hand():
    # one state, P = 4, R = 1, H = 1, z - h = 2: S = 5, K = 0.8, x = 0.8 * 2 = 1.6,
    # P = (1 - 0.8)^2 4 + 0.8^2 1 = 0.16 + 0.64 = 0.8 (= (1 - K) P, as it must be)
    x, P = np.zeros((1, 1)), np.array([[4.0]])
    joseph_update(x, P, np.array([2.0]), np.ones((1, 1)), np.eye(1))
    assert np.isclose(x[0, 0], 1.6, rtol=0, atol=1e-15)
    assert np.isclose(P[0, 0], 0.8, rtol=0, atol=1e-15)


def test_it_is_filterpys_update():
    rng = np.random.default_rng(3)
    for n in (6, 12):
        A = rng.normal(size=(n, n))
        P0 = A @ A.T + n * np.eye(n)
        x0 = rng.normal(size=(n, 1))
        H = rng.normal(size=(3, n))
        R = np.diag(rng.uniform(0.01, 0.5, 3))
        z = rng.normal(size=(3, 1))
        ekf = ExtendedKalmanFilter(dim_x=n, dim_z=3)
        ekf.x, ekf.P = x0.copy(), P0.copy()
        ekf.update(z, lambda x, H=H: H, lambda x, H=H: H @ x, R=R)
        x, P = x0.copy(), P0.copy()
        joseph_update(x, P, (z - H @ x0)[:, 0], H, R)
        assert np.allclose(x, ekf.x, rtol=1e-12, atol=1e-12)
        assert np.allclose(P, ekf.P, rtol=1e-12, atol=1e-12)


def test_the_delayed_position_update_is_filterpys_with_the_models_h_and_H():
    from acomms_sim.agent.control.compiled import delayed_update, delayed_update_row
    from acomms_sim.agent.estimation.closed_loop import (
        STATE_BOUNDS,
        constrain,
        delayed_position_H12,
        delayed_position_h12,
    )
    from acomms_sim.agent.estimation.motion import delayed_position_H, delayed_position_h

    rng = np.random.default_rng(4)
    delay, r = 0.7, 0.05
    for n in (6, 12):
        A = rng.normal(size=(n, n))
        P0 = A @ A.T * 0.1 + np.eye(n)
        x0 = rng.normal(size=(n, 1)) * 0.5
        z = rng.normal(size=(3, 1))
        ekf = ExtendedKalmanFilter(dim_x=n, dim_z=3)
        ekf.x, ekf.P = x0.copy(), P0.copy()
        if n == 6:
            ekf.update(z, lambda x: delayed_position_H(delay),
                       lambda x: delayed_position_h(x, delay), R=np.eye(3) * r)
            bounds = np.zeros(0)
        else:
            ekf.update(z, lambda x: delayed_position_H12(x[:, 0], delay),
                       lambda x: delayed_position_h12(x[:, 0], delay).reshape(3, 1),
                       R=np.eye(3) * r)
            constrain(ekf.x[:, 0][None, :])
            bounds = STATE_BOUNDS
        x, P = x0.copy(), P0.copy()
        delayed_update(x, P, z[:, 0], delay, r, bounds)
        assert np.allclose(x, ekf.x, rtol=1e-12, atol=1e-12)
        assert np.allclose(P, ekf.P, rtol=1e-12, atol=1e-12)
        # the bank's form: row 1 of three filters, the position as floats; the same bits,
        # and the other rows untouched
        X, PP = np.zeros((3, n, 1)), np.stack([np.eye(n)] * 3)
        X[1], PP[1] = x0, P0
        delayed_update_row(X, PP, 1, *(float(v) for v in z[:, 0]), delay, r, bounds)
        assert np.array_equal(X[1], x) and np.array_equal(PP[1], P)
        assert not X[0].any() and not X[2].any()
        assert np.array_equal(PP[0], np.eye(n)) and np.array_equal(PP[2], np.eye(n))


def test_a_delayed_update_by_hand():
    # one axis' worth in 6 states: P = I, no delay, r = 1 -> S = 2, K = 1/2 on the position:
    # x = (0 + (2 - 0) / 2) = 1, P_pos = (1 - 1/2)^2 + (1/2)^2 = 1/2, velocity untouched
    from acomms_sim.agent.control.compiled import delayed_update_row

    X, P = np.zeros((1, 6, 1)), np.eye(6)[None].copy()
    delayed_update_row(X, P, 0, 2.0, -4.0, 0.0, 0.0, 1.0, np.zeros(0))
    assert X[0, :3, 0].tolist() == [1.0, -2.0, 0.0] and not X[0, 3:].any()
    assert np.array_equal(P[0], np.diag([0.5, 0.5, 0.5, 1.0, 1.0, 1.0]))


def test_the_constant_velocity_prediction_is_filterpys():
    # x = F x, P = F P F' + Q for a bank of filters at once, against filterpy's predict; and
    # by hand for one axis' worth: x = (1, 2), F = [[1, 0.5], [0, 1]] -> (2, 2)
    from filterpy.kalman import KalmanFilter

    from acomms_sim.agent.control.compiled import linear_predict
    from acomms_sim.agent.estimation.motion import constant_velocity_FQ

    rng = np.random.default_rng(5)
    F, Q = constant_velocity_FQ(0.35, 0.05)
    m = 4
    X = rng.normal(size=(m, 6, 1))
    A = rng.normal(size=(m, 6, 6))
    P = A @ np.transpose(A, (0, 2, 1)) + np.eye(6)
    want = []
    for i in range(m):
        kf = KalmanFilter(dim_x=6, dim_z=3)
        kf.x, kf.P, kf.F, kf.Q = X[i].copy(), P[i].copy(), F, Q
        kf.predict()
        want.append((kf.x, kf.P))
    linear_predict(X, P, F, Q)
    for i in range(m):
        assert np.allclose(X[i], want[i][0], rtol=1e-13, atol=1e-13)
        assert np.allclose(P[i], want[i][1], rtol=1e-13, atol=1e-13)
    x1 = np.array([[[1.0], [2.0]]])
    linear_predict(x1, np.zeros((1, 2, 2)), np.array([[1.0, 0.5], [0.0, 1.0]]), np.zeros((2, 2)))
    assert x1.ravel().tolist() == [2.0, 2.0]

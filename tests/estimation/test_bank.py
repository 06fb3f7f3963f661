"""The EKF bank against the closed-form Kalman filter, and its behaviour while silent."""

from __future__ import annotations

import numpy as np
import pytest

from acomms_sim.agent.estimation import EstimatorBank, constant_velocity_FQ, nees


def kalman_reference(x0, P0, zs, dt, q, r):
    """The textbook linear Kalman filter (predict x = F x, P = F P F' + Q; update with
    K = P H' (H P H' + R)^-1), written out here independently of filterpy."""
    F, Q = constant_velocity_FQ(dt, q)
    H = np.hstack([np.eye(3), np.zeros((3, 3))])
    x, P = x0.copy(), P0.copy()
    out = []
    for z in zs:
        x, P = F @ x, F @ P @ F.T + Q
        if z is not None:
            S = H @ P @ H.T + r * np.eye(3)
            K = P @ H.T @ np.linalg.inv(S)
            x = x + K @ (z - H @ x)
            P = (np.eye(6) - K @ H) @ P
        out.append((x.copy(), P.copy()))
    return out


def test_ekf_equals_closed_form_kalman_filter_on_a_linear_case():
    rng = np.random.default_rng(0)
    dt, q, r = 0.05, 0.05, 0.04
    bank = EstimatorBank("a", ["b"], {"b": (0.0, 0.0, -10.0)}, dt=dt, process_noise=q,
                         measurement_var=r)
    truth = np.array([0.0, 0.0, -10.0]) + np.outer(np.arange(1, 201) * dt, [0.3, -0.2, 0.0])
    zs = [truth[k] + rng.normal(0, 0.2, 3) if k % 20 == 19 else None for k in range(200)]
    x0, P0 = bank.state("b")
    ref = kalman_reference(x0, P0, zs, dt, q, r)
    for k, z in enumerate(zs):
        t = (k + 1) * dt
        if z is not None:
            # stamped now (no delay): the delayed model reduces to z = p
            bank.update("b", z, t_msg=t, t_now=t)
        else:
            bank.predict_to(t)
        x, P = bank.state("b")
        assert x == pytest.approx(ref[k][0], abs=1e-9)
        assert P == pytest.approx(ref[k][1], abs=1e-9)


def test_covariance_grows_while_silent_and_shrinks_at_the_next_packet():
    bank = EstimatorBank("a", ["b"], {"b": (0.0, 0.0, 0.0)})
    traces = []
    for k in range(1, 101):
        bank.predict_to(k * 0.05)
        traces.append(np.trace(bank.estimate("b")[1]))
    assert np.all(np.diff(traces) > 0)
    before = traces[-1]
    bank.update("b", (0.1, 0.0, 0.0), t_msg=4.8, t_now=5.0)
    assert np.trace(bank.estimate("b")[1]) < before


def test_lazy_prediction_equals_stepwise():
    a = EstimatorBank("a", ["b"], {"b": (1.0, 2.0, 3.0)})
    b = EstimatorBank("a", ["b"], {"b": (1.0, 2.0, 3.0)})
    a.predict_to(7.3)
    for k in range(1, 147):
        b.predict_to(k * 0.05)
    assert a.t == pytest.approx(7.3) and b.t == pytest.approx(7.3)
    assert a.state("b")[1] == pytest.approx(b.state("b")[1], rel=1e-10)


def test_delayed_measurement_is_retrodicted():
    # a subject moving at 1 m/s along x, known exactly; a message stamped 0.5 s ago says x = 9.5
    # when the subject is (now) at 10: the update must not pull the estimate back
    bank = EstimatorBank("a", ["b"], {"b": (0.0, 0.0, 0.0)}, initial_pos_var=1e-6,
                         initial_vel_var=1e-6)
    f = bank.filters["b"]
    f.x[:, 0] = [10.0, 0, 0, 1.0, 0, 0]
    bank.update("b", (9.5, 0.0, 0.0), t_msg=-0.5, t_now=0.0)
    assert bank.estimate("b")[0] == pytest.approx([10.0, 0.0, 0.0], abs=1e-6)


def test_nees_of_a_known_error():
    # e = (1, 2, 0), P = diag(1, 4, 9): e'P^-1 e = 1 + 1 + 0 = 2
    assert nees([1, 2, 0], np.diag([1.0, 4.0, 9.0])) == pytest.approx(2.0)

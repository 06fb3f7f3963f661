"""The closed-loop motion model: the other agent's vehicle under its LQR, steered to its plan.

Lives here: ``closed_loop_step``, the EKF's process model ``f`` for ``estimation.motion_model:
closed_loop`` and its Jacobian, and the measurement model of a delayed position for the 12-state
vehicle. Not here: the bank that holds the filters (``bank.py``), the constant-velocity model
(``motion.py``), the autopilot law itself (``control/autopilot.py``, which the plant runs too).

The idea is the paper's reference [2] (Sotzing & Lane): while another agent is silent, predict
what it is doing by running *its* mission logic. Here each agent knows the others' vehicle and
autopilot (the same model it runs itself) and steers each estimate to where its own formation
computation says that agent should go: ``f(x) = advance(x, T200(LQR(x, r) + feed-forward), dt)``
with ``r`` that agent's slot, moving with the target's estimated velocity. Here the Jacobian
``F = df/dx`` is taken by central differences of ``f`` (all filters and all 12 directions in
one batched call), so the covariance follows the nonlinear closed loop, saturation included:
the readable specification. The fleet runs the compiled form of the same step
(``control.compiled.predict_closed_loop``), whose Jacobian is in closed form; the tests check
the two agree (``tests/agent/test_compiled.py``). Each filter is integrated in its own step
count (``closed_loop_substeps``: ``integrators.auto_substeps`` for its state alone), so a
filter's prediction does not depend on which other filters share the call.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from acomms_sim.agent.control.autopilot import (
    autopilot_step,
    autopilot_thrust,
    feedforward_thrust,
    force_to_thrust,
)
from acomms_sim.agent.control.lqr import LQRGains
from acomms_sim.agent.dynamics.integrators import (
    MAX_EULER_LAMBDA_H,
    MAX_STABLE_LAMBDA_H,
    body_forces,
    substeps_each,
)
from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.dynamics.rigid_body import input_rates, polynomial_form, rhs_poly

# ``feedforward_thrust`` and ``force_to_thrust`` live in ``control.autopilot``; they are
# re-exported here because this was their home before.
__all__ = ["STATE_BOUNDS", "closed_loop_f", "closed_loop_step", "closed_loop_substeps",
           "constrain",
           "delayed_position_H12", "delayed_position_h12", "feedforward_thrust",
           "force_to_thrust"]


STATE_BOUNDS = np.array([np.inf] * 3 + [0.8, 0.8, np.inf] + [3.0] * 3 + [2.0] * 3)
"""Bounds of an estimated vehicle state (roll and pitch 0.8 rad, body speeds 3 m/s, body rates
2 rad/s): the attitude is never measured, and an update that pushes it through its cross-
covariance beyond what the vehicle can do would make the model's dynamics diverge."""


def constrain(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Project estimated states (n, 12) onto ``STATE_BOUNDS`` (in place; returns ``x``)."""
    np.clip(x, -STATE_BOUNDS, STATE_BOUNDS, out=x)
    return x


def closed_loop_f(x: NDArray[np.float64], ref: NDArray[np.float64], params: VehicleParams,
                  gains: LQRGains, dt: float, force_map: NDArray[np.float64],
                  method: str = "euler", substeps: int | None = None) -> NDArray[np.float64]:
    """One step of ``dt`` of vehicles ``x`` (n, 12) under the autopilot toward ``ref``: the
    plant's own law (``control.autopilot.autopilot_step``: thrust computed once and held
    over the step), integrated with ``method`` (``"euler"`` or ``"rk4"``, see
    ``integrators.advance``) in ``substeps`` steps (None: chosen from the states, the
    largest over all)."""
    x = constrain(x.copy())
    return autopilot_step(x, ref, gains, params, dt, substeps, method=method,
                          feedforward=feedforward_thrust(ref, params, force_map))[0]


def closed_loop_substeps(x: NDArray[np.float64], ref: NDArray[np.float64],
                         params: VehicleParams, gains: LQRGains, dt: float,
                         force_map: NDArray[np.float64], method: str = "euler"
                         ) -> NDArray[np.int64]:
    """Each filter's own step count for ``closed_loop_f`` (m,): ``integrators.auto_substeps``
    for its state alone (clipped to ``STATE_BOUNDS``) under the thrust its autopilot holds,
    against the stability limit of ``method`` (Euler: lambda h <= 1; RK4: <= 2)."""
    xc = constrain(x.copy())
    thrust = autopilot_thrust(xc, ref, gains, params, feedforward_thrust(ref, params, force_map))
    form = polynomial_form(params)
    xt = xc.T
    slope = rhs_poly(xt, input_rates(body_forces(thrust, params).T, form), form)
    limit = MAX_EULER_LAMBDA_H if method == "euler" else MAX_STABLE_LAMBDA_H
    return substeps_each(xt, slope, dt, form, limit)


def closed_loop_step(x: NDArray[np.float64], ref: NDArray[np.float64], params: VehicleParams,
                     gains: LQRGains, dt: float, force_map: NDArray[np.float64],
                     eps: float = 1e-4, method: str = "euler"
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``f(x)`` and its Jacobian for m vehicles at once.

    Parameters
    ----------
    x, ref : ndarray, shape (m, 12)
    params, gains : the vehicle and its autopilot
    dt : float
        The estimator step.
    force_map : ndarray, shape (3, 8)
        ``force_to_thrust(params)``.
    eps : float
        Central-difference step (state units).
    method : {"euler", "rk4"}
        The integration of each step (``estimation.predict_method``).

    Returns
    -------
    x_next : ndarray, shape (m, 12)
    F : ndarray, shape (m, 12, 12)
    """
    m = len(x)
    pert = np.concatenate([np.eye(12), -np.eye(12)]) * eps  # (24, 12)
    steps = closed_loop_substeps(x, ref, params, gains, dt, force_map, method)
    x_next, F = np.empty((m, 12)), np.empty((m, 12, 12))
    for n in np.unique(steps):  # each filter in its own step count (its perturbations too)
        rows = np.flatnonzero(steps == n)
        k = len(rows)
        xs = np.concatenate([x[rows], (x[rows, None, :] + pert[None]).reshape(-1, 12)])
        refs = np.concatenate([ref[rows], np.repeat(ref[rows], 24, axis=0)])
        out = closed_loop_f(xs, refs, params, gains, dt, force_map, method, int(n))
        x_next[rows] = out[:k]
        plus_minus = out[k:].reshape(k, 2, 12, 12)  # (filter, sign, direction, component)
        F[rows] = np.transpose((plus_minus[:, 0] - plus_minus[:, 1]) / (2 * eps), (0, 2, 1))
    return x_next, F


def delayed_position_h12(x: NDArray[np.float64], delay: float) -> NDArray[np.float64]:
    """Position ``delay`` s ago of a 12-state vehicle, retrodicted along its world velocity
    (heading only: roll and pitch stay small): ``p - delay (Rz(psi) [u, v], w)``."""
    psi = x[5]
    c, s = np.cos(psi), np.sin(psi)
    u, v, w = x[6], x[7], x[8]
    return np.array([x[0] - delay * (c * u - s * v), x[1] - delay * (s * u + c * v),
                     x[2] - delay * w])


def delayed_position_H12(x: NDArray[np.float64], delay: float) -> NDArray[np.float64]:
    """Jacobian (3, 12) of ``delayed_position_h12``."""
    psi = x[5]
    c, s = np.cos(psi), np.sin(psi)
    u, v = x[6], x[7]
    H = np.zeros((3, 12))
    H[:, :3] = np.eye(3)
    H[0, 5] = -delay * (-s * u - c * v)
    H[1, 5] = -delay * (c * u - s * v)
    H[0, 6], H[0, 7] = -delay * c, delay * s
    H[1, 6], H[1, 7] = -delay * s, -delay * c
    H[2, 8] = -delay
    return H

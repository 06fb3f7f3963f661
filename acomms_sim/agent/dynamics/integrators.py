"""Fixed-step integration of the rigid-body model, batched over agents.

What lives here: ``rk4_step`` (one classical Runge-Kutta step with the input held),
``advance`` (one control period: the thrust held constant, ``substeps`` RK4 steps, or explicit
Euler steps with ``method="euler"``), the integrator the agent processes call, and
``auto_substeps``, its default step count.
What does not: the equations (``rigid_body.py``), the autopilot
(``acomms_sim.agent.control``), any adaptive or reference solver (the tests compare against
``scipy.integrate.solve_ivp(method="DOP853")``).

Why fixed-step RK4: the thrust is piecewise constant (zero-order hold at the control rate,
20 Hz by default), so each control period is a smooth initial-value problem that RK4
integrates accurately in very few steps: one 0.05 s step per period stays within 0.3 mm of
``solve_ivp(DOP853, rtol=1e-10, atol=1e-12)`` over a 60 s manoeuvre with saturated thrusters,
two steps within 0.02 mm (``tests/agent/test_integrators.py``). The cost per period is a
fixed handful of numpy calls whatever the number of agents, which an event-driven
simulation wants.

Stability sets the step count: the stiffest mode is the yaw rate, whose rate constant
(N_r + 2 N_rr |r|) / I_z is 13 1/s at rest but 85 1/s when spinning at 1.8 rad/s (about the
fastest the thrusters can spin the vehicle), and RK4 is stable only for |lambda h| < 2.78.
``auto_substeps`` (the default, ``substeps=None``) therefore takes the fewest steps that
keep lambda h <= 2 for the stiffest damping mode of all agents, at a speed bound for the
period: one step in ordinary manoeuvring, more only while the vehicle spins up or spins.

Explicit Euler (``method="euler"``, Hairer, Norsett & Wanner, *Solving Ordinary Differential
Equations I*, 1993, section II.1) is first order: its error over a step of h is of order
h^2 per step, against RK4's h^5. The closed-loop estimator uses it as its cheaper, coarser
predictor (``estimation.predict_method``); the plant never does. Its real-axis stability limit
is |lambda h| < 2 and it is oscillation-free only below 1, so its automatic step count keeps
lambda h <= 1 (``MAX_EULER_LAMBDA_H``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.dynamics.rigid_body import (
    PolynomialForm,
    input_rates,
    polynomial_form,
    rhs_poly,
)

__all__ = ["MAX_EULER_LAMBDA_H", "MAX_STABLE_LAMBDA_H", "METHODS", "advance", "auto_substeps",
           "body_forces", "rk4_step", "substeps_each"]

MAX_STABLE_LAMBDA_H = 2.0
"""Largest lambda h ``auto_substeps`` allows (RK4's real-axis stability limit is 2.785)."""

MAX_EULER_LAMBDA_H = 1.0
"""Largest lambda h of an automatic explicit-Euler step (its stability limit is 2, and below
1 its amplification factor 1 - lambda h stays positive: no numerical oscillation)."""

METHODS = ("rk4", "euler")
"""The fixed-step methods ``advance`` offers."""


def auto_substeps(x: ArrayLike, dt: float, params: VehicleParams,
                  tau: ArrayLike | None = None) -> int:
    """Fewest RK4 steps over ``dt`` that keep the stiffest damping mode stable.

    The damping of axis i has rate constant lambda_i = (D_l,i + 2 D_q,i |nu_i|) (M^-1)_ii,
    which grows with the speed; it is evaluated at max(|nu_i|, |nu_i + dt nu_dot_i|), with
    nu_dot at the start of the period, an estimate of the largest speed the period reaches
    (so a saturated yaw command from rest, which spins the vehicle up to 1.8 rad/s in a
    quarter of a second, gets enough steps from the first period on).

    Parameters
    ----------
    x : array_like, shape (12,) or (n, 12)
        State(s) at the start of the period.
    dt : float
        Period, s.
    params : VehicleParams
    tau : array_like, shape (6,) or (n, 6), optional
        Body forces and moments held over the period (N, N m); None: zero.

    Returns
    -------
    int
        ceil(max_i lambda_i dt / 2) over all agents, at least 1.
    """
    xa = np.asarray(x, dtype=float)
    xt = xa.reshape(12, 1) if xa.ndim == 1 else xa.T
    ta = np.zeros(6) if tau is None else np.asarray(tau, dtype=float)
    taut = np.broadcast_to(ta.reshape(-1, 6), (xt.shape[1], 6)).T
    form = polynomial_form(params)
    return _substeps_t(xt, rhs_poly(xt, input_rates(taut, form), form), dt, form)


def _substeps_t(xt: NDArray[np.float64], xdot: NDArray[np.float64], dt: float,
                form: PolynomialForm, limit: float = MAX_STABLE_LAMBDA_H) -> int:
    nu = xt[6:12]
    speed = np.maximum(np.abs(nu), np.abs(nu + dt * xdot[6:12]))
    rate = float((form.rate_linear + form.rate_quadratic * speed).max())
    return max(1, math.ceil(rate * dt / limit))


def substeps_each(xt: NDArray[np.float64], xdot: NDArray[np.float64], dt: float,
                  form: PolynomialForm, limit: float = MAX_STABLE_LAMBDA_H
                  ) -> NDArray[np.int64]:
    """``auto_substeps``' count for each state on its own: states ``xt`` (12, n) with their
    slopes ``xdot`` (12, n) at the start of the period; ``limit`` the largest stable
    lambda h (``MAX_STABLE_LAMBDA_H`` for RK4, ``MAX_EULER_LAMBDA_H`` for Euler). Returns
    (n,) counts, each at least 1."""
    nu = xt[6:12]
    speed = np.maximum(np.abs(nu), np.abs(nu + dt * xdot[6:12]))
    rate = (form.rate_linear + form.rate_quadratic * speed).max(axis=0)
    return np.maximum(1, np.ceil(rate * dt / limit)).astype(np.int64)


def rk4_step(x: ArrayLike, tau: ArrayLike, h: float, params: VehicleParams) -> NDArray[np.float64]:
    """One classical fourth-order Runge-Kutta step of ``rhs`` with ``tau`` held constant.

    Parameters
    ----------
    x : array_like, shape (12,) or (n, 12)
        State(s).
    tau : array_like, shape (6,) or (n, 6)
        Body forces and moments, N and N m.
    h : float
        Step, s.
    params : VehicleParams

    Returns
    -------
    ndarray, same shape as ``x``
    """
    return advance(x, tau, h, 1, params)


def body_forces(thrust_N: ArrayLike, params: VehicleParams) -> NDArray[np.float64]:
    """Body forces and moments tau = L f of the thrusters (paper eq. 13, reconstructed).

    Parameters
    ----------
    thrust_N : array_like, shape (8,) or (n, 8)
        Thrust delivered by each thruster, N.
    params : VehicleParams

    Returns
    -------
    ndarray, shape (6,) or (n, 6)
        [X, Y, Z, K, M, N], N and N m.
    """
    return np.asarray(thrust_N, dtype=float) @ params.allocation.T


def _rk4_t(xt: NDArray[np.float64], taut: NDArray[np.float64], dt: float,
           substeps: int | None, params: VehicleParams) -> NDArray[np.float64]:
    form = polynomial_form(params)
    b = input_rates(taut, form)  # the input is held, so its share is computed once
    k1 = rhs_poly(xt, b, form)
    if substeps is None:
        substeps = _substeps_t(xt, k1, dt, form)
    h = dt / substeps
    half, sixth = 0.5 * h, h / 6.0
    for i in range(substeps):
        if i:
            k1 = rhs_poly(xt, b, form)
        k2 = rhs_poly(xt + half * k1, b, form)
        k3 = rhs_poly(xt + half * k2, b, form)
        k4 = rhs_poly(xt + h * k3, b, form)
        k2 += k3
        k2 *= 2.0
        k2 += k1
        k2 += k4
        k2 *= sixth
        xt = xt + k2
    return xt


def _euler_t(xt: NDArray[np.float64], taut: NDArray[np.float64], dt: float,
             substeps: int | None, params: VehicleParams) -> NDArray[np.float64]:
    form = polynomial_form(params)
    b = input_rates(taut, form)
    k1 = rhs_poly(xt, b, form)
    if substeps is None:
        substeps = _substeps_t(xt, k1, dt, form, MAX_EULER_LAMBDA_H)
    h = dt / substeps
    for i in range(substeps):
        if i:
            k1 = rhs_poly(xt, b, form)
        xt = xt + h * k1
    return xt


def advance(x: ArrayLike, tau_or_thrust: ArrayLike, dt: float, substeps: int | None,
            params: VehicleParams, method: str = "rk4") -> NDArray[np.float64]:
    """Advance every agent by ``dt`` with its input held constant (one control period).

    Parameters
    ----------
    x : array_like, shape (12,) or (n, 12)
        State(s) at the start of the period.
    tau_or_thrust : array_like, shape (..., 8) or (..., 6)
        Either the thrust each thruster *delivers* (N; last axis 8, the number of
        thrusters: pass it through ``thrusters.delivered_thrust`` first), mapped to body
        forces by the allocation matrix, or body forces and moments directly (last axis 6).
        Broadcast against ``x``.
    dt : float
        Length of the period, s (0.05 s at the default 20 Hz control rate).
    substeps : int or None
        Steps in the period (step dt / substeps), >= 1; None: ``auto_substeps`` (for
        ``euler``, the same rule at ``MAX_EULER_LAMBDA_H``).
    params : VehicleParams
    method : {"rk4", "euler"}
        Classical fourth-order Runge-Kutta (the plant's) or explicit Euler.

    Returns
    -------
    ndarray, same shape as ``x``
        States at the end of the period.
    """
    xa = np.asarray(x, dtype=float)
    if substeps is not None and substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    ua = np.asarray(tau_or_thrust, dtype=float)
    if ua.shape[-1] == params.n_thrusters:
        ua = body_forces(ua, params)
    elif ua.shape[-1] != 6:
        raise ValueError(f"the input's last axis must be {params.n_thrusters} thrusts or "
                         f"6 body forces, got shape {ua.shape}")
    if xa.shape[-1] != 12:
        raise ValueError(f"x must have 12 components on its last axis, got shape {xa.shape}")
    if method not in METHODS:
        raise ValueError(f"unknown integration method {method!r} (expected one of {METHODS})")
    step = _rk4_t if method == "rk4" else _euler_t
    if xa.ndim == 1:
        return step(xa.reshape(12, 1), ua.reshape(6, 1), float(dt), substeps, params)[:, 0]
    n = xa.shape[0]
    ut = ua.T if ua.shape == (n, 6) else np.broadcast_to(ua, (n, 6)).T
    return np.ascontiguousarray(step(xa.T, ut, float(dt), substeps, params).T)

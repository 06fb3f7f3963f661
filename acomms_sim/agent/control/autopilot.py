"""The autopilot loop: control law, thruster curve and dynamics over control periods.

What lives here: the one autopilot law every part of the package runs, ``autopilot_thrust``
(LQR feedback with its trim, plus the drag feed-forward of the reference's velocity, through
the T200 curve) and ``autopilot_step``, which holds that thrust over one control period while
the dynamics integrate it; the feed-forward itself (``feedforward_thrust``, with its map
``force_to_thrust``); and ``simulate``, which repeats the step from an initial state, as the
step response and the tests use. The plant of the agents (``agent/fleet.py``), the closed-loop
estimator (``agent/estimation/closed_loop.py``) and ``simulate`` all call ``autopilot_step``,
so the vehicle an agent predicts is the vehicle that runs. No SimPy.
What does not: the gains (``lqr.py``), the model (``acomms_sim.agent.dynamics``).

The feed-forward. A set-point that moves (the agents' slots move with the target) carries a
body velocity ``v_ref`` (columns 6-8 of the reference); the thrust that holds it against drag,
``L^+ (D_l + D_q |v_ref|) v_ref``, is added to the LQR command, since without it the moving
set-point leaves a steady lag (``docs/agents.md``). For a reference at rest it is zero, so a
fixed set-point sees the plain LQR law.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acomms_sim.agent.control.lqr import LQRGains, lqr_thrust
from acomms_sim.agent.dynamics.integrators import advance
from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.dynamics.thrusters import delivered_thrust

__all__ = ["DEFAULT_RATE_HZ", "SimulationResult", "autopilot_step", "autopilot_thrust",
           "feedforward_thrust", "force_to_thrust", "simulate"]

DEFAULT_RATE_HZ = 20.0
"""Default control rate, Hz (``control.rate_hz``)."""


def force_to_thrust(params: VehicleParams) -> NDArray[np.float64]:
    """The map from a body force to the thrusts that make it: the rows of ``(L^+)'`` for
    (X, Y, Z), shape (3, 8), so that ``tau[:3] @ force_to_thrust(params)`` is the
    minimum-norm thrust (L^+ the pseudo-inverse of the allocation matrix)."""
    return np.asarray(np.linalg.pinv(params.allocation).T[:3], dtype=np.float64)


def _force_map(params: VehicleParams) -> NDArray[np.float64]:
    cached = params.__dict__.get("_force_to_thrust")
    if cached is None:
        cached = force_to_thrust(params)
        cached.setflags(write=False)
        # VehicleParams is frozen; the map is a pure function of it, so caching it is safe.
        object.__setattr__(params, "_force_to_thrust", cached)
    return cached


def feedforward_thrust(ref: ArrayLike, params: VehicleParams,
                       force_map: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Thrust holding the reference's body velocities against drag.

    ``L^+ (D_l + D_q |v|) v`` with ``v`` the reference's columns 6-8 (u, v, w).

    Parameters
    ----------
    ref : array_like, shape (12,) or (n, 12)
        Reference state(s).
    params : VehicleParams
    force_map : ndarray, shape (3, 8), optional
        ``force_to_thrust(params)``; None: computed once per ``params`` and kept.

    Returns
    -------
    ndarray, shape (8,) or (n, 8)
        N; zero for a reference at rest.
    """
    fmap = _force_map(params) if force_map is None else force_map
    v = np.asarray(ref, dtype=float)[..., 6:9]
    tau = (params.damping_linear[:3] + params.damping_quadratic[:3] * np.abs(v)) * v
    return np.asarray(tau @ fmap, dtype=np.float64)


def autopilot_thrust(x: ArrayLike, x_ref: ArrayLike, gains: LQRGains,
                     params: VehicleParams | None = None,
                     feedforward: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """What the autopilot's thrusters deliver: the T200 curve of LQR plus feed-forward.

    ``delivered_thrust(lqr_thrust(x, x_ref) + feedforward_thrust(x_ref))`` (paper eqs. 16-17
    with the trim of ``lqr.py``; the drag feed-forward of the module docstring).

    Parameters
    ----------
    x : array_like, shape (12,) or (n, 12)
        State(s) the autopilot acts on (an agent's navigated state).
    x_ref : array_like, shape (12,) or (n, 12)
        Set-point(s), broadcast against ``x``.
    gains : LQRGains
    params : VehicleParams, optional
        Defaults to ``gains.params``.
    feedforward : ndarray, shape (8,) or (n, 8), optional
        ``feedforward_thrust(x_ref, params)`` if the caller has it already; None: computed.

    Returns
    -------
    ndarray, shape (8,) or (n, 8)
        Delivered thrust, N.
    """
    p = gains.params if params is None else params
    ff = feedforward_thrust(x_ref, p) if feedforward is None else feedforward
    command = lqr_thrust(x, x_ref, gains) + ff
    return delivered_thrust(command, p.thruster_curve, p.deadband_compensation)


def autopilot_step(x: ArrayLike, x_ref: ArrayLike, gains: LQRGains, params: VehicleParams,
                   dt: float = 1.0 / DEFAULT_RATE_HZ, substeps: int | None = None, *,
                   method: str = "rk4", feedforward: NDArray[np.float64] | None = None,
                   position_offset: NDArray[np.float64] | None = None,
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Advance every agent by one control period under the autopilot.

    The thrust of ``autopilot_thrust`` is computed once and held (zero-order hold) while
    ``integrators.advance`` integrates the dynamics over ``dt``. Runs as one compiled call
    for all agents (``compiled.advance_plant``: the same arithmetic, equal to the numpy
    forms to rounding); with the naive thruster driver (``deadband_compensation=False``),
    as the numpy forms themselves.

    Parameters
    ----------
    x : array_like, shape (12,) or (n, 12)
        States at the start of the period.
    x_ref : array_like, shape (12,) or (n, 12)
        Set-points (``lqr.setpoint``, or moving ones with body velocities in columns 6-8),
        broadcast against ``x``.
    gains : LQRGains
    params : VehicleParams
    dt : float
        Control period, s.
    substeps : int or None
        Integration steps per period; None chooses them from the state
        (``acomms_sim.agent.dynamics.integrators.auto_substeps``).
    method : {"rk4", "euler"}
        The integration (``integrators.advance``): the plant's RK4, or the explicit Euler
        step the closed-loop estimator may use (``estimation.predict_method``).
    feedforward : ndarray, shape (8,) or (n, 8), optional
        The drag feed-forward, if already computed (see ``autopilot_thrust``).
    position_offset : ndarray, shape (n, 3), optional
        Added to the positions the autopilot sees, not to the state: each vehicle's
        navigation error (it steers by where it believes it is). The dynamics do not depend
        on the position, so this is the same as stepping ``x`` with the offset added and
        taking it off again.

    Returns
    -------
    x_next : ndarray, same shape as ``x``
        States at the end of the period.
    thrust : ndarray, shape (8,) or (n, 8)
        Thrust each thruster delivered during the period, N.
    """
    if substeps is not None and substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    if method not in ("rk4", "euler"):
        raise ValueError(f"unknown integration method {method!r} (expected rk4 or euler)")
    if not params.deadband_compensation or gains.params is not params and \
            gains.params != params:
        # the readable form (the compiled kernel knows the compensating driver only)
        if position_offset is None:
            thrust = autopilot_thrust(x, x_ref, gains, params, feedforward)
            return advance(x, thrust, dt, substeps, params, method), thrust
        seen = np.array(x, dtype=np.float64)
        seen[..., :3] += position_offset
        x_next, thrust = autopilot_step(seen, x_ref, gains, params, dt, substeps,
                                        method=method, feedforward=feedforward)
        x_next[..., :3] -= position_offset
        return x_next, thrust
    kernels = _COMPILED[0] if _COMPILED else _compiled()
    if (isinstance(x, np.ndarray) and isinstance(x_ref, np.ndarray) and _ready(x)
            and _ready(x_ref) and x_ref.shape == x.shape
            and (feedforward is None or isinstance(feedforward, np.ndarray)
                 and _ready(feedforward) and len(feedforward) == len(x))):
        # the control loop's case (the plant's arrays): no conversion
        return cast(_Pair, kernels.plant_step(x, x_ref, kernels.law_constants(gains, params),
                                              dt, substeps, method == "rk4", feedforward,
                                              position_offset))
    if position_offset is not None:
        raise ValueError("position_offset needs x and x_ref as (n, 12) float arrays")
    xa = np.asarray(x, dtype=np.float64)
    single = xa.ndim == 1
    x2 = np.array(xa.reshape(-1, 12), order="C")
    # writable C arrays: the kernel's compiled signature tells read-only arrays apart
    ref = np.array(np.broadcast_to(x_ref, x2.shape), dtype=np.float64, order="C")
    ff = None
    if feedforward is not None:
        ff = np.array(np.broadcast_to(feedforward, (x2.shape[0], params.n_thrusters)),
                      dtype=np.float64, order="C")
    x_next, thrust = kernels.plant_step(x2, ref, kernels.law_constants(gains, params), dt,
                                        substeps, method == "rk4", ff)
    return (x_next[0], thrust[0]) if single else (x_next, thrust)


_COMPILED: list[Any] = []
_Pair = tuple[NDArray[np.float64], NDArray[np.float64]]  # built once: not per call


def _ready(a: Any) -> bool:
    """Whether ``a`` is what the kernel takes as it is: a writable C 2-D float array."""
    return (isinstance(a, np.ndarray) and a.ndim == 2 and a.dtype == np.float64
            and a.flags.c_contiguous and a.flags.writeable)


def _compiled() -> Any:
    """The compiled kernels (``compiled.py``), imported on first use: numba takes a moment
    to import, which ``import acomms_sim`` should not pay."""
    if not _COMPILED:
        from acomms_sim.agent.control import compiled

        _COMPILED.append(compiled)
    return _COMPILED[0]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Sampled closed-loop trajectory.

    Attributes
    ----------
    t : ndarray, shape (k + 1,)
        Sample times, s (one per control period, from 0).
    x : ndarray, shape (k + 1, n, 12) or (k + 1, 12)
        States at ``t``.
    thrust : ndarray, shape (k, n, 8) or (k, 8)
        Thrust delivered during each period, N.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    thrust: NDArray[np.float64]


def simulate(x0: ArrayLike, x_ref: ArrayLike | Callable[[float], ArrayLike], gains: LQRGains,
             params: VehicleParams, duration: float, rate_hz: float = DEFAULT_RATE_HZ,
             substeps: int | None = None) -> SimulationResult:
    """Run the autopilot from ``x0`` for ``duration`` seconds.

    Parameters
    ----------
    x0 : array_like, shape (12,) or (n, 12)
        Initial state(s).
    x_ref : array_like, shape (12,) or (n, 12), or callable t -> such an array
        Set-point(s), constant or sampled at the start of each control period.
    gains : LQRGains
    params : VehicleParams
    duration : float
        s; rounded to a whole number of control periods.
    rate_hz : float
        Control rate, Hz.
    substeps : int or None
        RK4 steps per control period; None: automatic (see ``autopilot_step``).

    Returns
    -------
    SimulationResult
    """
    if rate_hz <= 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
    dt = 1.0 / rate_hz
    steps = int(round(duration * rate_hz))
    x = np.array(x0, dtype=float)
    xs = np.empty((steps + 1,) + x.shape)
    thrusts = np.empty((steps,) + x.shape[:-1] + (params.n_thrusters,))
    xs[0] = x
    for i in range(steps):
        ref = x_ref(i * dt) if callable(x_ref) else x_ref
        x, thrusts[i] = autopilot_step(x, ref, gains, params, dt, substeps)
        xs[i + 1] = x
    t = np.arange(steps + 1, dtype=float) / rate_hz
    return SimulationResult(t=t, x=xs, thrust=thrusts)

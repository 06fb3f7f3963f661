"""The autopilot loop: control law, thruster curve and dynamics over control periods.

What lives here: ``autopilot_step``, which advances every agent by one control period
(compute the LQR thrust, pass it through the T200 curve, hold it while integrating), and
``simulate``, which repeats it from an initial state for a fixed reference, as the step
response and the tests use. No SimPy: the agent processes call ``autopilot_step`` at
``control.rate_hz``.
What does not: the gains (``lqr.py``), the model (``acomms_sim.agent.dynamics``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acomms_sim.agent.control.lqr import LQRGains, lqr_thrust
from acomms_sim.agent.dynamics.integrators import advance
from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.dynamics.thrusters import delivered_thrust

__all__ = ["DEFAULT_RATE_HZ", "SimulationResult", "autopilot_step", "simulate"]

DEFAULT_RATE_HZ = 20.0
"""Default control rate, Hz (``control.rate_hz``)."""


def autopilot_step(x: ArrayLike, x_ref: ArrayLike, gains: LQRGains, params: VehicleParams,
                   dt: float = 1.0 / DEFAULT_RATE_HZ, substeps: int | None = None,
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Advance every agent by one control period under the LQR autopilot.

    Parameters
    ----------
    x : array_like, shape (12,) or (n, 12)
        States at the start of the period.
    x_ref : array_like, shape (12,) or (n, 12)
        Set-points (``lqr.setpoint``), broadcast against ``x``.
    gains : LQRGains
    params : VehicleParams
    dt : float
        Control period, s.
    substeps : int or None
        RK4 steps per period; None chooses them from the state
        (``acomms_sim.agent.dynamics.integrators.auto_substeps``).

    Returns
    -------
    x_next : ndarray, same shape as ``x``
        States at the end of the period.
    thrust : ndarray, shape (8,) or (n, 8)
        Thrust each thruster delivered during the period, N.
    """
    thrust = delivered_thrust(lqr_thrust(x, x_ref, gains), params.thruster_curve,
                              params.deadband_compensation)
    return advance(x, thrust, dt, substeps, params), thrust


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

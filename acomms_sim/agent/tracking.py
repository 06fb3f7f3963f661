"""The target: the pinger that fixes it and the filter an agent tracks it with.

Lives here: ``Pinger`` (world side: each vehicle's fix of the target relative to itself, with
Gaussian noise of ``sensing.pinger_noise_m`` per axis, from the ``pinger`` stream) and
``TargetTracker`` (agent side: a constant-velocity Kalman filter, filterpy ``KalmanFilter``,
acceleration noise ``estimation.target_process_noise``, fed with the fixes at the agent's
navigated position; its prediction and update are filterpy's arithmetic compiled,
``control.compiled.linear_predict``, and ``track_fix`` for a fix, in place). Not here: the
target's motion (``acomms_sim.target``).
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import KalmanFilter
from numpy.typing import NDArray

from acomms_sim.agent.estimation.motion import constant_velocity_FQ
from acomms_sim.target import TargetPath


class Pinger:
    """The vehicles' fixes of the target.

    Parameters
    ----------
    target : TargetPath
    noise_m : float
        Standard deviation per axis (m).
    rng : numpy.random.Generator
        The ``pinger`` stream.
    """

    def __init__(self, target: TargetPath, noise_m: float, rng: np.random.Generator) -> None:
        self.target, self.noise_m, self.rng = target, noise_m, rng

    def relative(self, t: float, true_positions: NDArray[np.float64]) -> NDArray[np.float64]:
        """Each vehicle's fix at ``t``, a row each (n, 3): the target relative to its true
        position (rows of ``true_positions`` (n, 3)), noisy; drawn in agent order."""
        tpos, _ = self.target.state(t)
        # one draw of (n, 3): the same numbers, in the same order, as n draws of 3
        noise = self.rng.normal(0.0, self.noise_m, (len(true_positions), 3))
        return (tpos - true_positions) + noise


class TargetTracker:
    """One agent's constant-velocity Kalman filter of the target.

    Parameters
    ----------
    start : ndarray, shape (3,)
        The target's known start position.
    measurement_var : float
        m^2 per axis: the pinger's noise and the agent's navigation error together
        (``pinger_noise_m^2 + nav_error_m^2``).
    process_noise : float
        m^2/s^3, the white-noise acceleration's spectral density.
    fq_cache : dict, optional
        ``round(dt, 9) -> (F, Q)`` shared between trackers (the same intervals recur).
    """

    def __init__(self, start: NDArray[np.float64], measurement_var: float,
                 process_noise: float,
                 fq_cache: dict[float, tuple[NDArray[np.float64], NDArray[np.float64]]]
                 | None = None) -> None:
        kf = KalmanFilter(dim_x=6, dim_z=3)
        kf.x = np.zeros((6, 1))
        kf.x[:3, 0] = start
        kf.P = np.diag([1.0] * 3 + [1.0] * 3)
        kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
        kf.R = np.eye(3) * measurement_var
        self.kf = kf
        self.t = 0.0
        self.q = process_noise
        self._fq = {} if fq_cache is None else fq_cache
        # compiled (imported here: importing the agent package should not load numba)
        from acomms_sim.agent.control.compiled import linear_predict, track_fix

        self._fix, self._linear_predict = track_fix, linear_predict
        self._still = (np.zeros((6, 6)), np.zeros((6, 6)))  # (track_fix's F, Q: unused)
        self._last_dt, self._last_fq = math.nan, self._still  # the last interval asked, its F, Q
        # the filter as a bank of one, for linear_predict (views: the predictions and the
        # updates work in place, so kf.x and kf.P stay these arrays)
        self._X, self._P = kf.x[None], kf.P[None]

    def _fq_of(self, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if dt == self._last_dt:  # (the pinger's interval recurs: no rounding, 0.5 us alone)
            return self._last_fq
        key = round(dt, 9)
        fq = self._fq.get(key)
        if fq is None:
            fq = self._fq[key] = constant_velocity_FQ(dt, self.q)
        self._last_dt, self._last_fq = dt, fq
        return fq

    def predict_to(self, t: float) -> None:
        """Predict the track to ``t`` (nothing if it is there already)."""
        dt = t - self.t
        if dt > 0:
            F, Q = self._fq_of(dt)
            # filterpy's KalmanFilter.predict arithmetic (``x = F x``, ``P = F P F' + Q``, its
            # alpha 1), compiled, in place: 6.2 -> 2.1 us a prediction (docs/performance.md,
            # ninth pass)
            self._linear_predict(self._X, self._P, F, Q)
            self.t = t

    def update(self, t: float, position: NDArray[np.float64]) -> None:
        """Fuse a fix of the target's world position (3,) taken at ``t``: ``predict_to(t)``,
        then filterpy's ``KalmanFilter.update`` arithmetic (Joseph form), in one compiled
        call, in place."""
        kf = self.kf
        z = np.ascontiguousarray(position, dtype=np.float64)
        dt = t - self.t
        if dt > 0:
            F, Q = self._fq_of(dt)
            self._fix(self._X, self._P, F, Q, True, z, kf.H, kf.R)
            self.t = t
        else:
            F, Q = self._still
            self._fix(self._X, self._P, F, Q, False, z, kf.H, kf.R)

    def estimate(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The target's position and velocity at ``t`` (predicted there)."""
        self.predict_to(t)
        return self.kf.x[:3, 0].copy(), self.kf.x[3:, 0].copy()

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
        self._floats = getattr(target, "state_floats", None)
        # compiled (imported here: importing the agent package should not load numba)
        from acomms_sim.agent.control.compiled import target_fixes

        self._fixes = target_fixes

    def relative(self, t: float, true_positions: NDArray[np.float64]) -> NDArray[np.float64]:
        """Each vehicle's fix at ``t``, a row each (n, 3): the target relative to its true
        position (rows of ``true_positions`` (n, 3)), noisy; drawn in agent order."""
        tpos, _ = self.target.state(t)
        # one draw of (n, 3): the same numbers, in the same order, as n draws of 3
        noise = self.rng.normal(0.0, self.noise_m, (len(true_positions), 3))
        return (tpos - true_positions) + noise

    def fixes(self, t: float, x: NDArray[np.float64], err: NDArray[np.float64],
              rel: NDArray[np.float64], world: NDArray[np.float64]) -> None:
        """``relative(t, x[:, :3])`` into ``rel`` (n, 3), and into ``world`` (n, 3) where each
        vehicle puts the target, ``(x[:, :3] + err) + rel`` from its navigated position (the
        true states ``x`` (n, 12), the navigation errors ``err`` (n, 3)): the same draw and the
        same arithmetic, in one compiled call (``compiled.target_fixes``)."""
        floats = self._floats
        if floats is not None:
            tx, ty, tz = floats(t)[:3]
        else:
            tx, ty, tz = self.target.state(t)[0].tolist()
        noise = self.rng.normal(0.0, self.noise_m, (len(x), 3))
        self._fixes(x, err, tx, ty, tz, noise, rel, world)


class TrackerBatch:
    """Every agent's ``TargetTracker`` updated at a ping in one compiled call
    (``PaperAgent.batch_fixes``, the fleet's pinger): their filters bound to one pair of
    arrays; when they all stand at the same time (the fleet's trackers do at every ping: each
    is predicted only to a ping or to a plan at a tick before it), one prediction interval,
    so one ``F`` and ``Q`` for all (``compiled.track_fixes``: each filter's arithmetic as its
    own ``update``, the same bits); otherwise each ``update`` in turn.

    Parameters
    ----------
    trackers : list of TargetTracker
        Of the same process noise and one shared ``fq_cache`` (``batch`` checks).
    """

    def __init__(self, trackers: list[TargetTracker]) -> None:
        self.trackers = trackers
        self.X = np.concatenate([tr._X for tr in trackers])
        self.P = np.concatenate([tr._P for tr in trackers])
        for i, tr in enumerate(trackers):
            tr.bind(self.X[i:i + 1], self.P[i:i + 1])
        self.H = np.ascontiguousarray(trackers[0].kf.H, dtype=np.float64)
        self.R = np.ascontiguousarray([tr.kf.R for tr in trackers], dtype=np.float64)
        from acomms_sim.agent.control.compiled import track_fixes

        self._kernel = track_fixes

    @staticmethod
    def batch(trackers: list[TargetTracker]) -> TrackerBatch | None:
        """A batch of ``trackers``, if they can be one: at least two, one process noise, one
        ``F, Q`` cache and one measurement matrix."""
        if len(trackers) < 2:
            return None
        first = trackers[0]
        if any(tr.q != first.q or tr._fq is not first._fq
               or not np.array_equal(tr.kf.H, first.kf.H) for tr in trackers):
            return None
        return TrackerBatch(trackers)

    def update(self, t: float, Z: NDArray[np.float64]) -> None:
        """Each tracker's ``update(t, Z[i])`` (``Z`` (n, 3): the fixes' world positions)."""
        trackers = self.trackers
        first = trackers[0]
        t0 = first.t
        for tr in trackers:
            if tr.t != t0:  # (one was predicted ahead: each on its own)
                for each, z in zip(trackers, Z, strict=True):
                    each.update(t, z)
                return
        dt = t - t0
        if dt > 0:
            F, Q = first._fq_of(dt)
            self._kernel(self.X, self.P, F, Q, True, Z, self.H, self.R)
            for tr in trackers:
                tr.t = t
        else:
            F, Q = first._still
            self._kernel(self.X, self.P, F, Q, False, Z, self.H, self.R)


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

    def bind(self, X: NDArray[np.float64], P: NDArray[np.float64]) -> None:
        """Keep the filter in ``X`` (1, 6, 1) and ``P`` (1, 6, 6) from now on (views into a
        ``TrackerBatch``'s arrays): the current values copied over."""
        X[...] = self._X
        P[...] = self._P
        self._X, self._P = X, P
        self.kf.x, self.kf.P = X[0], P[0]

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

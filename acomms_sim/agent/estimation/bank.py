"""One agent's bank of estimators: an EKF per other agent (filterpy), predict-only while silent.

Lives here: ``EstimatorBank``. Each agent holds one ``filterpy.kalman.ExtendedKalmanFilter``
per other agent, started at that agent's known start position (the mission plan). The bank
predicts on a fixed grid of ``dt`` (``estimation.predict_step_s``, 0.05 s by default: coarser
than the dynamics, as the paper's Section III-B does) and updates when a packet from that agent
is delivered; while the agent is silent it only predicts, so the covariance grows.

Latency. A message's position is as of its time stamp ``t_msg`` (when the sender generated it);
it is delivered at ``t_rx = t_msg + queueing + airtime + d/c``. The filter is first predicted to
the grid point at or before ``t_rx``, then updated with the measurement model of the delayed
position, ``z = p - Δ v + noise`` with ``Δ = t_now - t_msg`` (a retrodiction along the constant-
velocity model), and the process noise the state gathered over ``Δ`` (``q Δ^3/3`` per axis in
position) added to the measurement noise. This is the standard one-step approximation for a
delayed measurement (Bar-Shalom, "Update with out-of-sequence measurements in tracking: exact
solution", IEEE TAES 38(3), 2002, discusses the exact form).

The measurement noise is the sum of the payload noise variance, the sender's navigation error
variance (its DVL-aided fix, 0.2 m in the paper) and the encoding's quantisation (res^2/12).

Ranges (``update_range``, ``estimation.use_ranges``). A range the comms measured to a subject
(one-way travel time with synchronised clocks, or a two-way ping) is one scalar measurement
``|p - p_o|`` of the subject's position ``p`` (retrodicted to the range's time as above) from
the owner's own navigated position ``p_o``.

Batched prediction. The filters' states and covariances live in two arrays of the bank,
``X`` (m, 6, 1) and ``P`` (m, 6, 6), and each filter's ``x`` and ``P`` are views of its rows, so
one compiled call (``control.compiled.linear_predict``) predicts every filter of the bank: the
same ``x = F x``, ``P = F P F' + Q`` as ``ExtendedKalmanFilter.predict``, in one call instead
of m. An update is filterpy's ``ExtendedKalmanFilter.update`` arithmetic (its Joseph-form
covariance), compiled and in place in the arrays (``control.compiled.delayed_update`` and
``joseph_update``: filterpy's numpy calls took about 100 us an update); a plug-in motion
model's, and a range's, go through filterpy itself, the new state written back into the
arrays and the views restored.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numpy.typing import ArrayLike, NDArray

from acomms_sim.agent.estimation.closed_loop import (
    STATE_BOUNDS,
    constrain,
    delayed_position_H12,
    delayed_position_h12,
)
from acomms_sim.agent.estimation.motion import (
    constant_velocity_FQ,
    delayed_position_H,
    delayed_position_h,
)


class EstimatorBank:
    """The estimates one agent (``owner``) keeps of every other agent.

    Parameters
    ----------
    owner : str
    subjects : sequence of str
        The other agents, in agent order.
    starts : mapping
        ``subject -> (x, y, z)``: the known start positions.
    dt : float
        Prediction step (s).
    process_noise : float
        Acceleration noise PSD ``q`` (m^2/s^3).
    measurement_var : float
        Variance (m^2) of each reported position value.
    initial_pos_var, initial_vel_var : float
        Initial covariance (m^2, (m/s)^2).
    motion_model : {"constant_velocity", "closed_loop"} or MotionModel
        The 6-state model of ``motion.py``, the 12-state vehicle of ``closed_loop.py``, or a
        plug-in's model (an object keeping ``base.MotionModel``), predicted one step of ``dt``
        at a time.
    initial_states : mapping, optional
        ``subject -> (12,)`` start states for the closed-loop model.
    closed_loop_noise : float
        m^2/s: the closed-loop model's process noise (position and velocity random walk),
        0.15 by default: with it the mean NEES of a silent subject's estimate comes to about
        3 (consistent) in the tests' tracking runs.
    """

    def __init__(self, owner: str, subjects: Sequence[str],
                 starts: Mapping[str, ArrayLike], *, dt: float = 0.05,
                 process_noise: float = 0.05, measurement_var: float = 0.04,
                 initial_pos_var: float = 0.25, initial_vel_var: float = 0.04,
                 motion_model: str | Any = "constant_velocity",
                 initial_states: Mapping[str, ArrayLike] | None = None,
                 closed_loop_noise: float = 0.15) -> None:
        self.model = None if isinstance(motion_model, str) else motion_model
        """A plug-in's motion model (None: a built-in one)."""
        if self.model is None and motion_model not in ("constant_velocity", "closed_loop"):
            raise ValueError(f"unknown motion model {motion_model!r}")
        self.owner = owner
        self.subjects = list(subjects)
        self.dt = dt
        self.q = process_noise
        self.measurement_var = measurement_var
        self.motion_model = motion_model if self.model is None else "plugin"
        self.dim_x = dim = (int(self.model.dim_x) if self.model is not None
                            else 6 if motion_model == "constant_velocity" else 12)
        self.filters: dict[str, ExtendedKalmanFilter] = {}
        self.last_update: dict[str, float] = {}
        self._steps = 0  # grid steps predicted so far (time = steps * dt)
        self._FQ: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        # compiled (imported here: importing the agent package should not load numba)
        from acomms_sim.agent.control.compiled import delayed_update_row, linear_predict

        self._delayed_update, self._linear_predict = delayed_update_row, linear_predict
        self._bounds = STATE_BOUNDS if motion_model == "closed_loop" else np.zeros(0)
        m = len(self.subjects)
        self.X = np.zeros((m, dim, 1))
        if self.model is not None:
            p0 = np.eye(dim)  # each filter's own below
        elif dim == 6:
            p0 = np.diag([initial_pos_var] * 3 + [initial_vel_var] * 3)
        else:  # position, attitude, body velocities, body rates
            p0 = np.diag([initial_pos_var] * 3 + [1e-3] * 3 + [initial_vel_var] * 3
                         + [1e-4] * 3)
            # closed-loop process noise per step: the model is good but not the subject's
            # own (its navigation error, its own target fix and plan): a random walk of
            # ``closed_loop_noise`` m^2/s on the positions, as much on the velocities
            # per s, a little on attitude
            self.Q12 = np.diag([closed_loop_noise * dt] * 3 + [1e-6 * dt] * 3
                               + [closed_loop_noise * dt] * 3 + [1e-4 * dt] * 3)
        self.P = np.repeat(p0[None], m, 0)
        self._row = {s: i for i, s in enumerate(self.subjects)}
        for i, s in enumerate(self.subjects):
            if self.model is not None:
                start = np.zeros(12)
                if initial_states is not None:
                    start[:] = np.asarray(initial_states[s], dtype=float)
                start[:3] = np.asarray(starts[s], dtype=float)
                x0, P0 = self.model.initial(start)
                self.X[i, :, 0], self.P[i] = x0, P0
            elif initial_states is not None and dim == 12:
                self.X[i, :, 0] = np.asarray(initial_states[s], dtype=float)
            if self.model is None:
                self.X[i, :3, 0] = np.asarray(starts[s], dtype=float)
            ekf = ExtendedKalmanFilter(dim_x=dim, dim_z=3)
            ekf.x, ekf.P = self.X[i], self.P[i]  # views into the bank's arrays
            ekf.R = np.eye(3) * measurement_var
            self.filters[s] = ekf
            self.last_update[s] = 0.0

    @property
    def t(self) -> float:
        """Time of the filters' current state (a grid point)."""
        return self._steps * self.dt

    def _fq(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        fq = self._FQ.get(n)
        if fq is None:
            fq = self._FQ[n] = constant_velocity_FQ(n * self.dt, self.q)
        return fq

    def predict_to(self, t: float) -> None:
        """Predict every filter to the last grid point at or before ``t`` (constant velocity, or
        a plug-in's model one step at a time; closed-loop banks are stepped by their owner with
        ``apply_step``)."""
        if self.motion_model == "closed_loop":
            return
        target = int(math.floor(t / self.dt + 1e-9))
        n = target - self._steps
        if n <= 0:
            return
        if self.model is not None:
            for _ in range(n):  # in place: the filters' views stay valid
                self.model.predict(self.X, self.P, self.dt)
            self._steps = target
            return
        F, Q = self._fq(n)
        # n predictions of dt in one (exact for this model, see motion.py), for every filter
        # at once (the module docstring), compiled: in place, so the filters' views stay valid
        self._linear_predict(self.X, self.P, F, Q)
        self._steps = target

    @staticmethod
    def bind_together(banks: Sequence[EstimatorBank]
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One pair of arrays ``(X, P)`` for all of ``banks`` (the same dimensions), each bank
        bound (``bind``) to its consecutive rows, in order; returned."""
        X = np.concatenate([b.X for b in banks])
        P = np.concatenate([b.P for b in banks])
        start = 0
        for b in banks:
            m = len(b.subjects)
            b.bind(X[start:start + m], P[start:start + m])
            start += m
        return X, P

    @staticmethod
    def alike(banks: Sequence[EstimatorBank]) -> bool:
        """Whether ``banks`` are all constant-velocity banks of the same step and noise (no
        plug-in model): ``predict_together`` predicts them in one call when they are
        ``level``."""
        first = banks[0]
        return all(b.motion_model == "constant_velocity" and b.model is None
                   and b.dt == first.dt and b.q == first.q for b in banks)

    @staticmethod
    def level(banks: Sequence[EstimatorBank]) -> bool:
        """Whether ``banks`` all stand at the same step."""
        steps = banks[0]._steps
        for b in banks:
            if b._steps != steps:
                return False
        return True

    @staticmethod
    def predict_together(banks: Sequence[EstimatorBank], t: float, X: NDArray[np.float64],
                         P: NDArray[np.float64], *, alike: bool = False) -> None:
        """``predict_to(t)`` of every bank in ``banks``, which are consecutive views of ``X``
        and ``P`` in that order (``bind``): each run of neighbouring constant-velocity banks
        that stand at the same grid step (the same interval to predict) is predicted in one
        compiled call over their rows, the rest one by one. The same arithmetic filter by
        filter, so the same bits as one call a bank. ``alike``: the caller knows the banks are
        ``alike`` (fixed for a run); then, when they are ``level``, one call over all their
        rows without the walk (what the walk would do: at a paper scenario's every record)."""
        if alike and EstimatorBank.level(banks):
            EstimatorBank._predict_rows(banks, t, X, P)
            return
        start = 0
        run_lo = run_hi = 0  # the rows of the run being gathered
        run_bank: EstimatorBank | None = None  # its first bank (its step count, its F and Q)
        run_banks: list[EstimatorBank] = []
        for bank in banks:
            m = len(bank.subjects)
            plain = bank.motion_model == "constant_velocity" and bank.model is None
            if (plain and run_bank is not None and bank._steps == run_bank._steps
                    and bank.dt == run_bank.dt and bank.q == run_bank.q):
                run_hi += m
                run_banks.append(bank)
            else:
                EstimatorBank._predict_rows(run_banks, t, X[run_lo:run_hi], P[run_lo:run_hi])
                run_bank, run_banks = (bank, [bank]) if plain else (None, [])
                run_lo, run_hi = start, start + m
                if not plain:
                    bank.predict_to(t)
            start += m
        EstimatorBank._predict_rows(run_banks, t, X[run_lo:run_hi], P[run_lo:run_hi])

    @staticmethod
    def _predict_rows(banks: Sequence[EstimatorBank], t: float, X: NDArray[np.float64],
                      P: NDArray[np.float64]) -> None:
        """``predict_to(t)`` of constant-velocity banks at one step count whose filters are
        the rows ``X``, ``P``: one call."""
        fq = EstimatorBank.advance_rows(banks, t)
        if fq is not None:
            banks[0]._linear_predict(X, P, *fq)

    @staticmethod
    def advance_rows(banks: Sequence[EstimatorBank], t: float
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The transition and noise ``(F, Q)`` that predict constant-velocity banks at one
        step count to ``t`` (the last grid point at or before it), their step counts moved
        there; the caller makes the prediction (``_predict_rows``, or the recorder's one
        compiled call through ``PaperEstimates.pending``). None: nothing to predict."""
        if not banks:
            return None
        first = banks[0]
        target = int(math.floor(t / first.dt + 1e-9))
        n = target - first._steps
        if n <= 0:
            return None
        fq = first._fq(n)
        for bank in banks:
            bank._steps = target
        return fq

    def apply_step(self, x_next: NDArray[np.float64], F: NDArray[np.float64]) -> None:
        """One closed-loop prediction of every filter: ``x = f(x)`` given as ``x_next`` (m, 12)
        and ``P = F P F' + Q`` with the Jacobians ``F`` (m, 12, 12)."""
        self.X[:, :, 0] = x_next
        self.P[...] = F @ self.P @ np.transpose(F, (0, 2, 1)) + self.Q12
        self._steps += 1

    def bind(self, X: NDArray[np.float64], P: NDArray[np.float64]) -> None:
        """Keep the filters' states in ``X`` (m, dim, 1) and covariances in ``P`` (m, dim, dim)
        from now on: typically views into one array of several banks, so that one call can
        predict all of them in place (the fleet's closed-loop step). The current values are
        copied over and every filter's views re-pointed."""
        X[...] = self.X
        P[...] = self.P
        self.X, self.P = X, P
        for i, s in enumerate(self.subjects):
            ekf = self.filters[s]
            ekf.x, ekf.P = self.X[i], self.P[i]

    def stepped(self, n: int = 1) -> None:
        """Record that the owner advanced every filter by ``n`` grid steps in place (in the
        arrays given to ``bind``), as ``apply_step`` does for one."""
        self._steps += n

    def update(self, subject: str, position: ArrayLike, t_msg: float, t_now: float) -> None:
        """Fuse a delivered position of ``subject`` stamped ``t_msg``, received at ``t_now``."""
        self.predict_to(t_now)
        ekf = self.filters[subject]
        delay = max(self.t - t_msg, 0.0)
        i = self._row[subject]
        if self.model is not None:
            z = np.asarray(position, dtype=float).reshape(3, 1)
            R = np.eye(3) * (self.measurement_var + self.q * delay**3 / 3.0)
            h, H = self.model.delayed_position(ekf.x[:, 0].copy(), delay)
            h = np.asarray(h, dtype=float).reshape(3, 1)
            ekf.update(z, lambda x: H, lambda x: h, R=R)
            self.X[i], self.P[i] = ekf.x, ekf.P
            ekf.x, ekf.P = self.X[i], self.P[i]
            if self.motion_model == "closed_loop":
                constrain(self.X[i, :, 0][None, :])
        else:
            # filterpy's update arithmetic (Joseph form) with the delayed position's h and H
            # (``motion.delayed_position_h``, ``closed_loop.delayed_position_h12``) compiled,
            # in place in the bank's arrays (the filters' views), clipped to STATE_BOUNDS
            # for the closed-loop model: a few us instead of about 100 (the position as
            # floats: a received message's three)
            if type(position) is tuple and len(position) == 3:
                zx, zy, zz = position
            else:
                zx, zy, zz = np.asarray(position, dtype=float).reshape(3).tolist()
            self._delayed_update(self.X, self.P, i, float(zx), float(zy), float(zz), delay,
                                 self.measurement_var + self.q * delay**3 / 3.0,
                                 self._bounds)
        self.last_update[subject] = t_msg

    def update_range(self, subject: str, range_m: float, t_range: float, t_now: float,
                     own_position: ArrayLike, range_var: float) -> bool:
        """Fuse a range (m) to ``subject`` measured as of ``t_range``, known at ``t_now``.

        The measurement model is ``h(x) = |p(x, Δ) - p_o|``: the subject's position retrodicted
        ``Δ = t - t_range`` along the model (as ``update`` does), against the owner's own
        navigated position ``p_o`` at ``t_range`` (``range_h``, Jacobian ``range_H``), one
        scalar measurement through filterpy's EKF update with its Joseph-form covariance.
        ``R = range_var + q Δ^3/3``, where ``range_var`` holds the range's own noise and the
        owner's navigation error (projected on the line of sight, a variance per axis counts
        once). A range is a measurement of the relative geometry only (Bar-Shalom, Li &
        Kirubarajan 2001, ch. 10, the EKF for nonlinear measurements; cooperative AUV
        navigation from acoustic ranges: Webster, Eustice, Singh & Whitcomb, "Advances in
        single-beacon one-way-travel-time acoustic navigation for underwater vehicles",
        IJRR 31(8), 2012; Fallon, Papadopoulos, Leonard & Patrikalakis, "Cooperative AUV
        navigation using a single maneuvering surface craft", IJRR 29(12), 2010).

        Returns whether the range was used (not when the estimate sits on ``p_o``: no line of
        sight to linearise along).
        """
        self.predict_to(t_now)
        ekf = self.filters[subject]
        delay = max(self.t - t_range, 0.0)
        own = np.asarray(own_position, dtype=float).reshape(3)
        position, jacobian = self._delayed(delay)
        if np.linalg.norm(position(ekf.x) - own) < 1e-6:
            return False
        R = np.array([[range_var + self.q * delay**3 / 3.0]])
        ekf.update(np.array([[float(range_m)]]),
                   lambda x: range_H(position(x), jacobian(x), own),
                   lambda x: np.array([[range_h(position(x), own)]]), R=R)
        i = self._row[subject]
        self.X[i], self.P[i] = ekf.x, ekf.P
        if self.motion_model == "closed_loop":
            constrain(self.X[i, :, 0][None, :])
        ekf.x, ekf.P = self.X[i], self.P[i]
        return True

    def _delayed(self, delay: float) -> tuple[
            Callable[[NDArray[np.float64]], NDArray[np.float64]],
            Callable[[NDArray[np.float64]], NDArray[np.float64]]]:
        """The subject's position ``delay`` s ago as a function of a filter's state (dim_x, 1),
        shape (3,), and its Jacobian (3, dim_x)."""
        model = self.model
        if model is not None:  # a plug-in: its own delayed_position gives both at once
            last: dict[bytes, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}

            def both(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
                key = x.tobytes()  # the EKF asks for h and H at the same state: one call
                if key not in last:
                    h, H = model.delayed_position(x[:, 0].copy(), delay)
                    last.clear()
                    last[key] = (np.asarray(h, dtype=float).reshape(3),
                                 np.asarray(H, dtype=float))
                return last[key]

            return (lambda x: both(x)[0]), (lambda x: both(x)[1])
        if self.dim_x == 6:
            H = delayed_position_H(delay)
            return (lambda x: delayed_position_h(x[:, 0], delay)), (lambda x: H)
        return ((lambda x: delayed_position_h12(x[:, 0], delay)),
                (lambda x: delayed_position_H12(x[:, 0], delay)))

    def estimate(self, subject: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Position (3,) and its covariance (3, 3) of ``subject`` at the current grid time."""
        ekf = self.filters[subject]
        return ekf.x[:3, 0].copy(), ekf.P[:3, :3].copy()

    def state(self, subject: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Full state (6,) or (12,) and its covariance."""
        ekf = self.filters[subject]
        return ekf.x[:, 0].copy(), ekf.P.copy()


def range_h(position: NDArray[np.float64], own: NDArray[np.float64]) -> float:
    """The range (m) from ``own`` (3,) to ``position`` (3,)."""
    return float(np.linalg.norm(position - own))


def range_H(position: NDArray[np.float64], position_H: NDArray[np.float64],
            own: NDArray[np.float64]) -> NDArray[np.float64]:
    """Jacobian (1, dim_x) of ``range_h`` through a position of Jacobian ``position_H``
    (3, dim_x): the unit line of sight ``u = (p - p_o) / |p - p_o|`` times it, ``u' dp/dx``.

    Examples
    --------
    >>> range_H(np.array([3.0, 4.0, 0.0]), np.eye(3), np.zeros(3)).tolist()
    [[0.6, 0.8, 0.0]]
    """
    d = position - own
    return (d / np.linalg.norm(d))[None, :] @ position_H


def nees(error: ArrayLike, cov: ArrayLike) -> float:
    """Normalised estimation error squared ``e' P^-1 e`` (Bar-Shalom et al. 2001, 5.4.2):
    chi-square with dim(e) degrees of freedom for a consistent filter, so its mean is dim(e)."""
    e = np.asarray(error, dtype=float)
    return float(e @ np.linalg.solve(np.asarray(cov, dtype=float), e))

"""The agents as SimPy processes: dynamics, control, sensing, estimation and formation.

Lives here: ``FleetSettings`` and ``Fleet``, which holds every vehicle's true state (an array
(n, 12), so dynamics and control run batched over agents), each agent's navigation error,
pinger tracker of the target, EKF bank and last formation result, and one SimPy process that
advances them all on the control grid:

- every control period (``control.rate_hz``): the LQR autopilot acts on each agent's *own
  estimate* of its state (true attitude and velocities, position with its navigation error),
  plus a feed-forward of the thrust that holds the set-point's velocity against drag
  (``L^+ D(nu_ref) nu_ref``), and the dynamics advance with the thrust the T200 curve
  delivers;
- every pinger period: each agent measures the target relative to itself (Gaussian noise) and
  updates its target tracker (a constant-velocity Kalman filter) at its navigated position;
- every formation period (``formation.rate_hz``): each agent predicts its EKFs to now, runs the
  formation strategy on what it knows only (its own navigated position, its estimates of the
  others, its target track) and sets its set-point: its slot on the circle at the target's
  depth, facing the target, moving with the target's estimated velocity between updates;
- every output period: the states (with each agent's set-point) and estimates are recorded.

Packets: ``message_of`` gives what an agent broadcasts (its navigated position, stamped now);
``receiver`` updates the receiving agent's EKF for the sender. Not here: the link layer, the
models (dynamics, control, estimation, formation: the sibling packages), the metrics.

The navigation error of each agent is a first-order Gauss-Markov process per axis (standard
deviation ``nav_error_m``, 0.2 m as the paper assumes for the DVL-aided fix, correlation time
``nav_correlation_s``), since dead-reckoning errors are correlated in time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import simpy
from filterpy.kalman import KalmanFilter
from numpy.typing import NDArray

from acomms_sim.agent.control.autopilot import (
    autopilot_step,
    feedforward_thrust,
    force_to_thrust,
)
from acomms_sim.agent.control.lqr import LQRGains
from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.estimation.bank import EstimatorBank
from acomms_sim.agent.estimation.closed_loop import closed_loop_step
from acomms_sim.agent.estimation.motion import constant_velocity_FQ
from acomms_sim.agent.formation.base import Assignment
from acomms_sim.link.packet import Packet, PositionMessage
from acomms_sim.link.records import RxRecord
from acomms_sim.target import TargetPath


@dataclass(frozen=True)
class FleetSettings:
    """Rates, noises and formation options (the scenario's values, as plain numbers)."""

    radius: float = 10.0
    agreement_tolerance_deg: float = 10.0
    strategy: Callable[..., Assignment] | None = None
    strategy_options: dict[str, Any] = field(default_factory=dict)
    control_rate_hz: float = 20.0
    substeps: int | None = None
    """RK4 steps per control period (None: chosen from the state, see ``auto_substeps``)."""
    formation_rate_hz: float = 1.0
    pinger_rate_hz: float = 1.0
    pinger_noise_m: float = 0.3
    nav_error_m: float = 0.2
    nav_correlation_s: float = 60.0
    estimation_dt: float = 0.05
    """The estimators' prediction step (``estimation.predict_step_s``)."""
    predict_method: str = "euler"
    """How the closed-loop model integrates each prediction step: "euler" or "rk4"."""
    motion_model: str = "closed_loop"
    closed_loop_noise: float = 0.15
    process_noise: float = 0.05
    measurement_var: float = 0.04
    target_process_noise: float = 0.5
    output_rate_hz: float = 10.0
    duration: float = 400.0


def moving_setpoint(ref: NDArray[np.float64], slot: NDArray[np.float64],
                    vel: NDArray[np.float64], face: NDArray[np.float64], lead: float,
                    psi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Write set-points moving with the target into ``ref`` (n, 12) and return it: the
    slot and the point faced carried ``lead`` s along the target's velocity ``vel`` (world),
    the yaw facing that point, and ``vel`` fed forward in the body axes of yaw ``psi``."""
    pos = slot + vel * lead
    ref[:, :3] = pos
    ahead = face + vel * lead
    ref[:, 5] = np.arctan2(ahead[:, 1] - pos[:, 1], ahead[:, 0] - pos[:, 0])
    c, s = np.cos(psi), np.sin(psi)
    ref[:, 6] = c * vel[:, 0] + s * vel[:, 1]
    ref[:, 7] = -s * vel[:, 0] + c * vel[:, 1]
    ref[:, 8] = vel[:, 2]
    return ref


class Fleet:
    """Every vehicle agent of a run.

    Parameters
    ----------
    env : simpy.Environment
    ids : sequence of str
        The vehicle agents, in agent order.
    starts : ndarray, shape (n, 3)
    target : TargetPath
    params : VehicleParams
    gains : LQRGains
    settings : FleetSettings
    rng : callable
        ``rng(name) -> numpy.random.Generator``: the world's named streams.
    start_yaw : ndarray, shape (n,), optional
        Each vehicle's yaw at the start, rad from +x; NaN (or none given): facing the target.
    """

    def __init__(self, env: simpy.Environment, ids: Sequence[str], starts: NDArray[np.float64],
                 target: TargetPath, params: VehicleParams, gains: LQRGains,
                 settings: FleetSettings, rng: Callable[[str], np.random.Generator], *,
                 start_yaw: NDArray[np.float64] | None = None) -> None:
        self.env = env
        self.ids = list(ids)
        self.index = {a: i for i, a in enumerate(self.ids)}
        n = len(self.ids)
        self.params, self.gains, self.s = params, gains, settings
        self._force_map = force_to_thrust(params)
        self.target = target
        self.x = np.zeros((n, 12))
        self.x[:, :3] = starts
        tpos, _ = target.state(0.0)
        facing = np.arctan2(tpos[1] - starts[:, 1], tpos[0] - starts[:, 0])
        self.x[:, 5] = (facing if start_yaw is None
                        else np.where(np.isnan(start_yaw), facing, start_yaw))
        self.ref = self.x.copy()
        self._slot = self.x[:, :3].copy()
        self._slot_t = 0.0
        self._vel = np.zeros((n, 3))  # the target's velocity each agent last estimated
        self._face = np.repeat(tpos[None, :], n, axis=0)  # the point each agent faces
        self._rng_nav = rng("nav")
        self._rng_pinger = rng("pinger")
        self.nav_err = self._rng_nav.normal(0.0, settings.nav_error_m, (n, 3))
        self.banks = {a: EstimatorBank(a, [b for b in self.ids if b != a],
                                       {b: starts[self.index[b]] for b in self.ids},
                                       dt=settings.estimation_dt,
                                       process_noise=settings.process_noise,
                                       measurement_var=settings.measurement_var,
                                       motion_model=settings.motion_model,
                                       initial_states={b: self.x[self.index[b]]
                                                       for b in self.ids},
                                       closed_loop_noise=settings.closed_loop_noise)
                      for a in self.ids}
        # closed loop: what each observer plans for each subject (slot, velocity, facing)
        self._plan_slot = {a: self.x[[self.index[b] for b in self.banks[a].subjects], :3].copy()
                           for a in self.ids}
        self._plan_vel = {a: np.zeros((n - 1, 3)) for a in self.ids}
        self._plan_face = {a: np.repeat(tpos[None], n - 1, axis=0) for a in self.ids}
        self.trackers = {a: self._target_tracker(tpos) for a in self.ids}
        self._tracker_t = dict.fromkeys(self.ids, 0.0)
        self._tracker_fq: dict[float, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self.assignments: dict[str, Assignment] = {}
        # recordings (plain lists, turned into tables at the end)
        self.state_rows: list[tuple[Any, ...]] = []
        self.estimate_blocks: list[tuple[Any, ...]] = []
        self._subject_rows = {a: [self.index[b] for b in self.banks[a].subjects]
                              for a in self.ids}
        self.formation_log: list[tuple[float, bool]] = []
        self.process = env.process(self._run())

    # -- what the link layer asks ----------------------------------------------------------
    def position_of(self, agent: str) -> tuple[float, float, float]:
        """True position now (the channel's geometry)."""
        p = self.x[self.index[agent]]
        return (float(p[0]), float(p[1]), float(p[2]))

    def speed_of(self, agent: str) -> float:
        """True speed through the water now (m/s: the norm of the body velocity u, v, w)."""
        u, v, w = self.x[self.index[agent], 6:9]
        return math.sqrt(float(u * u + v * v + w * w))

    def nav_position(self, agent: str) -> NDArray[np.float64]:
        """Where the agent believes it is (true position plus navigation error)."""
        i = self.index[agent]
        return self.x[i, :3] + self.nav_err[i]

    def message_of(self, agent: str) -> Callable[[float], PositionMessage]:
        """What ``agent`` broadcasts at ``t``: its navigated position, stamped ``t``."""
        def message(t: float) -> PositionMessage:
            p = self.nav_position(agent)
            return PositionMessage(t, float(p[0]), float(p[1]), float(p[2]))
        return message

    def receiver(self, agent: str) -> Callable[[Packet, PositionMessage, RxRecord], None]:
        """The callback the channel calls when a packet is delivered to ``agent``."""
        bank = self.banks[agent]

        def receive(packet: Packet, message: PositionMessage, record: RxRecord) -> None:
            if packet.src in bank.filters:
                bank.update(packet.src, (message.x, message.y, message.z), message.t,
                            self.env.now)
        return receive

    # -- the target tracker ----------------------------------------------------------------
    def _target_tracker(self, start: NDArray[np.float64]) -> KalmanFilter:
        kf = KalmanFilter(dim_x=6, dim_z=3)
        kf.x = np.zeros((6, 1))
        kf.x[:3, 0] = start
        kf.P = np.diag([1.0] * 3 + [1.0] * 3)
        kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
        kf.R = np.eye(3) * (self.s.pinger_noise_m**2 + self.s.nav_error_m**2)
        return kf

    def _track_to(self, agent: str, t: float) -> None:
        dt = t - self._tracker_t[agent]
        if dt > 0:
            kf = self.trackers[agent]
            key = round(dt, 9)
            fq = self._tracker_fq.get(key)
            if fq is None:
                fq = self._tracker_fq[key] = constant_velocity_FQ(dt, self.s.target_process_noise)
            kf.F, kf.Q = fq
            kf.predict()
            self._tracker_t[agent] = t

    def target_estimate(self, agent: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The agent's estimate of the target's position and velocity now."""
        self._track_to(agent, self.env.now)
        kf = self.trackers[agent]
        return kf.x[:3, 0].copy(), kf.x[3:, 0].copy()

    def _ping(self, t: float) -> None:
        tpos, _ = self.target.state(t)
        for a in self.ids:
            rel = tpos - self.x[self.index[a], :3] + self._rng_pinger.normal(
                0.0, self.s.pinger_noise_m, 3)
            self._track_to(a, t)
            self.trackers[a].update((self.nav_position(a) + rel).reshape(3, 1))

    # -- formation -------------------------------------------------------------------------
    def _formation(self, t: float) -> None:
        assert self.s.strategy is not None, "a fleet needs a formation strategy"
        views = []
        for a in self.ids:
            i = self.index[a]
            bank = self.banks[a]
            bank.predict_to(t)
            known = np.empty((len(self.ids), 3))
            for b in self.ids:
                known[self.index[b]] = (self.nav_position(a) if b == a
                                        else bank.estimate(b)[0])
            tpos, tvel = self.target_estimate(a)
            result = self.s.strategy(known, tpos, self.s.radius, **self.s.strategy_options)
            self.assignments[a] = result
            views.append(result)
            points = result.points(tpos, self.s.radius)
            self._slot[i] = points[i]
            self._vel[i] = tvel
            self._face[i] = tpos
            rows = self._subject_rows[a]
            self._plan_slot[a] = points[rows]
            self._plan_vel[a][:] = tvel
            self._plan_face[a][:] = tpos
        self._slot_t = t
        tol = math.radians(self.s.agreement_tolerance_deg)
        self.formation_log.append((t, all(v.agrees_with(views[0], tol) for v in views)))

    def _update_refs(self, t: float) -> None:
        moving_setpoint(self.ref, self._slot, self._vel, self._face, t - self._slot_t,
                        self.x[:, 5])
        # and the thrust that holds the set-point's velocity against drag
        self._ff_thrust = feedforward_thrust(self.ref, self.params, self._force_map)

    def _predict_closed_loop(self, t: float) -> None:
        """One estimator step of every closed-loop filter of every observer, batched: each
        subject steered by its autopilot to the slot its observer planned for it, over the
        step from ``t - predict_step_s`` to ``t``: the reference is the set-point at the step's
        start, as the subject's own autopilot saw it then (the set-point at ``t`` would lead
        the subject by the target's speed times the step)."""
        lead = t - self.s.estimation_dt - self._slot_t
        xs, refs = [], []
        for a in self.ids:
            bank = self.banks[a]
            x = bank.X[:, :, 0]
            ref = moving_setpoint(np.zeros_like(x), self._plan_slot[a], self._plan_vel[a],
                                  self._plan_face[a], lead, x[:, 5])
            xs.append(x)
            refs.append(ref)
        x_next, F = closed_loop_step(np.concatenate(xs), np.concatenate(refs), self.params,
                                     self.gains, self.s.estimation_dt, self._force_map,
                                     method=self.s.predict_method)
        start = 0
        for a in self.ids:
            m = len(self.banks[a].subjects)
            self.banks[a].apply_step(x_next[start:start + m], F[start:start + m])
            start += m

    # -- recording -------------------------------------------------------------------------
    def _record(self, t: float) -> None:
        for a in self.ids:  # the state, then the set-point the autopilot tracks (x y z yaw)
            i = self.index[a]
            self.state_rows.append((t, a, *self.x[i].tolist(),
                                    *self.ref[i, [0, 1, 2, 5]].tolist()))
        tpos, tvel = self.target.state(t)
        speed = float(math.hypot(tvel[0], tvel[1]))
        yaw = math.atan2(tvel[1], tvel[0]) if speed > 0 else 0.0
        self.state_rows.append((t, "target", *tpos.tolist(), 0.0, 0.0, yaw, speed, 0.0,
                                float(tvel[2]), 0.0, 0.0, 0.0, *[math.nan] * 4))
        for a in self.ids:
            bank = self.banks[a]
            bank.predict_to(t)
            # a block per observer: estimates, the upper triangle of their position
            # covariance, and the truth (turned into estimates.parquet at the end)
            P = bank.P
            self.estimate_blocks.append((t, a, bank.subjects, bank.X[:, :3, 0].copy(),
                                         P[:, [0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]],
                                         self.x[self._subject_rows[a], :3]))

    # -- the process -----------------------------------------------------------------------
    def _run(self) -> Generator[simpy.events.Event, Any, None]:
        s = self.s
        dt = 1.0 / s.control_rate_hz
        n = len(self.ids)
        a_nav = math.exp(-dt / s.nav_correlation_s)
        b_nav = s.nav_error_m * math.sqrt(1.0 - a_nav * a_nav)
        periods = {"formation": 1.0 / s.formation_rate_hz, "ping": 1.0 / s.pinger_rate_hz,
                   "record": 1.0 / s.output_rate_hz}
        due = dict.fromkeys(periods, 0)  # in whole periods: exact times, no drift
        closed_loop = s.motion_model == "closed_loop" and n > 1  # one agent: no filters
        est_every = max(1, round(s.estimation_dt / dt))
        k = 0
        while True:
            t = k * dt
            if t > s.duration + 1e-9:
                return
            if closed_loop and k % est_every == 0 and k > 0:
                self._predict_closed_loop(t)
            if due["ping"] * periods["ping"] <= t + 1e-9:
                self._ping(t)
                due["ping"] += 1
            if due["formation"] * periods["formation"] <= t + 1e-9:
                self._formation(t)
                due["formation"] += 1
            self._update_refs(t)
            if due["record"] * periods["record"] <= t + 1e-9:
                self._record(t)
                due["record"] += 1
            nav_state = self.x.copy()
            nav_state[:, :3] += self.nav_err
            # the autopilot (LQR plus the drag feed-forward of the moving set-point) acts on
            # the navigated state; the plant integrates the thrust it delivers
            x_next, _ = autopilot_step(nav_state, self.ref, self.gains, self.params, dt,
                                       s.substeps, feedforward=self._ff_thrust)
            x_next[:, :3] -= self.nav_err  # the controller saw the navigated state
            self.x = x_next
            if k % 1000 == 0:  # the navigation noise, drawn a thousand steps at a time
                draws = self._rng_nav.standard_normal((1000, n, 3))
            self.nav_err = a_nav * self.nav_err + b_nav * draws[k % 1000]
            k += 1
            yield self.env.timeout((k * dt) - self.env.now)

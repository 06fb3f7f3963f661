"""The vehicle agents of a run: the world-side components and the processes that drive them.

Lives here: ``FleetSettings`` (the world-side rates and noises) and ``Fleet``, which wires the
named components, each with its own state,

- ``plant`` (``plant.py``): every vehicle's true state, advanced with its autopilot in one
  batched numpy call per control period;
- ``navigation`` (``navigation.py``): each vehicle's navigation error;
- ``pinger`` (``tracking.py``): each vehicle's fixes of the target;
- ``planner`` (``planner.py``): each vehicle's set-point, as its behaviour commanded it;
- ``recorder`` (``recorder.py``): states, estimates and the formation log, handed to its sink;

to the agents' behaviours (``behaviour/``: the paper's agent, or a plug-in), each running as
its own SimPy process with an ``AgentContext`` that reaches its own vehicle only. One SimPy
process, the clock of the control grid (``control.rate_hz``), does at each tick, in order:

1. the behaviours' batch services (the paper agents' closed-loop EKF predictions);
2. every pinger period: each vehicle's fix of the target, handed to its behaviour;
3. the behaviours whose wake-up is due run (in the order they asked), before
4. the formation log (the views the agents reported), the set-points' references at this tick,
   every output period the recording, and the plant's step with the navigation error's (the
   references and the step in one compiled call, ``Plant.track_and_advance``, when the
   autopilot drives every vehicle: the step is then computed before the record and taken
   after it, which reads the states before the step either way).

The next tick is a SimPy timeout unless nothing is scheduled at or before it: then the world's
environment moves its clock on without an event (``CountingEnvironment.advance_clock``: the
same order of everything, the same event count; about three ticks in five at paper-fig6).

Packets: ``message_of`` gives what a vehicle's periodic broadcast says (its navigated
position, stamped now); ``receiver`` hands a delivered packet to the receiving agent's
behaviour, ``range_receiver`` a range its modem measured; ``set_sender`` wires an agent's
``ctx.send`` to its modem. Not here: the link layer, the models (dynamics, control,
estimation, formation: the sibling packages), the metrics.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import simpy
from numpy.typing import NDArray

from acomms_sim.agent.behaviour.base import (
    AgentContext,
    BatchService,
    Behaviour,
    EstimateBatch,
    Mission,
    RangeFix,
    Reception,
    TargetFix,
    _Wake,
    _WakeQueue,
)
from acomms_sim.agent.control.lqr import LQRGains
from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.navigation import NavigationError
from acomms_sim.agent.planner import Planner, moving_setpoint
from acomms_sim.agent.plant import Plant
from acomms_sim.agent.recorder import EstimateLayout, Recorder
from acomms_sim.agent.tracking import Pinger
from acomms_sim.link.packet import Packet, PositionMessage
from acomms_sim.link.records import RxRecord
from acomms_sim.target import TargetPath

__all__ = ["Fleet", "FleetSettings", "moving_setpoint"]

Sender = Callable[[str, Mapping[str, Any], str | None], None]


@dataclass(frozen=True)
class FleetSettings:
    """The world-side rates and noises (the scenario's values, as plain numbers)."""

    control_rate_hz: float = 20.0
    substeps: int | None = None
    """RK4 steps per control period (None: chosen from the state, see ``auto_substeps``)."""
    pinger_rate_hz: float = 1.0
    pinger_noise_m: float = 0.3
    nav_error_m: float = 0.2
    nav_correlation_s: float = 60.0
    output_rate_hz: float = 10.0
    agreement_tolerance_deg: float = 10.0
    duration: float = 400.0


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
    behaviours : sequence of Behaviour
        One per agent, in agent order.
    start_yaw : ndarray, shape (n,), optional
        Each vehicle's yaw at the start, rad from +x; NaN (or none given): facing the target.
    """

    def __init__(self, env: simpy.Environment, ids: Sequence[str], starts: NDArray[np.float64],
                 target: TargetPath, params: VehicleParams, gains: LQRGains,
                 settings: FleetSettings, rng: Callable[[str], np.random.Generator], *,
                 behaviours: Sequence[Behaviour],
                 start_yaw: NDArray[np.float64] | None = None) -> None:
        self.env = env
        self.ids = list(ids)
        self.index = {a: i for i, a in enumerate(self.ids)}
        n = len(self.ids)
        if len(behaviours) != n:
            raise ValueError(f"{len(behaviours)} behaviours for {n} agents")
        self.s = settings
        self.target = target
        dt = 1.0 / settings.control_rate_hz
        x0 = np.zeros((n, 12))
        x0[:, :3] = starts
        tpos, _ = target.state(0.0)
        facing = np.arctan2(tpos[1] - starts[:, 1], tpos[0] - starts[:, 0])
        x0[:, 5] = (facing if start_yaw is None
                    else np.where(np.isnan(start_yaw), facing, start_yaw))
        self.plant = Plant(x0, params, gains, settings.substeps)
        self.navigation = NavigationError(n, settings.nav_error_m, settings.nav_correlation_s,
                                          dt, rng("nav"))
        self.pinger = Pinger(target, settings.pinger_noise_m, rng("pinger"))
        self.planner = Planner(x0, np.repeat(tpos[None, :], n, axis=0), params)
        self.recorder = Recorder(self.ids, target, math.radians(settings.agreement_tolerance_deg))
        self.mission = Mission(tuple(self.ids), x0.copy(), np.array(tpos, dtype=float), dt)
        self.behaviours = list(behaviours)
        self._senders: dict[str, Sender] = {}
        self._wakes = _WakeQueue()
        self._plans: list[Any] = []
        self._tick_t: float | None = None
        self._subject_rows: dict[tuple[str, ...], NDArray[np.intp]] = {}
        self.contexts = [self._context(i, a) for i, a in enumerate(self.ids)]
        for b, ctx in zip(self.behaviours, self.contexts, strict=True):
            b.setup(ctx)
        self.services: list[BatchService] = []
        for cls in dict.fromkeys(type(b) for b in self.behaviours):
            service = cls.batch_service([b for b in self.behaviours if type(b) is cls])
            if service is not None:
                self.services.append(service)
        # every agent's estimates at once, when one behaviour class that can drives them all
        self._estimate_batch: EstimateBatch | None = None
        kinds = list(dict.fromkeys(type(b) for b in self.behaviours))
        if len(kinds) == 1:
            self._estimate_batch = kinds[0].batch_estimates(self.behaviours)
        self._batch_stacked = getattr(self._estimate_batch, "stacked", None)
        # every agent's target fixes at once, likewise (a class method, ``batch_fixes``)
        fixes = getattr(kinds[0], "batch_fixes", None) if len(kinds) == 1 else None
        self._fix_batch: Any = fixes(self.behaviours) if fixes is not None else None
        self._batch_pending = getattr(self._estimate_batch, "pending", None)
        if self._estimate_batch is not None:
            subjects = self._estimate_batch.subjects
            self._batch_rows = self._rows_of([s for ss in subjects for s in ss])
            bounds = np.cumsum([0, *map(len, subjects)]).tolist()
            self._batch_layout = EstimateLayout(tuple(
                (a, tuple(ss), bounds[j], bounds[j + 1])
                for j, (a, ss) in enumerate(zip(self.ids, subjects, strict=True))))
        # the agents' processes first, so that each asks for its first wake-up before the
        # clock's first tick
        self.agent_processes = [env.process(b.run(ctx))
                                for b, ctx in zip(self.behaviours, self.contexts, strict=True)]
        self.process = env.process(self._run())

    # -- the contexts -----------------------------------------------------------------------
    def _context(self, i: int, agent: str) -> AgentContext:
        env, plant, nav, planner = self.env, self.plant, self.navigation, self.planner

        def navigation() -> NDArray[np.float64]:
            state = plant.x[i].copy()
            state[:3] += nav.err[i]
            return state

        def position() -> NDArray[np.float64]:  # (navigation()[:3]: the same sums)
            return self.nav_position(agent)

        def tick_time() -> float:
            return env.now if self._tick_t is None else self._tick_t

        def command_setpoint(position: NDArray[np.float64], velocity: NDArray[np.float64],
                             face: NDArray[np.float64] | None, yaw: float | None,
                             t0: float) -> None:
            plant.release(i)
            planner.command(i, position, velocity, face, yaw, t0)

        def send(kind: str, fields: Mapping[str, Any], dst: str | None) -> None:
            sender = self._senders.get(agent)
            if sender is None:
                raise RuntimeError(f"{agent} has no modem to send with")
            sender(kind, fields, dst)

        return AgentContext(
            agent, self.mission, clock=lambda: env.now, tick_time=tick_time,
            navigation=navigation, schedule_wake=self._wakes.push,
            new_event=lambda: _Wake(env), send=send, command_setpoint=command_setpoint,
            command_thrust=lambda thrust: plant.command_thrust(i, thrust),
            record_plan=self._plans.append, position=position)

    def set_sender(self, agent: str, send: Sender) -> None:
        """Wire ``agent``'s ``ctx.send`` to its modem: ``send(kind, fields, dst)``."""
        self._senders[agent] = send

    # -- what the link layer asks ----------------------------------------------------------
    def position_of(self, agent: str) -> tuple[float, float, float]:
        """True position now (the channel's geometry)."""
        return self.plant.positions()[self.index[agent]]

    def speed_of(self, agent: str) -> float:
        """True speed through the water now (m/s: the norm of the body velocity u, v, w)."""
        return self.plant.speed(self.index[agent])

    def nav_position(self, agent: str) -> NDArray[np.float64]:
        """Where the agent believes it is (true position plus navigation error)."""
        i = self.index[agent]
        return self.plant.x[i, :3] + self.navigation.err[i]

    def message_of(self, agent: str) -> Callable[[float], PositionMessage]:
        """What ``agent`` broadcasts at ``t``: its navigated position, stamped ``t``."""
        i, plant, navigation = self.index[agent], self.plant, self.navigation

        def message(t: float) -> PositionMessage:
            # nav_position's sums as floats: the true position from the plant's list (made
            # once a step, the channel reads it too) plus the error, without numpy's calls
            px, py, pz = plant.positions()[i]
            ex, ey, ez = navigation.err[i].tolist()
            return PositionMessage(t, px + ex, py + ey, pz + ez)
        return message

    def receiver(self, agent: str) -> Callable[[Packet, Any, RxRecord], None]:
        """The callback the channel calls when a packet is delivered to ``agent``: the
        reception goes to the agent's behaviour (``on_message``)."""
        behaviour, ctx, env = self.behaviours[self.index[agent]], self.contexts[
            self.index[agent]], self.env

        def receive(packet: Packet, message: Any, record: RxRecord) -> None:
            now = env.now
            t_sent = float(getattr(message, "t", packet.t_gen))
            fields = ({"x": message.x, "y": message.y, "z": message.z}
                      if isinstance(message, PositionMessage)
                      else dict(getattr(message, "fields", {}) or {}))
            behaviour.on_message(ctx, Reception(now, packet.src, packet.kind, fields, t_sent,
                                                now - t_sent, record.snr_db, record.range_m))
        return receive

    def range_receiver(self, agent: str) -> Callable[[str, float, float, bool], None]:
        """The callback the channel calls with each range ``agent``'s modem measures: it goes
        to the agent's behaviour (``on_range``)."""
        behaviour, ctx, env = self.behaviours[self.index[agent]], self.contexts[
            self.index[agent]], self.env

        def receive(other: str, range_m: float, t_range: float, two_way: bool) -> None:
            behaviour.on_range(ctx, RangeFix(env.now, other, range_m, t_range, two_way))
        return receive

    # -- compatibility: what the recorder holds ---------------------------------------------
    @property
    def state_rows(self) -> list[tuple[Any, ...]]:
        return self.recorder.state_rows

    @property
    def estimate_blocks(self) -> list[tuple[Any, ...]]:
        return self.recorder.estimate_blocks

    @property
    def formation_log(self) -> list[tuple[float, bool]]:
        return self.recorder.formation_log

    @property
    def x(self) -> NDArray[np.float64]:
        """The true states (n, 12) (the plant's)."""
        return self.plant.x

    # -- each tick --------------------------------------------------------------------------
    def _ping(self, t: float) -> None:
        x = self.plant.x
        n = len(x)
        relative, world = np.empty((n, 3)), np.empty((n, 3))
        # each fix relative to the vehicle, and the target's position from its navigated one
        self.pinger.fixes(t, x, self.navigation.err, relative, world)
        batch = self._fix_batch
        if batch is not None:  # (every agent's on_target_fix at once)
            batch.update(t, world)
            return
        for i, (rel, pos) in enumerate(zip(relative, world, strict=True)):
            self.behaviours[i].on_target_fix(self.contexts[i], TargetFix(t, rel, pos))

    def _rows_of(self, subjects: Sequence[str]) -> NDArray[np.intp]:
        """The agent indices of ``subjects`` (kept: a bank's subjects do not change)."""
        key = tuple(subjects)
        rows = self._subject_rows.get(key)
        if rows is None:
            rows = self._subject_rows[key] = np.array([self.index[s] for s in key],
                                                      dtype=np.intp)
        return rows

    def _record(self, t: float) -> None:
        x = self.plant.x
        recorder = self.recorder
        batch = self._estimate_batch
        if batch is not None:
            pending = self._batch_pending
            if pending is not None and recorder.record_batch(
                    t, x, self.planner.ref, pending, self._batch_rows, self._batch_layout):
                return  # (the prediction, the gathering and the rows in one compiled call)
            stacked = self._batch_stacked
            if stacked is not None:  # the estimates and the truths gathered at once
                positions, cov6, truths = stacked(t, x, self._batch_rows)
            else:
                positions, cov6 = batch(t)
                truths = x[:, :3].take(self._batch_rows, 0)
            recorder.record_stacked(t, x, self.planner.ref, self._batch_layout, positions,
                                    cov6, truths)
            return
        recorder.states(t, x, self.planner.ref)
        for b, a in zip(self.behaviours, self.ids, strict=True):
            est = b.estimates(t)
            if est is not None:
                subjects, positions, cov6 = est
                self.recorder.estimates(t, a, subjects, positions, cov6,
                                        x[self._rows_of(subjects), :3])
        self.recorder.emit()  # to its sink (memory, or the runner's streamed tables)

    def _run(self) -> Generator[simpy.events.Event, Any, None]:
        s, env = self.s, self.env
        dt = 1.0 / s.control_rate_hz
        ping_period, record_period = 1.0 / s.pinger_rate_hz, 1.0 / s.output_rate_hz
        pings = records = 0  # in whole periods: exact times, no drift
        ping_at = record_at = 0.0  # the next of each: pings * ping_period, ...
        end = s.duration + 1e-9
        services, wakes, plans = self.services, self._wakes.entries, self._plans
        tocks = [tock for tock in (getattr(s, "tock", None) for s in services)
                 if tock is not None]
        planner, plant, navigation = self.planner, self.plant, self.navigation
        # the clock's next tick without an event when nothing comes before it (a world's
        # CountingEnvironment; a plain or real-time environment: always the event)
        advance_clock = getattr(env, "advance_clock", None)
        k = 0
        while True:
            t = k * dt
            if t > end:
                return
            self._tick_t = t
            for service in services:
                service.tick(k, t)
            if ping_at <= t + 1e-9:
                self._ping(t)
                pings += 1
                ping_at = pings * ping_period
            if wakes and wakes[0][0] <= t + 1e-9:
                for event in self._wakes.due(t):
                    event.fire(t)
                # the woken behaviours run now, ahead of everything else at this instant
                # (their events and this one are URGENT), then this tick goes on
                resume = _Wake(env)
                resume.fire(None)
                yield resume
            if plans:
                self.recorder.plans(t, plans)
                plans.clear()  # (the contexts append to this list)
            for tock in tocks:
                tock(k, t)
            # the references at t and the plant's step in one call where it can (the step
            # taken after the record, which reads the states before it: the same bits)
            x_next = plant.track_and_advance(planner, navigation.err, t, dt)
            if x_next is None:
                planner.update_at(t, plant.x)
            if record_at <= t + 1e-9:
                self._record(t)
                records += 1
                record_at = records * record_period
            if x_next is None:
                plant.step(navigation.err, planner.ref, None, dt)
            else:
                plant.x = x_next
            navigation.step(k)
            self._tick_t = None
            k += 1
            delay = (k * dt) - env.now
            if advance_clock is None or not advance_clock(delay):
                yield env.timeout(delay)

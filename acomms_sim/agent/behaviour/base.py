"""What an agent's decision logic sees and does: the behaviour interface.

Lives here: ``Behaviour`` (the base class every agent behaviour derives from, the built-in
``paper`` one included), ``AgentContext`` (what a running behaviour is handed: its id, the
clock, its own navigation, its sensor readings, its modem, its vehicle's commands),
``Mission`` (what every agent knows before the start), the readings it receives
(``TargetFix``, ``Reception``) and ``BatchService`` (how behaviours of one kind may share heavy
numerics across agents). Not here: the built-in behaviour (``paper.py``), the vehicles'
physics and autopilot (``acomms_sim.agent.plant``), the world-side sensors and the scheduling
of the processes (``acomms_sim.agent.fleet``).

Each agent's behaviour runs as its own SimPy process, ``behaviour.run(ctx)``, a generator that
yields the events the context hands out (``ctx.sleep``, ``ctx.until``). The world advances the
vehicles on the control grid (``control.rate_hz``); a behaviour woken at a control tick runs
before the autopilot acts at that tick, so a set-point commanded then is tracked from that
tick on. Between its wake-ups a behaviour hears of the world through two callbacks, called
synchronously when the reading happens: ``on_target_fix`` (the pinger, at
``sensing.pinger_rate_hz``), ``on_message`` (a delivered packet, with its reception record)
and ``on_range`` (a range the modem measured, with ``comms.clocks`` or
``comms.ranging.two_way``).

What a real vehicle could not know is not in the context: the context holds no reference to
the world, the plant, the channel or the other agents. Its own position comes from the
navigation filter (the true position plus the navigation error, ``sensing.nav_error_m``), the
target from the pinger, the others only from what their packets say. (Python cannot hide a
private attribute from a determined reader; the interface is the public names documented here,
and ``tests/agent/test_behaviour.py`` checks that none of them reaches the truth.)
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Generator, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
import simpy
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict

__all__ = ["AgentContext", "BatchService", "Behaviour", "EstimateBatch", "Mission", "NoParams",
           "RangeFix", "Reception", "TargetFix"]


class NoParams(BaseModel):
    """The parameters of a behaviour that has none (any key given is an error)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


@dataclass(frozen=True)
class Mission:
    """What every agent knows before the start: the mission plan.

    Attributes
    ----------
    ids : tuple of str
        The vehicle agents, in agent order (the order of ``agents`` in the scenario).
    start_states : ndarray, shape (n, 12)
        Each vehicle's planned state at the start (position m, attitude rad, velocities,
        rates: the vehicles start at rest at their planned positions and headings).
    target_start : ndarray, shape (3,)
        Where the target is at the start (m): the tagged animal is found before the mission.
    control_period_s : float
        The control grid (``1 / control.rate_hz``): behaviours wake on its ticks.
    """

    ids: tuple[str, ...]
    start_states: NDArray[np.float64]
    target_start: NDArray[np.float64]
    control_period_s: float

    def index(self, agent: str) -> int:
        """The agent's row in ``start_states`` (its place in agent order)."""
        return self.ids.index(agent)


@dataclass(frozen=True)
class TargetFix:
    """One pinger fix of the target, as the agent measured it.

    Attributes
    ----------
    t : float
        s, when it was taken.
    relative : ndarray, shape (3,)
        The target's position relative to the vehicle (m, world axes), with the pinger's
        noise (``sensing.pinger_noise_m`` per axis).
    position : ndarray, shape (3,)
        ``relative`` added to the vehicle's navigated position: the target in world
        coordinates as the agent can know it (both errors in it).
    """

    t: float
    relative: NDArray[np.float64]
    position: NDArray[np.float64]


@dataclass(frozen=True)
class Reception:
    """A packet delivered to this agent's modem.

    Attributes
    ----------
    t : float
        s, when it was delivered.
    src : str
        The sender.
    kind : str
        The message kind (``position``: the own-position broadcast).
    fields : mapping
        The decoded message's fields (for ``position``: ``x``, ``y``, ``z`` in m, the sender's
        navigated position, as encoded on air).
    t_sent : float
        s, the time stamp the sender put on the message (when it was generated).
    delay_s : float
        ``t - t_sent``: queueing, airtime and propagation.
    snr_db : float or None
        The signal-to-noise ratio the modem measured (dB; None where the link has no budget).
    range_m : float or None
        With ranging on (``comms.clocks``): the one-way travel-time range the modem measured
        (m), its clock errors in it; else None.

    Notes
    -----
    Only what a modem reports: not the channel's own record (its true distance and
    propagation delay are the channel's internals).
    """

    t: float
    src: str
    kind: str
    fields: Mapping[str, Any]
    t_sent: float
    delay_s: float
    snr_db: float | None = None
    range_m: float | None = None


@dataclass(frozen=True)
class RangeFix:
    """A range this agent's modem measured to another node (``comms.clocks``: one way, on
    every delivered packet; ``comms.ranging.two_way``: on the reply to each of its pings).

    Attributes
    ----------
    t : float
        s, when the modem reported it (the packet's last bit).
    src : str
        The other node.
    range_m : float
        m, the range, with the modem's errors in it (clocks, timing jitter).
    t_range : float
        s, the time the range is of: one way, when the packet left (the arrival less the
        travel time); two way, halfway between the ping leaving and the reply leaving.
    two_way : bool
        Whether it is a two-way (ping) range.
    """

    t: float
    src: str
    range_m: float
    t_range: float
    two_way: bool


class _Wake(simpy.Event):
    """An event the fleet fires at a control tick, ahead of the ordinary events of that instant
    (SimPy's URGENT priority), so that a woken behaviour runs before the autopilot acts."""

    def fire(self, value: Any) -> None:
        self._ok = True
        self._value = value
        self.env.schedule(self, simpy.core.URGENT)


class AgentContext:
    """What one agent's behaviour is handed when it starts (and all it is handed).

    Parameters
    ----------
    agent : str
        The agent's id.
    mission : Mission
    clock : callable
        ``clock() -> float``: the simulated time now (s).
    tick_time : callable
        ``tick_time() -> float``: the time of the control tick being processed (or ``clock()``
        between ticks): set-points are stamped with it.
    navigation : callable
        ``navigation() -> ndarray (12,)``: the agent's navigated state now.
    position : callable, optional
        ``position() -> ndarray (3,)``: its first three (the same values, without the whole
        state: a paper agent asks at every plan); default ``navigation()[:3]``.
    schedule_wake : callable
        ``schedule_wake(t, event)``: fire ``event`` at the first control tick at or after ``t``.
    new_event : callable
        ``new_event() -> simpy.Event`` (a ``_Wake``) bound to the run's environment.
    send : callable
        ``send(kind, fields, dst) -> None``: hand a message to the agent's modem.
    command_setpoint : callable
        ``command_setpoint(position, velocity, face, yaw, t0)``: the autopilot's set-point.
    command_thrust : callable
        ``command_thrust(thrust_N)``: bypass the autopilot.
    record_plan : callable
        ``record_plan(assignment)``: tell the recorder the formation this agent computed.

    Notes
    -----
    Behaviours do not build contexts; the fleet does, from callables that each read or
    write this one agent's part only. The names below are the interface.
    """

    def __init__(self, agent: str, mission: Mission, *, clock: Callable[[], float],
                 tick_time: Callable[[], float],
                 navigation: Callable[[], NDArray[np.float64]],
                 schedule_wake: Callable[[float, Any], None],
                 new_event: Callable[[], Any],
                 send: Callable[[str, Mapping[str, Any], str | None], None],
                 command_setpoint: Callable[..., None],
                 command_thrust: Callable[[NDArray[np.float64]], None],
                 record_plan: Callable[[Any], None],
                 position: Callable[[], NDArray[np.float64]] | None = None) -> None:
        self.id = agent
        self.mission = mission
        self.inbox: list[Reception] = []
        """Receptions not yet taken (``Behaviour.on_message``'s default appends here)."""
        self.target_fixes: list[TargetFix] = []
        """Pinger fixes not yet taken (``Behaviour.on_target_fix``'s default appends here)."""
        self.range_fixes: list[RangeFix] = []
        """Ranges not yet taken (``Behaviour.on_range``'s default appends here)."""
        self._clock = clock
        self._tick_time = tick_time
        self._navigation = navigation
        self._position = position
        self._schedule_wake = schedule_wake
        self._new_event = new_event
        self._send = send
        self._command_setpoint = command_setpoint
        self._command_thrust = command_thrust
        self._record_plan = record_plan

    # -- time -------------------------------------------------------------------------------
    @property
    def now(self) -> float:
        """s, the simulated time now."""
        return self._clock()

    def until(self, t: float) -> simpy.Event:
        """An event that fires at the first control tick at or after ``t`` (s; within 1 ns) that
        is still to come, before the autopilot acts at it; its value is the tick's time.

        Examples
        --------
        In a behaviour's ``run``: ``t = yield ctx.until(10.0)``.
        """
        event = self._new_event()
        self._schedule_wake(float(t), event)
        return event

    def sleep(self, dt_s: float) -> simpy.Event:
        """``until(now + dt_s)``."""
        return self.until(self.now + float(dt_s))

    # -- sensors ----------------------------------------------------------------------------
    def navigation(self) -> NDArray[np.float64]:
        """The agent's navigated state now, shape (12,): position (m, with the navigation
        error), attitude (roll, pitch, yaw rad from +x), body velocities (m/s) and body rates
        (rad/s) as its attitude and velocity sensors give them."""
        return self._navigation()

    def position(self) -> NDArray[np.float64]:
        """The agent's navigated position now (m), shape (3,)."""
        if self._position is not None:
            return self._position()
        return self._navigation()[:3]

    def take_inbox(self) -> list[Reception]:
        """The receptions in ``inbox``, oldest first, emptying it."""
        out, self.inbox = self.inbox, []
        return out

    # -- the modem --------------------------------------------------------------------------
    def send(self, kind: str, fields: Mapping[str, Any], dst: str | None = None) -> None:
        """Hand a message to the agent's modem now (it queues it; the MAC decides when it goes
        on air).

        Parameters
        ----------
        kind : str
            The message kind; built in: ``position`` with ``fields`` ``x``, ``y``, ``z`` (m).
        fields : mapping
            The message's fields.
        dst : str, optional
            The receiver; None broadcasts.

        Raises
        ------
        ValueError
            An unknown kind, missing fields, or a destination the kind cannot take.
        """
        self._send(kind, fields, dst)

    # -- the vehicle ------------------------------------------------------------------------
    def command_setpoint(self, position: ArrayLike, velocity: ArrayLike = (0.0, 0.0, 0.0),
                         *, face: ArrayLike | None = None, yaw: float | None = None) -> None:
        """Steer the vehicle with the built-in autopilot (LQR with drag feed-forward).

        The set-point is ``position`` (m, world) at the current control tick, moving with
        ``velocity`` (m/s, world; fed forward as a body-velocity reference) from then on. The
        yaw faces the point ``face`` (moving with ``velocity`` too) if given, else holds
        ``yaw`` (rad from +x) if given, else the vehicle's navigated yaw now. Holds until the
        next command.
        """
        p = np.asarray(position, dtype=np.float64).reshape(3)
        v = np.asarray(velocity, dtype=np.float64).reshape(3)
        f = None if face is None else np.asarray(face, dtype=np.float64).reshape(3)
        if f is None and yaw is None:
            yaw = float(self._navigation()[5])
        self._command_setpoint(p, v, f, yaw, self._tick_time())

    def command_thrust(self, thrust_N: ArrayLike) -> None:
        """Command the vehicle's thrusters directly (N, one per thruster, before the thruster
        curve's limits), bypassing the autopilot until the next ``command_setpoint``."""
        self._command_thrust(np.asarray(thrust_N, dtype=np.float64))

    def record_plan(self, assignment: Any) -> None:
        """Report the formation this agent computed at this tick
        (``acomms_sim.agent.formation.Assignment``) for the agreement metric: the recorder
        keeps it; no other agent sees it."""
        self._record_plan(assignment)


class Behaviour:
    """Base class of an agent's decision logic (built-in: ``paper``; a plug-in: a subclass
    named in ``agents.behaviour``).

    Attributes
    ----------
    Params : type of pydantic.BaseModel
        The behaviour's parameters (the keys of the ``behaviour`` mapping other than ``kind``),
        validated when the scenario is loaded; errors are located like the built-ins'.

    Notes
    -----
    Built as ``cls(params)`` once per agent (``params`` a ``Params`` instance); ``setup(ctx)``
    is called before the run, then ``run(ctx)`` is started as a SimPy process (agents in
    agent order). Draw random numbers from nothing (a behaviour that needs
    noise should take a seed in its ``Params`` and make its own ``numpy.random.Generator``,
    so runs replay).
    """

    Params: ClassVar[type[BaseModel]] = NoParams

    def __init__(self, params: BaseModel | None = None) -> None:
        self.params = params if params is not None else self.Params()

    def setup(self, ctx: AgentContext) -> None:
        """Called once before the run starts, with the context ``run`` will get (build filters
        from ``ctx.mission`` here). The default does nothing."""

    def run(self, ctx: AgentContext) -> Generator[simpy.Event, Any, None]:
        """The agent's process: yield ``ctx.until(t)`` / ``ctx.sleep(dt)`` between decisions.
        The default does nothing (the vehicle holds its start)."""
        return
        yield  # pragma: no cover - makes this a generator

    def on_target_fix(self, ctx: AgentContext, fix: TargetFix) -> None:
        """A pinger fix was taken (default: appended to ``ctx.target_fixes``)."""
        ctx.target_fixes.append(fix)

    def on_message(self, ctx: AgentContext, reception: Reception) -> None:
        """A packet was delivered to the agent (default: appended to ``ctx.inbox``)."""
        ctx.inbox.append(reception)

    def on_range(self, ctx: AgentContext, fix: RangeFix) -> None:
        """The modem measured a range (default: appended to ``ctx.range_fixes``)."""
        ctx.range_fixes.append(fix)

    def estimates(self, t: float) -> tuple[list[str], NDArray[np.float64],
                                           NDArray[np.float64]] | None:
        """For the recorder (estimates.parquet): the agents this one estimates, their estimated
        positions (m, 3) and position covariances (m, 6: xx yy zz xy xz yz) at ``t``; None
        (the default) records nothing."""
        return None

    @classmethod
    def batch_service(cls, agents: list[Behaviour]) -> BatchService | None:
        """A service that does heavy numerics for every agent of this class at once (called
        once, with the built agents of this class in agent order); None: none."""
        return None

    @classmethod
    def batch_estimates(cls, agents: list[Behaviour]) -> EstimateBatch | None:
        """``estimates`` of every agent at once, for a run whose agents are all of this class
        (called once, after ``batch_service``, with the agents in agent order): what the
        recorder then reads at each output period instead of asking each agent. None (the
        default): it asks each agent."""
        return None

    @classmethod
    def batch_fixes(cls, agents: list[Behaviour]) -> Any:
        """``on_target_fix`` of every agent at once, for a run whose agents are all of this
        class (called once, with the agents in agent order): an object whose ``update(t,
        world)`` the pinger then calls with every fix's world position (n, 3) instead of
        calling each agent's ``on_target_fix`` (``PaperAgent``'s: its trackers as one
        ``tracking.TrackerBatch``). None (the default): each agent's ``on_target_fix``."""
        return None


@runtime_checkable
class BatchService(Protocol):
    """Numerics shared by the agents of one behaviour class (the paper agents' closed-loop
    EKF predictions, in one call for all of them)."""

    def tick(self, k: int, t: float) -> None:
        """Called at every control tick ``k`` (time ``t``), before the sensors and the
        behaviours. A service may also have ``tock(k, t)`` (optional): called later in the
        tick, once the behaviours woken at it have run (their plans made), before the
        plant's step and the record."""
        ...


@runtime_checkable
class EstimateBatch(Protocol):
    """Every agent's ``estimates`` at once (``Behaviour.batch_estimates``).

    ``subjects``: per agent, in agent order, the agents it estimates (its ``estimates``'
    first item, fixed for the run). Called with ``t``, it returns what each agent's
    ``estimates(t)`` would, stacked in that order: the positions (M, 3) and the position
    covariances (M, 6: xx yy zz xy xz yz), M the total number of subjects. It may also have
    ``stacked(t, x, rows)``, returning those two and the subjects' true positions
    ``x[rows, :3]`` (M, 3) at once (what the fleet's record calls, if it is there), and
    ``pending(t)``: the filters' arrays and the constant-velocity prediction to ``t`` still to
    make, for the recorder's one compiled call (``PaperEstimates.pending``; the record uses it
    first, if it is there).
    """

    subjects: list[list[str]]

    def __call__(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...


@dataclass
class _WakeQueue:
    """Wake-ups in order of time, then of request (a heap would reorder equal times)."""

    entries: list[tuple[float, int, Any]] = field(default_factory=list)
    seq: int = 0

    def push(self, t: float, event: Any) -> None:
        self.seq += 1
        # (t, seq) orders the entries: seq is unique, so the events are never compared
        bisect.insort(self.entries, (t, self.seq, event))

    def due(self, t: float) -> list[Any]:
        """The events due at tick time ``t`` (within 1 ns), removed, in order."""
        out = []
        while self.entries and self.entries[0][0] <= t + 1e-9:
            out.append(self.entries.pop(0)[2])
        return out

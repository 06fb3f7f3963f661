"""The World: the SimPy environment, the random streams, the link layer and the nodes.

Lives here: ``Streams`` (every random draw of a run comes from a named
``numpy.random.Generator`` derived from the run's seed), ``World`` (the container the scenario
builder fills, and ``run``, which advances simulated time in chunks so that a progress bar can
be drawn and an interrupt honoured between chunks), ``RunStats`` and ``RunInterrupted`` with
``interrupt_if_stepping`` (how a signal handler stops a run at once, between two bytecodes of
whatever event is being processed, however long each simulated second takes). Not here:
building a world from a scenario (``scenario/build.py``), or writing outputs (the sinks, the
CLI).

Streams are keyed by name, not by order of creation, so adding a component never shifts the
draws of another (SimPy's "defense of design"; ns-3's ``AssignStreams``).
"""

from __future__ import annotations

import contextlib
import gc
import threading
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import simpy
import simpy.rt

from acomms_sim.interrupt import Interrupted
from acomms_sim.link.channel import Channel
from acomms_sim.link.hooks import TraceHooks
from acomms_sim.link.loss.schedule import DropoutSchedule
from acomms_sim.link.messages import MessageEndpoint
from acomms_sim.link.modem import Modem
from acomms_sim.link.traffic import Broadcaster, PacketIds


class RunInterrupted(Interrupted):
    """Raised inside a run's event loop (by a signal handler, through
    :func:`interrupt_if_stepping`) to stop it where it is; ``World.run`` catches it and returns
    ``RunStats.interrupted``. A BaseException, like KeyboardInterrupt, so that no model's
    ``except Exception`` swallows it."""


class _LoopState(threading.local):
    """This thread's run loop: how deep in ``World.run`` it is, how deep in deferred blocks,
    and whether an interrupt waits for their end (class attributes: each thread's defaults,
    so that the recorder's block at every output period reads them without ``getattr``)."""

    depth = 0
    deferred = 0
    pending = False


_loop = _LoopState()


def interrupt_if_stepping() -> None:
    """Raise RunInterrupted if this thread is inside ``World.run``'s event loop (for a signal
    handler: outside the loop, the caller's flag is polled between chunks instead); inside
    :func:`interrupts_deferred`, when that block ends."""
    if _loop.depth > 0:
        if _loop.deferred > 0:
            _loop.pending = True
            return
        raise RunInterrupted


class _Deferred:
    """The context manager :func:`interrupts_deferred` returns (a class, not a generator: the
    recorder enters it at every output period, and contextlib's generator machinery cost some
    2 us a time)."""

    __slots__ = ()

    def __enter__(self) -> None:
        _loop.deferred += 1

    def __exit__(self, *exc: object) -> None:
        _loop.deferred -= 1
        if _loop.pending:
            end_deferred()


_DEFERRED = _Deferred()

run_loop = _loop
"""This thread's run-loop state, for a block at every output period that defers interrupts
inline, without the context manager's calls (``trace.tables.TableSink.sample_parts``):
``run_loop.deferred += 1``, then in its ``finally`` ``run_loop.deferred -= 1`` and, if
``run_loop.pending``, :func:`end_deferred`. Elsewhere use :func:`interrupts_deferred`."""


def end_deferred() -> None:
    """The end of a deferred block (its count already taken back) when an interrupt waits:
    raise RunInterrupted if it was the outermost."""
    if _loop.pending and _loop.deferred == 0:
        _loop.pending = False
        raise RunInterrupted


def interrupts_deferred() -> contextlib.AbstractContextManager[None]:
    """A block that an interrupt does not cut in two: :func:`interrupt_if_stepping` called
    inside it stops the run when it ends (a row group of states.parquet is written whole or
    not begun)."""
    return _DEFERRED


class Streams:
    """Named, independent random streams derived from one seed.

    Examples
    --------
    >>> a = Streams(1).get("loss/auv1->auv2").random()
    >>> b = Streams(1).get("loss/auv1->auv2").random()
    >>> a == b
    True
    """

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)

    def get(self, name: str) -> np.random.Generator:
        """The stream called ``name`` (the same name always gives the same stream)."""
        key = zlib.crc32(name.encode("utf-8"))
        return np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(key,)))


class CountingEnvironment(simpy.Environment):
    """A SimPy environment that can say how many events were scheduled on it
    (``metrics.runtime.events``), without a cost per event: SimPy numbers every scheduled event
    from a counter, and reading it once at the end takes one number from it."""

    _ticks_without_event = 0
    """Clock steps taken by ``advance_clock`` in place of an event."""

    @property
    def events_scheduled(self) -> int:
        """Events scheduled so far (read sparingly: each read takes one id), counting each
        step of ``advance_clock`` as the event it stands for."""
        return next(self._eid) + self._ticks_without_event  # type: ignore[attr-defined]

    def advance_clock(self, delay: float) -> bool:
        """Move the clock ``delay`` on now, as a timeout of ``delay`` would once processed,
        if no event is scheduled at or before that time (then none could come between:
        what the caller does next is what it would do when its timeout fired, in the same
        order with every other event), and say whether it did. A process's clock tick that
        nothing else happens before (the fleet's control grid) continues without an event
        through SimPy's queue (docs/performance.md, ninth pass)."""
        t = self._now + delay
        queue = self._queue
        if queue and queue[0][0] <= t:
            return False
        self._now = t
        self._ticks_without_event += 1
        return True


class CountingRealtimeEnvironment(simpy.rt.RealtimeEnvironment, CountingEnvironment):
    """The real-time environment of the interactive mode: ``factor`` wall seconds per
    simulated second (``1 / speed-up``), not strict (a slow frame is not an error)."""

    def __init__(self, factor: float = 1.0) -> None:
        simpy.rt.RealtimeEnvironment.__init__(self, 0.0, factor=factor, strict=False)

    def advance_clock(self, delay: float) -> bool:
        """Never (each step waits for the wall clock: an event's)."""
        return False


@dataclass
class RunStats:
    """What a run cost: wall time, simulated time reached, events processed."""

    wall_s: float
    sim_time_s: float
    events: int
    interrupted: bool

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.sim_time_s / self.wall_s if self.wall_s > 0 else float("inf")


@dataclass
class World:
    """Everything a run needs, wired by the scenario builder.

    Parameters
    ----------
    name : str
        The scenario's name.
    seed : int
    duration : float
        s; the run covers ``[0, duration]``, then packets still on air are resolved.
    nodes : list of str
        Node ids in agent order.
    """

    name: str
    seed: int
    duration: float
    nodes: list[str]
    env: CountingEnvironment = field(default_factory=CountingEnvironment)
    hooks: TraceHooks = field(default_factory=TraceHooks)
    streams: Streams = field(init=False)
    schedule: DropoutSchedule = field(default_factory=DropoutSchedule)
    channel: Channel | None = None
    modems: dict[str, Modem] = field(default_factory=dict)
    broadcasters: dict[str, Broadcaster] = field(default_factory=dict)
    endpoints: dict[str, MessageEndpoint] = field(default_factory=dict)
    """Per node: its end of the user-defined messages (``messages:``): ``send(kind, fields,
    dst=None)``, ``on_message``, ``provide`` (empty without ``messages:``)."""
    packet_ids: PacketIds = field(default_factory=PacketIds)
    fleet: Any = None
    """The vehicle agents (``agent.fleet.Fleet``), if any."""
    tickers: list[Callable[[], None]] = field(default_factory=list)
    """Called each time simulated time has advanced (the trace sink flushes on the clock)."""
    starters: list[Callable[[World], None]] = field(default_factory=list)
    """Called once when the run starts (agent processes register themselves here)."""
    position_of: Callable[[str], tuple[float, float, float]] = field(
        default=lambda node: (0.0, 0.0, 0.0))
    """Where a node is now (m; the builder wires it to the fleet and the static nodes)."""
    speed_of: Callable[[str], float] = field(default=lambda node: 0.0)
    """How fast a node moves now (m/s; 0 for a static node)."""
    placed: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    """Nodes put somewhere by ``place``, overriding where the simulation has them."""
    clock_events: int = 0
    """Events the run loop itself scheduled (two per ``env.run(until=...)``): they depend on
    how the loop chunked wall time, so ``events`` leaves them out."""

    def __post_init__(self) -> None:
        self.streams = Streams(self.seed)

    def place(self, node: str, position: tuple[float, float, float]) -> None:
        """Put ``node`` at ``position`` (m) from now on, for the channel and for whatever asks
        the world where nodes are (conditional dropouts): an external program reporting
        where its vehicle is (``acomms_sim.emulate``). Its speed stays the simulated one."""
        p = (float(position[0]), float(position[1]), float(position[2]))
        if not self.placed:
            inner, placed = self.position_of, self.placed

            def position_of(n: str) -> tuple[float, float, float]:
                q = placed.get(n)
                return inner(n) if q is None else q

            self.position_of = position_of
        self.placed[node] = p
        if self.channel is not None:
            self.channel.place(node, p)

    def start(self) -> None:
        """Start what registered itself to start with the run (once)."""
        for start in self.starters:
            start(self)
        self.starters = []

    def advance_to(self, t: float) -> None:
        """Simulate up to (not including the events at) time ``t``."""
        if t > self.env.now:
            # SimPy schedules a stop event per run(until=...), and schedules it again (to run
            # its other callbacks on resumption) when it stops the run
            self.clock_events += 1
            self.env.run(until=t)
            self.clock_events += 1
        if self.channel is not None:
            self.channel.flush(t)  # the receptions that ended before t and wait to be traced
        for tick in self.tickers:
            tick()

    @property
    def events(self) -> int:
        """Events the simulation scheduled (``metrics.runtime.events``): the same for the same
        scenario and seed however the run loop was chunked."""
        return self.env.events_scheduled - self.clock_events

    def drain(self) -> None:
        """After the end: resolve every packet still on air (so each tx has all its rx)."""
        self.env.run()
        if self.channel is not None:
            self.channel.flush()

    def run(self, *, on_progress: Callable[[float], None] | None = None,
            should_stop: Callable[[], bool] | None = None, chunk_s: float = 1.0,
            chunk_wall_s: float = 0.1) -> RunStats:
        """Simulate ``[0, duration]``, then resolve what is still on air.

        Parameters
        ----------
        on_progress : callable, optional
            Called with the simulated time after each chunk.
        should_stop : callable, optional
            Polled after each chunk; when it returns True the run stops where it is
            (``RunStats.interrupted``). A signal handler can also stop the run at once with
            :func:`interrupt_if_stepping`.
        chunk_s : float
            The longest chunk, in simulated seconds.
        chunk_wall_s : float
            s of wall time a chunk should take: chunks shrink (down to a microsecond of
            simulated time) when the model is slow, so that ``should_stop`` is polled about this
            often however heavy each simulated second is. Chunking does not change the
            simulation (the events and their order are the same).
        """
        self.start()
        # the objects alive now (the modules, the built world) moved out of the collector's
        # reach for the run: its full collections then walk only what the run allocates
        # (about 7 % of paper-fig6's time); given back at the end
        froze = gc.get_freeze_count() == 0
        if froze:
            gc.freeze()
        wall0 = time.perf_counter()
        env = self.env
        interrupted = False
        t = env.now
        step = min(chunk_s, 0.001)  # grows to chunk_s while chunks stay quick
        _loop.depth += 1
        _loop.pending = False
        try:
            while t < self.duration:
                t = min(t + step, self.duration)
                c0 = time.perf_counter()
                self.advance_to(t)
                took = time.perf_counter() - c0
                if took > chunk_wall_s:
                    step = max(step * max(chunk_wall_s / took, 0.1), 1e-6)
                elif took < chunk_wall_s / 4:
                    step = min(step * 2.0, chunk_s)
                if on_progress is not None:
                    on_progress(t)
                if should_stop is not None and should_stop():
                    interrupted = True
                    break
            if not interrupted:
                self.drain()
        except RunInterrupted:
            interrupted = True
        finally:
            _loop.depth -= 1
            if froze:
                gc.unfreeze()
        if interrupted:
            if self.channel is not None:
                self.channel.flush(env.now)
            for tick in self.tickers:
                tick()
        return RunStats(time.perf_counter() - wall0, min(env.now, self.duration),
                        self.events, interrupted)

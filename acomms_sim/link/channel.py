"""The shared medium: who hears what, when, and what becomes of each reception.

Lives here: ``Channel`` and ``Reception``. Every transmission creates one reception per other
node. Its first bit arrives at ``t_tx + d / c`` with ``d`` the distance between the sender and
the receiver *at transmit time* (gz-sim's TODO, done), its last bit one airtime later; it is
resolved, traced and delivered at its last bit. Not here: queues and airtime (``modem.py``),
the loss formulas (``loss/``), or what receivers do with a delivered message (the agents).

The fate of a reception, in order of precedence of the cause reported:

1. ``rx_dropout`` / ``link_down``: the authored schedule (``loss/schedule.py``);
2. ``range`` / ``snr``: the link's loss model says the signal is too weak to detect;
3. ``half_duplex``: the receiver was transmitting during some part of it (ns-3
   ``UanTransducerHd``: an arrival during TX is dropped, a TX start kills an RX);
4. ``collision``: with ``collisions: true`` any overlap with another detected reception at
   the same receiver loses both (the protocol model); with ``collisions: sinr`` it is lost when
   its SINR, ``P - 10 log10(sum of overlapping powers + noise)``, falls below the threshold at
   some instant of it (ns-3 ``UanPhyCalcSinrDefault`` + ``UanPhyPerGenDefault``), so a near
   sender can capture the receiver over a far one; with ``collisions: lock_on`` the receiver
   has one decoder, as ns-3's ``UanPhyGen`` (``StartRxPacket``, ``RxEndEvent``): at an
   arrival's first bit an idle receiver locks on to it if its SINR then exceeds
   ``rx_threshold_db``; a locked (or transmitting) receiver ignores other arrivals (lost,
   cause ``collision``, or ``half_duplex`` while it transmits), which still add interference
   to the locked one; the locked packet is delivered if its SINR never fell below the PER
   threshold, and the receiver's own transmission start kills it (``half_duplex``);
5. ``random_loss`` / ``burst_loss``: the link's random corruption;
6. frame errors (``FrameErrors``, from ``comms.modem`` or ``comms.fer_curve``): each frame of a
   reception that is otherwise delivered is lost with the curve's frame error rate at its SNR
   (its lowest SINR under ``sinr`` and ``lock_on``, where the curve then replaces the step
   threshold); a packet missing a frame is lost, cause ``collision`` if something overlapped
   it, else ``snr``; its rx record says how many frames arrived.

Receptions lost to 1 or 2 carry no energy to the receiver and interfere with nothing; those lost
to 3-5 still do. The loss model is consulted for every reception in transmit order, so its
random stream and state do not depend on the other causes.
"""

from __future__ import annotations

import math
import typing
from collections.abc import Callable, Iterable, Sequence
from heapq import heappop, heappush
from typing import TYPE_CHECKING

import numpy as np
import simpy

from acomms_sim.link.clocks import Clock, owtt_range_m
from acomms_sim.link.hooks import TraceHooks, emit_fields
from acomms_sim.link.loss.base import PHYSICAL_CAUSES, LossModel, NoLoss
from acomms_sim.link.loss.schedule import DropoutSchedule
from acomms_sim.link.loss.snr import LinkBudget
from acomms_sim.link.modems import FrameErrors
from acomms_sim.link.packet import (
    CompactEncoding,
    Encoding,
    Float64Encoding,
    Packet,
    PositionMessage,
)
from acomms_sim.link.propagation.base import Propagation
from acomms_sim.link.propagation.constant_speed import ConstantSpeedPropagation, ThorpPropagation
from acomms_sim.link.ranging import RANGING_KINDS, RangeNoise, RangeReceiver, TwoWayRanging
from acomms_sim.link.records import RxRecord, TxRecord

if TYPE_CHECKING:
    from acomms_sim.link.modem import Modem

Position = tuple[float, float, float]
Receiver = Callable[[Packet, PositionMessage, RxRecord], None]
Tap = Callable[[Packet, RxRecord], None]

Fanout = tuple[str, LossModel | None, tuple[float, float, float] | None, list["Reception"]]
"""Per receiver of a sender: its id, its link's loss model (None: no loss, the call is
skipped), (distance, delay, level) if both ends are static, and its receptions on air."""

COLLISION_MODES = ("none", "all", "sinr", "lock_on")
_UNHEARD = PHYSICAL_CAUSES | {"rx_dropout", "link_down"}
"""Causes that leave no energy at the receiver: such receptions interfere with nothing."""

_PURE_ENCODINGS = (CompactEncoding, Float64Encoding)
"""The built-in encodings: pure functions of the bytes, so a payload is decoded once for all
the receptions of its packet (``Channel._decode``)."""

NOISE_BLOCK = 3 * 256
"""Standard normal draws for the payload noise taken from the channel's stream at once
(``Channel._decode``)."""


class Reception:
    """One packet's arrival at one receiver, from first to last bit.

    The flags that most receptions never change are class attributes until one is set, so
    making a reception (once per receiver per packet) sets only what differs.
    """

    # marked while admitted: overlap with another reception, with the receiver's transmission
    collided = False
    half_duplex = False
    overlaps: list[Reception] = []  # noqa: RUF012 (read-only here; set per instance to add)
    """SINR collisions: the receptions that overlap this one (a list of its own once any)."""
    # lock_on: did the receiver lock on to it, was the lock killed by the receiver's own
    # transmission, and if it was never locked, why
    locked = False
    killed = False
    lock_cause: str | None = None
    seq = 0
    """Its last bit's place among the channel's events (equal times keep this order)."""
    # what the link's loss model and the dropout schedule said (set when they said anything)
    cause: str | None = None
    snr_db: float | None = None
    present = True
    """False if lost to a cause that leaves no energy at the receiver (``_UNHEARD``)."""

    def __init__(self, packet: Packet, src: str, dst: str, t_start: float, t_end: float,
                 dist: float, delay: float, power_db: float) -> None:
        self.packet = packet
        self.src = src
        self.dst = dst
        self.t_start = t_start
        self.t_end = t_end
        self.dist = dist
        self.delay = delay
        self.power_db = power_db


    burst: _Burst | None = None
    """Batched mode: the transmission this reception belongs to (its flags are kept there)."""
    bit = 0
    """Batched mode: its receiver's bit in the burst's masks."""


class _Layout:
    """Batched mode: one sender's receivers in the order their last bits arrive.

    Between static nodes the order, names, distances and delays repeat from one packet to the
    next, so they are built once per sender (and order) and shared by its bursts.
    """

    __slots__ = ("bits", "causes_of", "delays", "desc", "dists", "dmax", "dmin", "dsts",
                 "every", "fanpos", "fpos", "nodes", "nones", "pos", "strict")

    def __init__(self, n_nodes: int, order: list[int], dsts: list[str], nodes: list[int],
                 dists: list[float], delays: list[float]) -> None:
        self.dsts = tuple(dsts[f] for f in order)
        self.nodes = tuple(nodes[f] for f in order)
        self.bits = tuple(1 << j for j in self.nodes)
        self.every = sum(self.bits)
        self.dists = tuple(dists[f] for f in order)
        self.delays = tuple(delays[f] for f in order)
        self.dmin = min(delays) if delays else 0.0
        self.dmax = max(delays) if delays else 0.0
        self.fanpos = tuple(f + 1 for f in order)
        """Per position: its place in the sender's fanout, from 1 (its sequence offset)."""
        self.fpos = [0] * len(order)
        """Per fanout index: its position here."""
        for p, f in enumerate(order):
            self.fpos[f] = p
        self.pos = [-1] * n_nodes
        """Per node index: its position here (-1: the sender)."""
        for p, j in enumerate(self.nodes):
            self.pos[j] = p
        self.strict = tuple(p for p in range(len(order) - 1)
                            if self.fanpos[p] > self.fanpos[p + 1])
        """Positions whose next one comes earlier in the fanout: equal times there mean the
        order is not this one."""
        self.desc = tuple(p for p in range(len(order) - 1)
                          if self.delays[p] > self.delays[p + 1])
        """Positions whose next one has a shorter delay (their times were equal): unequal
        times there mean the order is not this one. Elsewhere the delays do not decrease,
        nor, whatever the send time and airtime, do the times (each step of the sum is
        monotonic), so these two checks are all it takes to know the order still holds."""
        self.nones: tuple[None, ...] = (None,) * len(order)
        self.causes_of: dict[tuple[int, int], tuple[str | None, ...]] = {}
        """(collided mask, half-duplex mask) -> the causes in this order."""


class _Burst:
    """Batched mode: one transmission's receptions, at every other node.

    The fate of each reception is kept as a bit in the masks (bit ``j``: node ``j``), so
    marking the overlaps of two transmissions that overlap at every receiver is two ``or``s.
    A reception's last bit arrives at ``ts[p] + air``.
    """

    __slots__ = ("a", "air", "causes", "col", "hd", "lay", "listen", "packet", "present",
                 "sbit", "seq0", "snrs", "src", "t0", "t1", "te_max", "te_min", "tev", "ts",
                 "ts_max", "ts_min")

    def __init__(self, packet: Packet, src: str, a: int, t0: float, t1: float, lay: _Layout,
                 ts: list[float], tev: list[float], seq0: int) -> None:
        self.packet = packet
        self.src = src
        self.a = a
        self.sbit = 1 << a
        self.t0 = t0
        self.t1 = t1
        self.air = air = t1 - t0
        self.lay = lay
        self.ts = ts
        self.tev = tev
        self.seq0 = seq0
        self.present = lay.every
        self.col = self.hd = self.listen = 0
        self.causes: list[str | None] | None = None
        self.snrs: list[float | None] | None = None
        self.ts_min = ts_min = t0 + lay.dmin
        self.ts_max = ts_max = t0 + lay.dmax
        self.te_min = ts_min + air
        self.te_max = ts_max + air

class Channel:
    """The water between the nodes.

    Parameters
    ----------
    env : simpy.Environment
    nodes : sequence of str
        Node ids in agent order.
    position_of : callable
        ``position_of(node_id) -> (x, y, z)`` at the current simulation time.
    sound_speed : float
        m/s, for a channel built without ``propagation`` (then straight rays at this speed
        with the budget's path-loss law and spreading).
    losses : dict
        ``(src, dst) -> LossModel`` for every directed link.
    schedule : DropoutSchedule
    hooks : TraceHooks
    collisions : {"none", "all", "sinr", "lock_on"}
    half_duplex : bool
    budget : LinkBudget
        Source level, frequency and noise used for SINR (``collisions: sinr`` and ``lock_on``).
    sinr_threshold_db : float
        The PER threshold: a reception whose SINR falls below it is lost.
    rx_threshold_db : float
        ``lock_on``: the SINR an arrival must exceed at its first bit to be locked on to
        (ns-3 ``UanPhyGen::RxThreshold``, default 10 dB).
    sense_levels : bool
        Compute every reception's received level even without SINR collisions (carrier
        sense needs it: ``busy``).
    frame_errors : FrameErrors, optional
        The decoder's frame losses (``comms.modem``, ``comms.fer_curve``).
    clocks : dict, optional
        Node id -> its ``Clock`` (``comms.clocks``): delivered receptions then carry the
        one-way travel-time range the receiver measured (``link/clocks.py``).
    range_noise : RangeNoise, optional
        Timing jitter on each measured travel time (``comms.ranging.travel_time_std_s``).
    encoding : Encoding
        To decode delivered payloads for receivers.
    payload_noise_var : float
        m^2: Gaussian noise added to each decoded position value.
    rng : numpy.random.Generator
        The channel's stream (payload noise).
    propagation : Propagation, optional
        The water's delays and path loss (``link/propagation/``), as ns-3's ``UanChannel``
        takes a ``UanPropModel``: ``delay_s(a, b)`` puts each first bit on its way,
        ``path_loss_db(a, b, f)`` sets the received level ``SL - TL`` that SINR and carrier
        sense use. Default: ``ConstantSpeedPropagation(sound_speed, budget.spreading,
        budget.path_loss_db)``.
    static : iterable of str
        Nodes that never move (unless ``place`` moves them): the distance, delay and level
        between two of them are computed once.

    Notes
    -----
    Event handling. A reception's fate is settled once its last bit has arrived, and depends
    only on what reached its receiver before then, so a reception at a node with nobody
    listening there (no ``receivers`` or ``taps`` entry) needs no SimPy event of its own: it
    waits in the channel's agenda, ordered by (time, order of creation) as SimPy orders its
    events, and is resolved and traced as soon as anything later happens that could be seen
    (a transmission, a drop, an event at a listening node, or the end of a stretch of
    ``World.advance_to``). The trace is the one one event per reception gives; a reception
    at a listening node keeps its own event, so the listener is called at its last bit,
    unless (in the protocol model, without ranging) it is lost already when it is admitted:
    collided with a reception there, arriving while its receiver transmits, or lost to the
    loss model or the schedule. Nothing that happens later can deliver it, and a lost
    reception calls nobody, so it waits in the agenda too (``lost_in_agenda``). In a crowded
    network that is nearly every reception: 55,177 of 55,200 in 100 s of 24 agents.
    """

    lost_in_agenda = True
    """A reception lost at its admission at a listening node waits in the agenda (False: it
    has its own event, as before; the same trace, the tests' reference)."""

    def __init__(self, env: simpy.Environment, nodes: list[str],
                 position_of: Callable[[str], Position], sound_speed: float,
                 losses: dict[tuple[str, str], LossModel], schedule: DropoutSchedule,
                 hooks: TraceHooks, collisions: str = "all", half_duplex: bool = True,
                 budget: LinkBudget | None = None, sinr_threshold_db: float = 8.0,
                 encoding: Encoding | None = None, payload_noise_var: float = 0.0,
                 rng: np.random.Generator | None = None, rx_threshold_db: float = 10.0,
                 sense_levels: bool = False, frame_errors: FrameErrors | None = None,
                 clocks: dict[str, Clock] | None = None,
                 range_noise: RangeNoise | None = None,
                 propagation: Propagation | None = None, static: Iterable[str] = ()) -> None:
        if collisions not in COLLISION_MODES:
            raise ValueError(f"collisions must be one of {COLLISION_MODES}, got {collisions!r}")
        self.env = env
        self.nodes = list(nodes)
        self.position_of = position_of
        self.losses = losses
        self.schedule = schedule
        self.hooks = hooks
        self.collisions = collisions
        self.half_duplex = half_duplex
        self.budget = budget or LinkBudget()
        self.propagation: Propagation = propagation or ConstantSpeedPropagation(
            sound_speed, self.budget.spreading, self.budget.path_loss_db)
        self.sound_speed = self.propagation.sound_speed
        self.sinr_threshold_db = sinr_threshold_db
        self.rx_threshold_db = rx_threshold_db
        self.frame_errors = frame_errors
        self.clocks = clocks
        self.range_noise = range_noise
        self.ranging: TwoWayRanging | None = None
        """Pings and replies (``comms.ranging.two_way``): answers pings, measures replies."""
        self.range_receivers: dict[str, RangeReceiver] = {}
        """Per node: gets every range it measures (``estimation.use_ranges``)."""
        self.sense_levels = sense_levels or frame_errors is not None
        self._levels = collisions in ("sinr", "lock_on") or self.sense_levels
        self._plain = collisions in ("all", "none") and frame_errors is None and clocks is None
        self._noise_db = self.budget.noise_db
        self._noise_lin = 10.0 ** (self._noise_db / 10.0)
        self._locked: dict[str, Reception | None] = dict.fromkeys(self.nodes)
        self.encoding = encoding
        # the last payloads decoded (a broadcast is decoded once for all its receivers, with
        # the built-in encodings, which are pure functions of the bytes); a plug-in's is
        # asked at every reception, as before
        self._decoded: dict[bytes, PositionMessage] = {}
        self.payload_noise_std = math.sqrt(payload_noise_var)
        self._noise: list[float] = []  # (_decode's standard draws, a block at a time)
        self._noise_at = 0
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.receivers: dict[str, Receiver] = {}
        """Per node: gets each delivered own-position packet, decoded (the agents)."""
        self.taps: dict[str, Tap] = {}
        """Per node: gets every packet delivered there, of any kind, undecoded (the bytes as
        they came off the air: an external program's modem, ``acomms_sim.emulate``)."""
        self.handlers: dict[str, Tap] = {}
        """Per node: gets every delivered packet of another kind than the own-position
        broadcast (the node's ``messages.MessageEndpoint``: user messages and ACKs)."""
        self._placed: dict[str, Position] = {}
        self._active: dict[str, list[Reception]] = {n: [] for n in self.nodes}
        self._last_tx: dict[str, tuple[float, float]] = {}
        self.receptions_resolved = 0
        self._static = set(static)
        self._everyone = frozenset(self.nodes)
        # per sender: its receivers, their links' loss models (None: no loss, skip the call)
        # and, between two static nodes, (distance, delay, level) once computed
        self._fanout: dict[str, list[Fanout]] = {}
        # (time, seq, reception, first bit?): events of receptions nobody listens to; in
        # batched mode (time, seq, burst, position): the next of a burst's to trace
        self._agenda: list[tuple[float, int, typing.Any, typing.Any]] = []
        self._seq = 0
        self._tx_hooks = hooks.on_tx
        self._rx_hooks = hooks.on_rx
        self._rx_fields = hooks.on_rx_fields
        self._rx_batch = hooks.on_rx_batch
        hooks.on_drop.insert(0, self._before_drop)
        # batched mode (decided at the first transmission, see ``transmit``): per sender its
        # current layout (all its links static), layouts by (sender, order), bursts on air
        self._batched: bool | None = None
        self._index = {n: j for j, n in enumerate(self.nodes)}
        self._current: dict[str, _Layout] = {}
        self._layouts: dict[tuple[str, tuple[int, ...]], _Layout] = {}
        self._lossy: dict[str, list[tuple[int, str, LossModel | None]]] = {}
        self._on_air: list[_Burst] = []

    def _measure(self, a: Position, b: Position) -> tuple[float, float, float]:
        """Distance (m), delay (s) and received level (dB re uPa; 0 unless needed) from a to b."""
        prop = self.propagation
        dist = math.dist(a, b)
        if type(prop) in (ConstantSpeedPropagation, ThorpPropagation):
            # the same numbers as delay_s and path_loss_db, without measuring three times
            straight = typing.cast(ConstantSpeedPropagation, prop)
            delay = dist / straight.sound_speed
            level = (self.budget.source_level_db - straight.law(
                dist, self.budget.frequency_khz, straight.spreading)) if self._levels else 0.0
        else:
            delay = prop.delay_s(a, b)
            level = (self.budget.source_level_db - prop.path_loss_db(
                a, b, self.budget.frequency_khz)) if self._levels else 0.0
        return dist, delay, level

    def _fanout_of(self, src: str) -> list[Fanout]:
        losses, static, position_of = self.losses, self._static, self.position_of
        table = []
        for dst in self.nodes:
            if dst == src:
                continue
            loss = losses[(src, dst)]
            link = (self._measure(position_of(src), position_of(dst))
                    if src in static and dst in static else None)
            table.append((dst, None if isinstance(loss, NoLoss) else loss, link,
                          self._active[dst]))
        self._fanout[src] = table
        return table

    def place(self, node: str, position: Position) -> None:
        """Put ``node`` at ``position`` from now on, overriding ``position_of`` for it (an
        external program reporting where its vehicle is; ``World.place`` also moves it for
        the rest of the world). Transmissions already on air keep the delays they were given
        (distances are taken at transmit time)."""
        if not self._placed:
            # wrap once, on first use, so a run that never places a node pays nothing
            inner, placed = self.position_of, self._placed

            def position_of(n: str) -> Position:
                p = placed.get(n)
                return inner(n) if p is None else p

            self.position_of = position_of
        self._placed[node] = (float(position[0]), float(position[1]), float(position[2]))
        self._static.discard(node)
        self._fanout.clear()
        self._current.clear()
        self._layouts.clear()

    # -- the agenda ------------------------------------------------------------------------
    def _run_agenda(self, t: float, seq: int) -> None:
        """Handle, in order, the agenda's events before ``(t, seq)``."""
        if self._batched:
            self._run_bursts(t, seq)
            return
        agenda = self._agenda
        resolve = self._resolve
        plain = self._plain and self.ranging is None
        hooks = self._rx_hooks
        fields = self._rx_fields
        while agenda and (agenda[0][0] < t or (agenda[0][0] == t and agenda[0][1] < seq)):
            t_evt, _, rec, first_bit = heappop(agenda)
            if first_bit:
                self._first_bit(rec, t_evt)
            elif plain:
                # _resolve's first case, inline: most receptions in a comms-only run (the
                # agenda holds only receptions at nodes nobody listens to, so nothing more)
                cause = rec.cause
                if rec.present:
                    if rec.half_duplex:
                        cause = "half_duplex"
                    elif rec.collided:
                        cause = "collision"
                self.receptions_resolved += 1
                outcome = "lost" if cause else "delivered"
                for hook in fields:
                    hook(t_evt, rec.packet.id, rec.src, rec.dst, rec.t_start, rec.dist,
                         rec.delay, outcome, cause, rec.snr_db)
                if hooks:
                    record = RxRecord(t_evt, rec.packet.id, rec.src, rec.dst, rec.t_start,
                                      rec.dist, rec.delay, outcome, cause, rec.snr_db)
                    for hook in hooks:
                        hook(record)
            else:
                resolve(rec, t_evt)

    def flush(self, until: float = math.inf) -> None:
        """Resolve and trace every reception whose last bit arrived before ``until`` (s) and is
        still waiting: call it once the simulation has run up to ``until`` (``World`` does)."""
        self._run_agenda(until, 0)

    def _before_drop(self, record: object) -> None:
        self._run_agenda(self.env.now, 0)

    def _run_bursts(self, t: float, seq: int) -> None:
        """Batched mode's ``_run_agenda``: each agenda entry is a burst's next reception to
        trace; a burst's receptions are traced together as far as the next entry allows."""
        agenda = self._agenda
        while agenda:
            head = agenda[0]
            t_evt = head[0]
            if not (t_evt < t or (t_evt == t and head[1] < seq)):
                return
            heappop(agenda)
            burst: _Burst = head[2]
            k: int = head[3]
            # its receptions go out while they come before the next entry and the limit
            if agenda:
                nxt = agenda[0]
                lt, ls = nxt[0], nxt[1]
                if lt > t or (lt == t and ls > seq):
                    lt, ls = t, seq
            else:
                lt, ls = t, seq
            tev = burst.tev
            lay = burst.lay
            n = len(tev)
            last = tev[-1]
            if last < lt or (last == lt and burst.seq0 + lay.fanpos[-1] < ls):
                m = n
            else:
                fanpos, seq0 = lay.fanpos, burst.seq0
                m = k + 1
                while m < n and (tev[m] < lt or (tev[m] == lt and seq0 + fanpos[m] < ls)):
                    m += 1
            self._emit(burst, k, m)
            listen = burst.listen
            if listen:
                bits = lay.bits
                while m < n and bits[m] & listen:
                    m += 1
            if m < n:
                heappush(agenda, (tev[m], burst.seq0 + lay.fanpos[m], burst, m))

    def _emit(self, burst: _Burst, k: int, m: int) -> None:
        """Trace the receptions of ``burst`` at positions ``k`` to ``m - 1`` (its listening
        nodes' left out: they have their own events)."""
        lay = burst.lay
        col, hd = burst.col, burst.hd
        base = burst.causes
        causes: Sequence[str | None]
        if base is None:
            if col | hd:
                key = (col, hd)
                found = lay.causes_of.get(key)
                if found is None:
                    found = lay.causes_of[key] = tuple(
                        "half_duplex" if hd & b else "collision" if col & b else None
                        for b in lay.bits)
                causes = found
            else:
                causes = lay.nones
        elif col | hd:
            causes = ["half_duplex" if hd & b else "collision" if col & b else c
                      for b, c in zip(lay.bits, base, strict=True)]
        else:
            causes = base
        tev, dsts, ts, dists, delays, snrs = (burst.tev, lay.dsts, burst.ts, lay.dists,
                                               lay.delays, burst.snrs)
        listen = burst.listen
        if k or m < len(tev) or listen:
            keep = [p for p in range(k, m) if not lay.bits[p] & listen]
            if len(keep) == m - k:
                tev, dsts, ts, dists, delays, causes = (
                    tev[k:m], dsts[k:m], ts[k:m], dists[k:m], delays[k:m], causes[k:m])
                if snrs is not None:
                    snrs = snrs[k:m]
            else:
                tev = [tev[p] for p in keep]
                dsts = tuple(dsts[p] for p in keep)
                ts = [ts[p] for p in keep]
                dists = tuple(dists[p] for p in keep)
                delays = tuple(delays[p] for p in keep)
                causes = [causes[p] for p in keep]
                if snrs is not None:
                    snrs = [snrs[p] for p in keep]
        self.receptions_resolved += len(tev)
        pkt, src = burst.packet.id, burst.src
        fields, records = self._rx_fields, self._rx_hooks
        if not records and len(self._rx_batch) == len(fields):
            for batch in self._rx_batch:
                batch(tev, pkt, src, dsts, ts, dists, delays, causes, snrs)
            return
        for i, t_evt in enumerate(tev):
            cause = causes[i]
            snr = None if snrs is None else snrs[i]
            outcome = "lost" if cause else "delivered"
            for hook in fields:
                hook(t_evt, pkt, src, dsts[i], ts[i], dists[i], delays[i], outcome, cause, snr)
            if records:
                record = RxRecord(t_evt, pkt, src, dsts[i], ts[i], dists[i], delays[i],
                                  outcome, cause, snr)
                for rec_hook in records:
                    rec_hook(record)

    # -- transmit side ---------------------------------------------------------------------
    def transmit(self, modem: Modem, packet: Packet, t0: float, t1: float) -> None:
        """Put ``packet`` on air from ``modem``'s node over ``[t0, t1]``.

        In the protocol model (``collisions`` ``all`` or ``none``) without frame errors,
        clocks, ranging or carrier sense, with some node that nothing listens to, a
        transmission's receptions are handled together (batched mode, decided at the first
        transmission): one ``_Burst`` holds them, their
        overlaps with the other bursts on air are marked transmission by transmission, and
        they are traced together. The trace is the same, record for record.
        """
        agenda = self._agenda
        if agenda and agenda[0][0] < t0:
            self._run_agenda(t0, 0)
        src = modem.node_id
        tx = TxRecord(t0, packet.id, src, packet.bytes_on_air, t1, packet.kind, packet.t_gen,
                      packet.dst, packet.attempt)
        for hook in self._tx_hooks:
            hook(tx)
        batched = self._batched
        if batched is None:
            # (where every node listens, the receptions lost at admission wait in the agenda
            # one by one: a burst's layout there, its nodes moving, costs more than it saves;
            # measured, docs/performance.md, the loop's thirteenth pass)
            listened = (self.receivers.keys() | self.taps.keys() | self.handlers.keys()
                        | self.range_receivers.keys())
            batched = self._batched = (self._plain and self.ranging is None
                                       and not self.sense_levels
                                       and not self._everyone <= listened)
        if batched:
            self._transmit_burst(packet, src, t0, t1)
            return
        airtime = t1 - t0
        half_duplex = self.half_duplex
        lock_on = self.collisions == "lock_on"
        last_tx = self._last_tx
        if half_duplex:
            last_tx[src] = (t0, t1)
            for r in self._active[src]:
                if r.t_start < t1 and t0 < r.t_end:
                    r.half_duplex = True
            if lock_on:
                held = self._locked[src]
                if held is not None:  # ns-3 UanPhyGen::SendPacket: a TX start kills the RX
                    held.killed = True
                    self._locked[src] = None
        position_of = self.position_of
        p_src = None
        schedule = self.schedule
        blocked = bool(schedule)  # any dropout window at all (the check is per reception)
        sinr = self.collisions in ("sinr", "lock_on") or self.sense_levels
        collide = self.collisions in ("all", "sinr")
        # a reception that ended before now overlaps nothing from now on, and no pending
        # first bit is earlier than now: it can leave its receiver's list
        horizon = t0
        timeout = self.env.timeout
        on_last_bit = self._on_last_bit
        # a node listens if something is called at its receptions' last bits (an agent, a tap,
        # a message endpoint, a range receiver; two-way ranging answers pings then, at any node)
        listening = (self._everyone if self.ranging is not None else
                     self.receivers.keys() | self.taps.keys() | self.handlers.keys()
                     | self.range_receivers.keys())
        early = self._plain and self.ranging is None and self.lost_in_agenda
        seq = self._seq
        fanout = self._fanout.get(src) or self._fanout_of(src)
        for dst, loss, link, active in fanout:
            if link is None:
                if p_src is None:
                    p_src = position_of(src)
                link = self._measure(p_src, position_of(dst))
            dist, delay, level = link
            t_start = t0 + delay
            t_end = t_start + airtime
            rec = Reception(packet, src, dst, t_start, t_end, dist, delay, level)
            if loss is not None or blocked:
                cause = snr_db = None
                if loss is not None:
                    verdict = loss.evaluate(dist)
                    cause, snr_db = verdict.cause, verdict.snr_db
                if blocked:
                    if schedule.rx_blocked(dst, t_start, t_end):
                        cause = "rx_dropout"
                    elif schedule.link_blocked(src, dst, t_start, t_end):
                        cause = "link_down"
                rec.cause, rec.snr_db = cause, snr_db
                rec.present = cause is None or cause not in _UNHEARD
            if rec.present:
                # Register the reception at its receiver, marking overlaps as they appear:
                # every overlapping pair is seen when the later of the two is admitted.
                if half_duplex:
                    last = last_tx.get(dst)
                    if last is not None and last[0] < t_end and t_start < last[1]:
                        rec.half_duplex = True
                while active and active[0].t_end < horizon:
                    del active[0]  # nearly in order of ending: what is left over is harmless
                if collide:
                    for other in active:
                        if other.t_start < t_end and t_start < other.t_end:
                            other.collided = rec.collided = True
                            if sinr:
                                if other.overlaps:
                                    other.overlaps.append(rec)
                                else:
                                    other.overlaps = [rec]
                                if rec.overlaps:
                                    rec.overlaps.append(other)
                                else:
                                    rec.overlaps = [other]
                active.append(rec)
                if lock_on:
                    seq += 1
                    heappush(agenda, (t0 + (t_start - t0), seq, rec, True))
            seq += 1
            if dst in listening and not (early and (rec.cause is not None or rec.half_duplex
                                                   or rec.collided)):
                rec.seq = seq
                timeout(t_end - t0, rec).callbacks.append(on_last_bit)
            else:
                # the time SimPy would give its event: now + (t_end - now)
                heappush(agenda, (t0 + (t_end - t0), seq, rec, False))
        self._seq = seq

    def _layout_now(self, src: str, t0: float, airtime: float
                    ) -> tuple[_Layout, list[float], list[float]]:
        """Measure ``src``'s links now (those between static nodes once) and order its
        receivers by the time their last bits arrive (equal times: in fanout order); with
        the first-bit and event times of each."""
        fanout = self._fanout.get(src) or self._fanout_of(src)
        index = self._index
        dsts, nodes, dists, delays = [], [], [], []
        p_src = None
        moving = False
        for dst, _loss, link, _active in fanout:
            if link is None:
                moving = True
                if p_src is None:
                    p_src = self.position_of(src)
                link = self._measure(p_src, self.position_of(dst))
            dsts.append(dst)
            nodes.append(index[dst])
            dists.append(link[0])
            delays.append(link[1])
        # the times SimPy would give: t_end = t_start + airtime, its event at t0 + (t_end - t0)
        ts = [t0 + d for d in delays]
        tev = [t0 + (s + airtime - t0) for s in ts]
        order = sorted(range(len(tev)), key=tev.__getitem__)  # stable: ties in fanout order
        if moving:
            lay = _Layout(len(self.nodes), order, dsts, nodes, dists, delays)
        else:
            key = (src, tuple(order))
            found = self._layouts.get(key)
            if found is None:
                found = self._layouts[key] = _Layout(len(self.nodes), order, dsts, nodes,
                                                     dists, delays)
            lay = self._current[src] = found
        if src not in self._lossy:
            lossy = [(f, dst, loss) for f, (dst, loss, _, _) in enumerate(fanout)]
            self._lossy[src] = lossy if any(loss is not None for _, _, loss in lossy) else []
        return lay, [ts[f] for f in order], [tev[f] for f in order]

    def _transmit_burst(self, packet: Packet, src: str, t0: float, t1: float) -> None:
        """Batched mode's ``transmit``: one ``_Burst`` for the transmission's receptions."""
        airtime = t1 - t0
        lay = self._current.get(src)
        if lay is None:
            lay, ts, tev = self._layout_now(src, t0, airtime)
        else:
            # every link of src static: its times in last time's order, if still in order
            ts = [t0 + d for d in lay.delays]
            if t0 + lay.dmax + airtime <= t0 + t0 and lay.dmin >= 0.0:
                # every t_end within twice t0: t_end - t0 is exact (Sterbenz), so is the sum
                # t0 + (t_end - t0), which is t_end
                tev = [s + airtime for s in ts]
            else:
                tev = [t0 + (s + airtime - t0) for s in ts]
            for p in lay.strict:
                if tev[p] == tev[p + 1]:
                    lay, ts, tev = self._layout_now(src, t0, airtime)
                    break
            else:
                for p in lay.desc:
                    if tev[p] != tev[p + 1]:
                        lay, ts, tev = self._layout_now(src, t0, airtime)
                        break
        a = self._index[src]
        seq0 = self._seq
        n = len(tev)
        burst = _Burst(packet, src, a, t0, t1, lay, ts, tev, seq0)
        self._seq = seq0 + n
        # what the links' loss models and the dropout schedule say, in fanout order
        schedule = self.schedule
        blocked = bool(schedule)
        lossy = self._lossy[src]
        present = lay.every
        if lossy or blocked:
            fpos, dists = lay.fpos, lay.dists
            causes: list[str | None] = [None] * n
            snrs: list[float | None] = [None] * n
            for f, dst, loss in lossy or [(f, d, None) for f, d in enumerate(
                    self._fanout_dsts(src))]:
                p = fpos[f]
                cause = snr_db = None
                if loss is not None:
                    verdict = loss.evaluate(dists[p])
                    cause, snr_db = verdict.cause, verdict.snr_db
                if blocked:
                    t_end = ts[p] + airtime
                    if schedule.rx_blocked(dst, ts[p], t_end):
                        cause = "rx_dropout"
                    elif schedule.link_blocked(src, dst, ts[p], t_end):
                        cause = "link_down"
                causes[p], snrs[p] = cause, snr_db
                if cause is not None and cause in _UNHEARD:
                    present &= ~lay.bits[p]
            burst.causes, burst.snrs, burst.present = causes, snrs, present
        # overlaps with the bursts on air: half duplex both ways, then collisions
        half_duplex = self.half_duplex
        if half_duplex:
            self._last_tx[src] = (t0, t1)
        collide = self.collisions == "all"
        sbit = burst.sbit
        ts_min, ts_max, te_min, te_max = burst.ts_min, burst.ts_max, burst.te_min, burst.te_max
        col = hd = 0
        live = []
        for other in self._on_air:
            if other.te_max <= t0:
                continue  # every reception of it ended: it overlaps nothing from now on
            live.append(other)
            if half_duplex:
                if other.present & sbit:  # it arrives at src, which now transmits
                    q = other.lay.pos[a]
                    start = other.ts[q]
                    if start < t1 and t0 < start + other.air:
                        other.hd |= sbit
                obit = other.sbit
                if present & obit:  # this arrives at other's sender while it transmits
                    start = ts[lay.pos[other.a]]
                    if other.t0 < start + airtime and start < other.t1:
                        hd |= obit
            if collide:
                common = other.present & present
                if not common:
                    continue
                if other.ts_max < te_min and ts_max < other.te_min:
                    other.col |= common  # they overlap at every receiver
                    col |= common
                elif not (other.ts_min >= te_max or ts_min >= other.te_max):
                    opos, ots, oair = other.lay.pos, other.ts, other.air
                    for p, b in enumerate(lay.bits):
                        if common & b:
                            start, ostart = ts[p], ots[opos[lay.nodes[p]]]
                            if ostart < start + airtime and start < ostart + oair:
                                other.col |= b
                                col |= b
        burst.col, burst.hd = col, hd
        live.append(burst)
        self._on_air = live
        # a node listens if something is called at its receptions' last bits
        k = 0
        if self.receivers or self.taps or self.handlers or self.range_receivers:
            index = self._index
            listen = lay.every & sum(
                1 << index[node] for node in (self.receivers.keys() | self.taps.keys()
                                              | self.handlers.keys()
                                              | self.range_receivers.keys()))
            if listen:
                burst.listen = listen
                self._listeners(burst, listen)
                bits = lay.bits
                while k < n and bits[k] & listen:
                    k += 1
        if k < n:
            heappush(self._agenda, (tev[k], seq0 + lay.fanpos[k], burst, k))

    def _fanout_dsts(self, src: str) -> list[str]:
        return [dst for dst, _, _, _ in self._fanout[src]]

    def _listeners(self, burst: _Burst, listen: int) -> None:
        """Batched mode: an event for each reception at a listening node, at its last bit,
        created in fanout order (SimPy orders events of equal times by creation)."""
        lay, ts, t0 = burst.lay, burst.ts, burst.t0
        bits, fpos = lay.bits, lay.fpos
        timeout = self.env.timeout
        on_last_bit = self._on_last_bit
        for f in range(len(ts)):
            p = fpos[f]
            bit = bits[p]
            if bit & listen:
                t_end = ts[p] + burst.air
                rec = Reception(burst.packet, burst.src, lay.dsts[p], ts[p], t_end,
                                lay.dists[p], lay.delays[p], 0.0)
                if burst.causes is not None:
                    cause = burst.causes[p]
                    rec.cause, rec.snr_db = cause, typing.cast(list, burst.snrs)[p]
                    rec.present = cause is None or cause not in _UNHEARD
                rec.seq = burst.seq0 + f + 1
                rec.burst, rec.bit = burst, bit
                timeout(t_end - t0, rec).callbacks.append(on_last_bit)

    # -- receive side ----------------------------------------------------------------------
    def _min_sinr_db(self, rec: Reception) -> float:
        """The lowest SINR over the reception: interference only rises at an interferer's start,
        so it is enough to look at the reception's start and at each such start inside it."""
        instants = [rec.t_start] + [o.t_start for o in rec.overlaps if o.t_start > rec.t_start]
        worst = 0.0
        for tau in instants:
            level = sum(10.0 ** (o.power_db / 10.0) for o in rec.overlaps
                        if o.t_start <= tau < o.t_end)
            worst = max(worst, level)
        return rec.power_db - 10.0 * math.log10(worst + 10.0 ** (self._noise_db / 10.0))

    def _interference_lin(self, dst: str, now: float, *exclude: Reception) -> float:
        """The summed power (linear, uPa^2) of the receptions on air at ``dst`` at ``now``,
        leaving out ``exclude`` (ns-3 ``UanTransducer::GetArrivalList``)."""
        return sum(10.0 ** (o.power_db / 10.0) for o in self._active[dst]
                   if o.t_start <= now < o.t_end and o not in exclude)

    def _first_bit(self, rec: Reception, now: float) -> None:
        """``lock_on``: an arrival's first bit (ns-3 ``UanPhyGen::StartRxPacket``)."""
        dst = rec.dst
        held = self._locked[dst]
        if held is not None and held.t_end <= now:
            held = self._locked[dst] = None
        noise = self._noise_lin
        if held is not None:
            # the new arrival interferes with the locked packet, whose SINR may drop
            held.collided = True
            level = self._interference_lin(dst, now, held) + noise
            held.snr_db = min(typing.cast(float, held.snr_db),
                              held.power_db - 10.0 * math.log10(level))
            rec.lock_cause = "collision"
        elif self.half_duplex and self._transmitting(dst, now):
            rec.lock_cause = "half_duplex"
        others = self._interference_lin(dst, now, rec)
        rec.collided = others > 0.0
        rec.snr_db = rec.power_db - 10.0 * math.log10(others + noise)
        if rec.lock_cause is None:
            if rec.snr_db > self.rx_threshold_db:
                rec.locked = True
                self._locked[dst] = rec
            else:
                alone = rec.power_db - self._noise_db
                rec.lock_cause = "snr" if alone <= self.rx_threshold_db else "collision"

    def busy(self, node: str, now: float, threshold_db: float) -> bool:
        """Carrier sense at ``node``: is some arrival on air there now with a received level
        above ``threshold_db`` (dB re uPa)? Needs ``sense_levels`` (or SINR collisions)."""
        return any(o.t_start <= now < o.t_end and o.power_db > threshold_db
                   for o in self._active[node])

    def _transmitting(self, node: str, now: float) -> bool:
        last = self._last_tx.get(node)
        return last is not None and last[0] <= now < last[1]

    def _on_last_bit(self, event: simpy.Event) -> None:
        rec = typing.cast(Reception, event.value)
        burst = rec.burst
        if burst is not None:  # batched mode: its flags are the burst's bits
            rec.collided = bool(burst.col & rec.bit)
            rec.half_duplex = bool(burst.hd & rec.bit)
        now = self.env.now
        agenda = self._agenda
        if agenda and agenda[0][0] <= now:
            self._run_agenda(now, rec.seq)
        self._resolve(rec, now)

    def _resolve(self, rec: Reception, now: float) -> None:
        cause = rec.cause
        t_range: float | None = None
        two_way = False
        if self._plain and self.ranging is None:
            # the protocol model (or none), no frames, no clocks, no ranging: the common case
            if rec.present:
                if rec.half_duplex:
                    cause = "half_duplex"
                elif rec.collided:
                    cause = "collision"
            # a record only for what takes one: the record hooks, and a delivery's receivers
            # (a lost reception goes to the field hooks alone, as in ``_run_agenda``)
            record = (RxRecord(now, rec.packet.id, rec.src, rec.dst, rec.t_start, rec.dist,
                               rec.delay, "lost" if cause else "delivered", cause, rec.snr_db)
                      if self._rx_hooks or cause is None else None)
        else:
            record, t_range, two_way = self._record(rec, now)
            cause = record.cause
        self.receptions_resolved += 1
        if rec.overlaps:
            rec.overlaps = []  # break reference cycles between overlapping receptions
        if record is None:  # lost, and no record hook: the fields, and nothing to deliver
            for hook in self._rx_fields:
                hook(now, rec.packet.id, rec.src, rec.dst, rec.t_start, rec.dist, rec.delay,
                     "lost", cause, rec.snr_db)
            return
        for hook in self._rx_hooks:
            hook(record)
        if self._rx_fields:
            emit_fields(self._rx_fields, record)
        if cause is None:
            tap = self.taps.get(rec.dst)
            if tap is not None:
                tap(rec.packet, record)
            if rec.packet.kind == PositionMessage.KIND:
                receiver = self.receivers.get(rec.dst)
                if receiver is not None:
                    receiver(rec.packet, self._decode(rec.packet), record)
            else:
                handler = self.handlers.get(rec.dst)
                if handler is not None:
                    handler(rec.packet, record)
            if record.range_m is not None:
                ranger = self.range_receivers.get(rec.dst)
                if ranger is not None:
                    ranger(rec.src, record.range_m, typing.cast(float, t_range), two_way)

    def _record(self, rec: Reception, now: float) -> tuple[RxRecord, float | None, bool]:
        """The fate of a reception under SINR or lock-on collisions, frame errors, clocks or
        ranging; with the time a measured range is of, and whether it is two-way."""
        cause = rec.cause
        snr = rec.snr_db
        collisions = self.collisions
        if rec.present:
            if collisions == "lock_on":
                if rec.locked:
                    if self._locked[rec.dst] is rec:
                        self._locked[rec.dst] = None  # ns-3 UanPhyGen::RxEndEvent
                    if rec.killed:
                        cause = "half_duplex"
                    elif (self.frame_errors is None
                          and typing.cast(float, snr) < self.sinr_threshold_db):
                        alone = rec.power_db - self._noise_db
                        cause = "collision" if alone >= self.sinr_threshold_db else "snr"
                else:
                    cause = rec.lock_cause
                if cause is None:
                    cause = rec.cause  # a corruption (random_loss, burst_loss) of a clean decode
            elif rec.half_duplex:
                cause = "half_duplex"
            elif collisions == "sinr":
                alone = rec.power_db - self._noise_db
                sinr = self._min_sinr_db(rec) if rec.overlaps else alone
                snr = sinr
                if self.frame_errors is None and sinr < self.sinr_threshold_db:
                    cause = "collision" if alone >= self.sinr_threshold_db else "snr"
            elif rec.collided:
                cause = "collision"
        frames = frames_ok = None
        fe = self.frame_errors
        if fe is not None:
            frames = fe.frames(len(rec.packet.payload))
            frames_ok = 0
            if cause is None:
                if collisions not in ("sinr", "lock_on"):
                    snr = rec.power_db - self._noise_db
                frames_ok = fe.decode(typing.cast(float, snr), frames)
                if frames_ok < frames:
                    interfered = bool(rec.overlaps) if collisions == "sinr" else (
                        rec.collided and collisions == "lock_on")
                    cause = "collision" if interfered else "snr"
        range_m = t_range = None
        two_way = False
        clocks = self.clocks
        if clocks is not None and cause is None:
            # the sender's clock stamped the first bit leaving, the receiver's its arrival
            t_tx = rec.t_start - rec.delay
            range_m = owtt_range_m(clocks[rec.src], clocks[rec.dst], t_tx, rec.t_start,
                                   self.sound_speed)
            if self.range_noise is not None:
                range_m += self.range_noise.one_way(self.sound_speed)
            t_range = rec.t_start - range_m / self.sound_speed
        if (cause is None and self.ranging is not None
                and rec.packet.kind in RANGING_KINDS):
            measured = self.ranging.delivered(rec.packet, rec.dst, rec.t_end)
            if measured is not None:  # a reply at its pinger: the two-way range
                range_m, t_range = measured
                two_way = True
        return RxRecord(now, rec.packet.id, rec.src, rec.dst, rec.t_start, rec.dist, rec.delay,
                        "lost" if cause else "delivered", cause, snr, frames, frames_ok,
                        range_m), t_range, two_way

    def _decode(self, packet: Packet) -> PositionMessage:
        """What the receiver reads: the decoded payload, with Gaussian noise on x, y and z."""
        assert self.encoding is not None, "a receiver needs the channel's encoding"
        if type(self.encoding) in _PURE_ENCODINGS:
            m = self._decoded.get(packet.payload)
            if m is None:
                if len(self._decoded) >= 64:  # (receptions of a packet end close together)
                    self._decoded.clear()
                m = self._decoded[packet.payload] = self.encoding.decode(packet.payload)
        else:
            m = self.encoding.decode(packet.payload)
        s = self.payload_noise_std
        if s > 0.0:
            # the standard draws in blocks: the same values, in the same order, as three at
            # a time (numpy's normal fills its output one draw after another, each 0.0 + s *
            # a standard draw); the channel's stream is its own, so nothing else draws between
            z, k = self._noise, self._noise_at
            if k + 3 > len(z):
                z = self._noise = self.rng.standard_normal(NOISE_BLOCK).tolist()
                k = 0
            self._noise_at = k + 3
            m = PositionMessage(m.t, m.x + (0.0 + s * z[k]), m.y + (0.0 + s * z[k + 1]),
                                m.z + (0.0 + s * z[k + 2]))
        return m

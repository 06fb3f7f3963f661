"""User-defined messages: their kinds, their encoding, and each node's end of them.

Lives here: ``MessageKind`` (a message type declared in the scenario's ``messages:``: its
bit-packed fields, its queue policy, its destination and whether it is acknowledged),
``ReceivedMessage`` (what a node is handed when one arrives), ``MessageEndpoint`` (one node's
sending and receiving of them: on demand through ``send``, periodically, and acknowledged
delivery) and ``arq_timeout_s``. Not here: the own-position broadcast (``traffic.py``), the
bit packing itself (``packet.py``), the queue (``modem.py``) or the scenario keys
(``scenario/schema.py``; ``scenario/build.py`` makes the kinds and endpoints).

**Encoding** follows Goby's DCCL (https://libdccl.org, "DCCL Encoders/Decoders": the default
numeric and enumeration codecs of required fields): a field bounded by ``[min, max]`` at
``resolution`` takes ``ceil(log2((max - min) / resolution + 1))`` bits, an enumeration of n
values ``ceil(log2(n))``; a message is its fields' bits concatenated and padded to whole
bytes, and on air it is ``header_bytes`` plus that payload (padded to whole frames when
``frame_bytes`` is set). Values are rounded to the nearest step; a value outside its bounds is
an ``EncodingError`` (DCCL's strict mode).

**Acknowledged delivery** (stop-and-wait ARQ; Bertsekas & Gallager, *Data Networks*, 2nd ed.,
sec. 2.4.1; Goby's queue keeps a message ``waiting_for_ack_`` until its ACK arrives): a message
of a kind with ``ack: true`` sent to one node goes on air with ``attempt`` 1; its destination
answers every copy it decodes with an ACK packet (kind ``ack``: ``header_bytes + ack_bytes`` on
air, the payload the acknowledged packet's number modulo ``256 ** ack_bytes``), sent before
anything else in its queue; the receiver hands over only the first copy. The sender waits
``arq_timeout_s`` from the start of each attempt, twice the largest propagation delay plus the
data's and the ACK's airtimes (plus 1 us, so that an ACK arriving exactly then counts), then
sends the packet again with ``attempt`` K + 1 (the same ``pkt``), up to ``max_attempts``
transmissions; then it gives up (a ``drop`` record, cause ``max_retries``). A message's
``ttl_s`` holds across attempts: one due for a retry after it is dropped ``ttl_expired``.
Messages to a destination that is still waiting for an ACK wait behind it (one message in
flight per destination, as stop-and-wait has it). The timeout assumes the ACK goes on air as
soon as the data has arrived (``aloha``, ``csma``); a MAC that makes it wait for a slot needs
``timeout_s``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections import deque
from collections.abc import Callable, Generator, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import simpy

from acomms_sim.link.modem import Modem, QueuePolicy, airtime_s
from acomms_sim.link.packet import (
    EncodingError,
    MessageField,
    Packet,
    frame_payload,
    pack_fields,
    unpack_fields,
)
from acomms_sim.link.records import DropRecord, RxRecord, TxRecord

if TYPE_CHECKING:
    from acomms_sim.link.hooks import TraceHooks
    from acomms_sim.link.traffic import PacketIds

ACK_KIND = "ack"
"""The kind of acknowledgement packets (CONTRACT.md, Additions)."""

ACK_PRIORITY = math.inf
"""An ACK goes before anything else queued at its sender."""

ARQ_GUARD_S = 1e-6
"""Added to the ARQ timeout, so that an ACK whose last bit arrives exactly at the timeout (two
nodes at the largest distance) is in time whatever the rounding."""


class MessageError(ValueError):
    """A message a node cannot send: an unknown kind, one it does not send, a bad destination."""


@dataclass(frozen=True)
class MessageKind:
    """One message type: its fields, how the queue treats it, where it goes.

    Attributes
    ----------
    name : str
        The kind (the ``msg`` of its tx records).
    fields : tuple of FieldSpec or EnumField
        In the order they are packed.
    priority : float
        Queue priority (higher first; the own-position broadcast has 0 unless configured).
    ttl_s : float or None
        s after generation after which a message still queued is dropped (``ttl_expired``).
    replace : bool
        ``replace: newest``: a newer message of the kind replaces the queued one.
    dst : str or None
        The default destination (None: broadcast).
    ack : bool
        Acknowledged delivery (ARQ) when sent to one node.
    max_attempts : int
        ARQ: transmissions before giving up (``max_retries``).
    timeout_s : float or None
        ARQ: the wait for an ACK after each attempt starts; None: ``arq_timeout_s``.

    Examples
    --------
    >>> from acomms_sim.link.packet import EnumField, FieldSpec
    >>> k = MessageKind("status", (FieldSpec("depth", 0.0, 100.0, 0.1),
    ...                            EnumField("mode", ("idle", "track", "return"))))
    >>> k.bits, k.size_bytes  # 10 + 2 bits
    (12, 2)
    >>> k.decode(k.encode({"depth": 12.34, "mode": "return"}))
    {'depth': 12.3, 'mode': 'return'}
    """

    name: str
    fields: tuple[MessageField, ...]
    priority: float = 0.0
    ttl_s: float | None = None
    replace: bool = False
    dst: str | None = None
    ack: bool = False
    max_attempts: int = 4
    timeout_s: float | None = None

    @functools.cached_property
    def widths(self) -> tuple[int, ...]:
        """Each field's bits."""
        return tuple(f.bits for f in self.fields)

    @property
    def bits(self) -> int:
        """Bits of the packed fields, before padding."""
        return sum(self.widths)

    @property
    def size_bytes(self) -> int:
        """Whole bytes of the encoded message (the payload before framing)."""
        return (self.bits + 7) // 8

    @property
    def policy(self) -> QueuePolicy:
        """What the modem's queue does with this kind."""
        return QueuePolicy(self.priority, self.ttl_s, self.replace)

    def encode(self, values: Mapping[str, Any]) -> bytes:
        """The packed message.

        Raises
        ------
        EncodingError
            A field missing, out of bounds or not among its values, or a field not declared.
        """
        unknown = set(values) - {f.name for f in self.fields}
        if unknown:
            raise EncodingError(f"message {self.name!r} has no field {sorted(unknown)[0]!r} "
                                f"(expected {', '.join(f.name for f in self.fields)})")
        return pack_fields(self.fields, values, self.widths)

    def decode(self, data: bytes) -> dict[str, Any]:
        """The field values a receiver reads (each rounded to its resolution)."""
        values = unpack_fields(self.fields, data, self.widths)
        for f in self.fields:
            res = getattr(f, "resolution", None)
            if res is not None:  # drop the float noise of min + code * resolution
                values[f.name] = round(values[f.name], max(0, 10 - math.floor(math.log10(res))))
        return values

    def lowest(self) -> dict[str, Any]:
        """Every field at its lowest value (what a periodic message says when no one
        provides its values)."""
        return {f.name: f.value(0) for f in self.fields}


@dataclass(frozen=True)
class ReceivedMessage:
    """A user message delivered to a node.

    Attributes
    ----------
    kind : str
    src : str
        The sender.
    fields : dict
        The decoded values (quantised to each field's resolution).
    t_gen : float
        s, when the sender generated it (the sender's clock is the simulation's).
    record : RxRecord
        The reception (``t``: when its last bit arrived, ``delay_s``, ``snr_db``, ...).
    attempt : int or None
        ARQ: which transmission got through (1 for the first).
    packet : Packet or None
        The packet as it came off the air.
    """

    kind: str
    src: str
    fields: dict[str, Any]
    t_gen: float
    record: RxRecord
    attempt: int | None = None
    packet: Packet | None = None


def arq_timeout_s(data_airtime_s: float, ack_airtime_s: float, max_delay_s: float) -> float:
    """The stop-and-wait timeout from the start of an attempt: the data's airtime and
    propagation to the farthest node, the ACK's airtime and its way back, plus ``ARQ_GUARD_S``.

    Examples
    --------
    >>> round(arq_timeout_s(0.23, 0.14, 0.01), 9)  # 2 x 10 ms + 230 ms + 140 ms + 1 us
    0.390001
    """
    return 2.0 * max_delay_s + data_airtime_s + ack_airtime_s + ARQ_GUARD_S


@dataclass(frozen=True)
class Framing:
    """How a node's messages go on air: header, frames, ACK size."""

    header_bytes: int = 0
    frame_bytes: int | None = None
    frames_per_packet: int = 1
    ack_bytes: int = 2
    byte_rate: float = 100.0
    preamble_s: float = 0.0
    max_delay_s: float = 0.0
    """s, the largest propagation delay between two nodes (the ARQ timeout)."""

    def payload(self, data: bytes) -> bytes:
        return frame_payload(data, self.frame_bytes, self.frames_per_packet)

    def airtime_s(self, payload_bytes: int) -> float:
        return airtime_s(self.header_bytes + payload_bytes, self.byte_rate, self.preamble_s)


@dataclass
class _InFlight:
    packet: Packet
    kind: MessageKind
    timer: simpy.Event | None = None


@dataclass
class _Flow:
    """Stop-and-wait towards one destination: the message in flight and those behind it."""

    current: _InFlight | None = None
    waiting: deque[tuple[Packet, MessageKind]] = field(default_factory=deque)


class MessageEndpoint:
    """One node's end of the user messages: what it sends, what it is handed.

    Parameters
    ----------
    env : simpy.Environment
    node : str
    nodes : sequence of str
        Every node id (the destinations a message may name).
    modem : Modem
    kinds : dict
        Kind name -> ``MessageKind``: every kind of the scenario (the node decodes them all).
    sends : iterable of str
        The kinds this node may send (``from``).
    ids : PacketIds
        The run's packet numbering.
    framing : Framing
    hooks : TraceHooks
        Where ``max_retries`` drops are traced.
    end_s : float
        Nothing is generated at or after this time.

    Attributes
    ----------
    on_message : callable or None
        ``on_message(ReceivedMessage)``: called for each user message delivered to this node
        (a broadcast, or a unicast to it; an acknowledged message once, however many copies
        arrive). The agent layer sets it.
    """

    def __init__(self, env: simpy.Environment, node: str, nodes: list[str], modem: Modem,
                 kinds: Mapping[str, MessageKind], sends: set[str] | frozenset[str],
                 ids: PacketIds, framing: Framing, hooks: TraceHooks,
                 end_s: float = math.inf) -> None:
        self.env = env
        self.node = node
        self.nodes = frozenset(nodes)
        self.modem = modem
        self.kinds = dict(kinds)
        self.sends = frozenset(sends)
        self.ids = ids
        self.framing = framing
        self.hooks = hooks
        self.end_s = end_s
        self.on_message: Callable[[ReceivedMessage], None] | None = None
        self.providers: dict[str, Callable[[float], Mapping[str, Any]]] = {}
        self._flows: dict[str, _Flow] = {}
        self._in_flight: dict[int, _InFlight] = {}
        self._seen: set[tuple[str, int]] = set()
        self._ack_mod = 256 ** framing.ack_bytes
        if any(k.ack for k in self.kinds.values()):
            modem.set_policy(ACK_KIND, QueuePolicy(ACK_PRIORITY))
        for kind in self.kinds.values():
            modem.set_policy(kind.name, kind.policy)

    # -- sending ---------------------------------------------------------------------------
    def send(self, kind: str, fields: Mapping[str, Any], dst: str | None = None) -> int | None:
        """Generate a message of ``kind`` now and hand it to the modem.

        Parameters
        ----------
        kind : str
            A kind of the scenario's ``messages:`` that this node sends.
        fields : mapping
            A value for every field (numbers within bounds, enum values by name).
        dst : str, optional
            A node to send it to (unicast); default the kind's ``dst`` (``broadcast``: None).

        Returns
        -------
        int or None
            The packet's number (``pkt`` in the trace), or None at or after the run's end.

        Raises
        ------
        MessageError
            An unknown kind, one this node does not send, or an unknown destination.
        EncodingError
            A field missing or out of bounds, or a message too large for the packet.
        """
        spec = self.kinds.get(kind)
        if spec is None:
            raise MessageError(f"unknown message kind {kind!r} (expected one of "
                               f"{', '.join(sorted(self.kinds)) or 'none: no messages:'})")
        if kind not in self.sends:
            raise MessageError(f"{self.node} does not send {kind!r} (its from: does not "
                               "name it)")
        to = spec.dst if dst is None else (None if dst == "broadcast" else dst)
        if to is not None and (to not in self.nodes or to == self.node):
            raise MessageError(f"dst {to!r} is not another node (expected one of "
                               f"{', '.join(sorted(self.nodes - {self.node}))})")
        payload = self.framing.payload(spec.encode(fields))
        now = self.env.now
        if now >= self.end_s:
            return None
        arq = spec.ack and to is not None
        packet = Packet(self.ids.take(), self.node, kind, payload, self.framing.header_bytes,
                        now, dict(fields), to, 1 if arq else None)
        if not arq:
            self.modem.send(packet)
            return packet.id
        assert to is not None
        flow = self._flows.setdefault(to, _Flow())
        if flow.current is None:
            self._launch(flow, packet, spec)
        else:
            if spec.replace:
                for i, (old, _) in enumerate(flow.waiting):
                    if old.kind == kind:
                        flow.waiting[i] = (packet, spec)
                        self._drop(old, "replaced")
                        return packet.id
            flow.waiting.append((packet, spec))
        return packet.id

    def provide(self, kind: str, values_of: Callable[[float], Mapping[str, Any]]) -> None:
        """Have the periodic messages of ``kind`` say ``values_of(t)`` (by default each field
        is at its lowest value)."""
        self.providers[kind] = values_of

    def start_periodic(self, kind: str, times: Iterator[float]) -> simpy.Process:
        """Send ``kind`` at each of ``times`` (before the run's end)."""
        return self.env.process(self._periodic(kind, times))

    def _periodic(self, kind: str, times: Iterator[float]
                  ) -> Generator[simpy.events.Event, Any, None]:
        spec = self.kinds[kind]
        for t in times:
            if t >= self.end_s:
                return
            if t > self.env.now:
                yield self.env.timeout(t - self.env.now)
            provider = self.providers.get(kind)
            self.send(kind, spec.lowest() if provider is None else provider(self.env.now))

    # -- ARQ, sender side ------------------------------------------------------------------
    def _launch(self, flow: _Flow, packet: Packet, spec: MessageKind) -> None:
        flight = _InFlight(packet, spec)
        flow.current = flight
        self._in_flight[packet.id] = flight
        self.modem.send(packet)

    def timeout_s(self, spec: MessageKind, packet: Packet) -> float:
        """The ARQ wait after an attempt of ``packet`` starts."""
        if spec.timeout_s is not None:
            return spec.timeout_s
        f = self.framing
        return arq_timeout_s(f.airtime_s(len(packet.payload)), f.airtime_s(f.ack_bytes),
                             f.max_delay_s)

    def on_tx(self, record: TxRecord) -> None:
        """An attempt went on air: wait for its ACK."""
        flight = self._in_flight.get(record.pkt)
        if flight is not None and record.attempt == flight.packet.attempt:
            self._arm(flight)

    def on_drop(self, record: DropRecord) -> None:
        """An attempt never went on air, or left the queue."""
        flight = self._in_flight.get(record.pkt)
        if flight is None or record.cause == "max_retries":
            return
        if record.cause in ("tx_dropout", "channel_busy"):
            self._arm(flight)  # the modem tried: the sender waits as if it had sent it
        else:  # queue_full, ttl_expired, replaced: the message is gone; the next goes once
            # this drop is traced (a zero wait keeps the records in causal order)
            def finish(_event: simpy.Event, f: _InFlight = flight) -> None:
                self._finish(f)

            self.env.timeout(0.0).callbacks.append(finish)

    def _arm(self, flight: _InFlight) -> None:
        timer = self.env.timeout(self.timeout_s(flight.kind, flight.packet), flight.packet)
        flight.timer = timer

        def timed_out(event: simpy.Event, f: _InFlight = flight) -> None:
            self._timed_out(f, event)

        timer.callbacks.append(timed_out)

    def _timed_out(self, flight: _InFlight, event: simpy.Event) -> None:
        if flight.timer is not event or self._in_flight.get(flight.packet.id) is not flight:
            return  # acknowledged meanwhile, or an older timer
        packet, spec = flight.packet, flight.kind
        attempt = packet.attempt or 1
        if spec.ttl_s is not None and self.env.now >= packet.t_gen + spec.ttl_s:
            self._drop(packet, "ttl_expired")
        elif attempt >= spec.max_attempts:
            self._drop(packet, "max_retries")
        elif self.env.now < self.end_s:
            flight.packet = dataclasses.replace(packet, attempt=attempt + 1)
            flight.timer = None
            self.modem.send(flight.packet)
            return
        else:
            return  # the run is over: it stays unacknowledged, as queued packets stay unsent
        self._finish(flight)

    def _drop(self, packet: Packet, cause: str) -> None:
        self.hooks.drop(DropRecord(self.env.now, packet.id, self.node, cause,
                                   packet.bytes_on_air, packet.kind))

    def _finish(self, flight: _InFlight) -> None:
        """The message in flight is done with (acknowledged or given up): send the next."""
        packet = flight.packet
        if self._in_flight.get(packet.id) is not flight:
            return
        del self._in_flight[packet.id]
        flight.timer = None
        assert packet.dst is not None
        flow = self._flows[packet.dst]
        flow.current = None
        if flow.waiting:
            nxt, spec = flow.waiting.popleft()
            self._launch(flow, nxt, spec)

    def _acked(self, src: str, code: int) -> None:
        flow = self._flows.get(src)
        flight = flow.current if flow is not None else None
        if flight is not None and flight.packet.id % self._ack_mod == code:
            self._finish(flight)

    # -- receiving -------------------------------------------------------------------------
    def deliver(self, packet: Packet, record: RxRecord) -> None:
        """The channel delivered ``packet`` here (any kind but the own-position broadcast)."""
        if packet.kind == ACK_KIND:
            if packet.dst == self.node:
                self._acked(packet.src, int.from_bytes(packet.payload, "big"))
            return
        spec = self.kinds.get(packet.kind)
        if spec is None or (packet.dst is not None and packet.dst != self.node):
            return  # not a user message, or one for another node
        if packet.attempt is not None:
            self._send_ack(packet)
            key = (packet.src, packet.id)
            if key in self._seen:
                return
            self._seen.add(key)
        if self.on_message is not None:
            self.on_message(ReceivedMessage(packet.kind, packet.src, spec.decode(packet.payload),
                                            packet.t_gen, record, packet.attempt, packet))

    def _send_ack(self, packet: Packet) -> None:
        now = self.env.now
        if now >= self.end_s:
            return
        n = self.framing.ack_bytes
        ack = Packet(self.ids.take(), self.node, ACK_KIND,
                     (packet.id % self._ack_mod).to_bytes(n, "big"), self.framing.header_bytes,
                     now, packet.id, packet.src)
        self.modem.send(ack)


def check_fits(kind: MessageKind, framing: Framing) -> None:
    """Raise ``EncodingError`` if a message of ``kind`` does not fit the modem's packet."""
    framing.payload(bytes(kind.size_bytes))

"""The modem of one node: a byte-rate-limited transmitter with a bounded queue.

Lives here: ``Modem`` (queue, MAC grant, airtime, tx dropouts, and ``reply``: a hardware-timed
answer sent ahead of the queue, as a ping's reply), ``QueuePolicy`` (what the queue does with
each message kind) and ``airtime_s``. Not here: what the water does with a transmission
(``channel.py``); the half-duplex rule is enforced by the channel, which knows every node's
transmit intervals; message kinds and acknowledgements (``messages.py``).

A packet's airtime is ``bytes_on_air / byte_rate + preamble_s`` (UnetStack's framing model; the
WHOI Micro-Modem's probe and null add about 0.3 s, see shared/reference/acoustics.md 2.5).
The queue holds at most ``queue_size`` packets not yet on air; one more is dropped with cause
``queue_full``. A carrier-sensing MAC (``mac.base.CarrierSense``) is asked again at the granted
time: it may let the packet go, back it off, or have it dropped (cause ``channel_busy``).
Driven by callbacks on SimPy events rather than a generator process, because this sits on the
hot path of every packet.

The queue knows message kinds, after Goby's queue (goby3 ``src/acomms/queue/queue.cpp``:
``ttl``, ``max_queue`` with ``newest_first``, a priority per queue). Each kind has a
``QueuePolicy``: when the MAC grants the medium, the queued packet of highest ``priority``
goes, the oldest first among equals (with every priority equal, as without policies, the queue
is FIFO); a packet still queued ``ttl_s`` after its generation is taken out (a ``drop``, cause
``ttl_expired``, Goby's ``Queue::expire``); with ``replace`` a new packet of a kind takes the
place of the one of that kind (and destination) still queued, which is dropped with cause
``replaced`` (Goby's ``max_queue: 1``, ``newest_first: true``: a state message whose newest
value is all that matters). Goby's priority also grows with the time since its queue last
sent (``value_base`` x elapsed / ``ttl``); here it is fixed, so a kind of low priority waits
while higher ones are queued.
"""

from __future__ import annotations

import math
import typing
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import simpy

from acomms_sim.link.hooks import TraceHooks
from acomms_sim.link.loss.schedule import DropoutSchedule
from acomms_sim.link.mac.base import CarrierSense, Mac
from acomms_sim.link.packet import Packet
from acomms_sim.link.records import DropRecord

if TYPE_CHECKING:
    from acomms_sim.link.channel import Channel


def airtime_s(bytes_on_air: int, byte_rate: float, preamble_s: float = 0.0) -> float:
    """Seconds on air for ``bytes_on_air`` bytes at ``byte_rate`` bytes/s plus the preamble.

    Examples
    --------
    >>> airtime_s(23, 100.0)
    0.23
    """
    return bytes_on_air / byte_rate + preamble_s


@dataclass(frozen=True, slots=True)
class QueuePolicy:
    """What a modem's queue does with the packets of one message kind.

    Attributes
    ----------
    priority : float
        Higher goes first when the medium is granted; equal priorities go oldest first.
    ttl_s : float or None
        s after its generation (``t_gen``) at which a packet still queued is dropped
        (``ttl_expired``); None: never.
    replace : bool
        A new packet of this kind replaces the one of this kind (and destination) still queued
        (``replaced``), keeping its place in the queue.
    """

    priority: float = 0.0
    ttl_s: float | None = None
    replace: bool = False


class Modem:
    """One node's transmitter.

    Parameters
    ----------
    env : simpy.Environment
    node_id : str
    node_index : int
        The node's position in agent order (TDMA slots follow it).
    channel : Channel
    mac : Mac
    byte_rate : float
        Bytes per second on air.
    preamble_s : float
        Fixed airtime added to every packet.
    queue_size : int
        Packets that may wait for the medium.
    schedule : DropoutSchedule
    hooks : TraceHooks
    end_s : float
        End of the run: no transmission starts at or after it (what is queued stays unsent).
    policies : dict, optional
        Message kind -> its ``QueuePolicy`` (a kind not listed: priority 0, no ttl, no
        replacement).
    """

    def __init__(self, env: simpy.Environment, node_id: str, node_index: int,
                 channel: Channel, mac: Mac, byte_rate: float, preamble_s: float,
                 queue_size: int, schedule: DropoutSchedule, hooks: TraceHooks,
                 end_s: float = float("inf"),
                 policies: dict[str, QueuePolicy] | None = None) -> None:
        self.env = env
        self.node_id = node_id
        self.node_index = node_index
        self.channel = channel
        self.mac = mac
        self.byte_rate = byte_rate
        self.preamble_s = preamble_s
        self.queue_size = queue_size
        self.schedule = schedule
        self.hooks = hooks
        self.end_s = end_s
        self.queue: deque[Packet] = deque()
        self.busy = False
        self.senses = isinstance(mac, CarrierSense)
        self._attempt = 0
        self._tx_end = -1.0  # when the current transmission's last bit leaves
        self.airtime_used_s = 0.0
        self.packets_sent = 0
        self.policies: dict[str, QueuePolicy] = dict(policies or {})
        self._ranked = any(p.priority != 0.0 for p in self.policies.values())

    def set_policy(self, kind: str, policy: QueuePolicy) -> None:
        """Give ``kind`` its queue policy from now on."""
        self.policies[kind] = policy
        self._ranked = any(p.priority != 0.0 for p in self.policies.values())

    def send(self, packet: Packet) -> None:
        """Hand a packet to the modem now; it waits for the MAC behind earlier ones (or,
        with priorities, behind those of higher priority)."""
        policy = self.policies.get(packet.kind)
        if policy is not None and policy.replace:
            queue = self.queue
            for i, old in enumerate(queue):
                if old.kind == packet.kind and old.dst == packet.dst:
                    queue[i] = packet
                    self._drop(old, "replaced")
                    self._arm_ttl(packet, policy)
                    return
        if len(self.queue) >= self.queue_size:
            self._drop(packet, "queue_full")
            return
        self.queue.append(packet)
        if policy is not None:
            self._arm_ttl(packet, policy)
        if not self.busy:
            self._request()

    def _drop(self, packet: Packet, cause: str) -> None:
        self.hooks.drop(DropRecord(self.env.now, packet.id, self.node_id, cause,
                                   packet.bytes_on_air, packet.kind))

    def _arm_ttl(self, packet: Packet, policy: QueuePolicy) -> None:
        if policy.ttl_s is None:
            return
        wait = max(0.0, packet.t_gen + policy.ttl_s - self.env.now)
        self.env.timeout(wait, packet).callbacks.append(self._expire)

    def _expire(self, event: simpy.Event) -> None:
        packet = typing.cast(Packet, event.value)
        for i, queued in enumerate(self.queue):
            if queued is packet:
                del self.queue[i]
                self._drop(packet, "ttl_expired")
                return

    def _best(self) -> int:
        """The index of the packet to send next: the first of the highest priority."""
        if not self._ranked:
            return 0
        policies = self.policies
        best, best_priority = 0, -math.inf
        for i, packet in enumerate(self.queue):
            policy = policies.get(packet.kind)
            priority = 0.0 if policy is None else policy.priority
            if priority > best_priority:
                best, best_priority = i, priority
        return best

    def _pop(self) -> Packet:
        i = self._best() if self._ranked else 0
        if i == 0:
            return self.queue.popleft()
        packet = self.queue[i]
        del self.queue[i]
        return packet

    def _request(self) -> None:
        if not self.queue:  # expired while a reply was on air
            self.busy = False
            return
        head = self.queue[self._best() if self._ranked else 0]
        now = self.env.now
        at = self.mac.next_tx_time(self.node_index, now,
                                   head.bytes_on_air / self.byte_rate + self.preamble_s)
        if at >= self.end_s:
            return  # the run is over before the MAC would grant it: it stays queued, unsent
        self.busy = True
        if at <= now:
            self._start()
        else:
            self.env.timeout(at - now).callbacks.append(self._start)

    def _start(self, _event: object = None) -> None:
        now = self.env.now
        if not self.queue:  # what was queued expired while the MAC held the medium for it
            self._idle()
            return
        if now < self._tx_end:
            # a reply (``reply``) is on air: ask the MAC again when it ends
            self.env.timeout(self._tx_end - now).callbacks.append(lambda _e: self._request())
            return
        if self.senses:
            self._attempt += 1
            verdict = typing.cast(CarrierSense, self.mac).access(self.node_id, now,
                                                                 self._attempt)
            if verdict is None or verdict > 0.0:
                if verdict is None:
                    packet = self._pop()
                    self._drop(packet, "channel_busy")
                    self._idle()
                elif now + verdict >= self.end_s:
                    self.busy = False  # the run ends during the backoff: it stays queued
                else:
                    self.env.timeout(verdict).callbacks.append(self._start)
                return
        self._attempt = 0
        packet = self._pop()
        if self.schedule and self.schedule.tx_blocked(self.node_id, now):
            self._drop(packet, "tx_dropout")
            self._idle()
            return
        self.env.timeout(self._on_air(packet, now)).callbacks.append(self._finish)

    def _on_air(self, packet: Packet, now: float) -> float:
        duration = packet.bytes_on_air / self.byte_rate + self.preamble_s  # airtime_s
        self.airtime_used_s += duration
        self.packets_sent += 1
        self._tx_end = now + duration
        self.channel.transmit(self, packet, now, now + duration)
        return duration

    def reply(self, packet: Packet) -> None:
        """Put ``packet`` on air now, ahead of the queue and without the MAC: a modem's
        hardware-timed answer (the ping reply after its fixed turnaround, ``ranging.py``).
        A packet queued meanwhile waits for it to end. If the node is transmitting, the reply
        is dropped (cause ``modem_busy``); under a tx dropout, with cause ``tx_dropout``;
        at or after the run's end, nothing is sent."""
        now = self.env.now
        if now >= self.end_s:
            return
        cause = ("modem_busy" if now < self._tx_end else
                 "tx_dropout" if self.schedule and self.schedule.tx_blocked(self.node_id, now)
                 else None)
        if cause is not None:
            self._drop(packet, cause)
            return
        self._on_air(packet, now)

    def _finish(self, _event: object = None) -> None:
        self._idle()

    def _idle(self) -> None:
        self.busy = False
        self._attempt = 0
        if self.queue:
            self._request()

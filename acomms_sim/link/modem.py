"""The modem of one node: a byte-rate-limited transmitter with a bounded FIFO queue.

Lives here: ``Modem`` (queue, MAC grant, airtime, tx dropouts, and ``reply``: a hardware-timed
answer sent ahead of the queue, as a ping's reply) and ``airtime_s``. Not here:
what the water does with a transmission (``channel.py``); the half-duplex rule is enforced by
the channel, which knows every node's transmit intervals.

A packet's airtime is ``bytes_on_air / byte_rate + preamble_s`` (UnetStack's framing model; the
WHOI Micro-Modem's probe and null add about 0.3 s, see shared/reference/acoustics.md 2.5).
The queue holds at most ``queue_size`` packets not yet on air; one more is dropped with cause
``queue_full``. A carrier-sensing MAC (``mac.base.CarrierSense``) is asked again at the granted
time: it may let the packet go, back it off, or have it dropped (cause ``channel_busy``).
Driven by callbacks on SimPy events rather than a generator process, because this sits on the
hot path of every packet.
"""

from __future__ import annotations

import typing
from collections import deque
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
    """

    def __init__(self, env: simpy.Environment, node_id: str, node_index: int,
                 channel: Channel, mac: Mac, byte_rate: float, preamble_s: float,
                 queue_size: int, schedule: DropoutSchedule, hooks: TraceHooks,
                 end_s: float = float("inf")) -> None:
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

    def send(self, packet: Packet) -> None:
        """Hand a packet to the modem now; it waits for the MAC behind earlier ones."""
        if len(self.queue) >= self.queue_size:
            self.hooks.drop(DropRecord(self.env.now, packet.id, self.node_id, "queue_full",
                                       packet.bytes_on_air))
            return
        self.queue.append(packet)
        if not self.busy:
            self._request()

    def _request(self) -> None:
        head = self.queue[0]
        now = self.env.now
        at = self.mac.next_tx_time(self.node_index, now,
                                   airtime_s(head.bytes_on_air, self.byte_rate, self.preamble_s))
        if at >= self.end_s:
            return  # the run is over before the MAC would grant it: it stays queued, unsent
        self.busy = True
        if at <= now:
            self._start()
        else:
            self.env.timeout(at - now).callbacks.append(self._start)

    def _start(self, _event: object = None) -> None:
        now = self.env.now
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
                    packet = self.queue.popleft()
                    self.hooks.drop(DropRecord(now, packet.id, self.node_id, "channel_busy",
                                               packet.bytes_on_air))
                    self._idle()
                elif now + verdict >= self.end_s:
                    self.busy = False  # the run ends during the backoff: it stays queued
                else:
                    self.env.timeout(verdict).callbacks.append(self._start)
                return
        self._attempt = 0
        packet = self.queue.popleft()
        if self.schedule and self.schedule.tx_blocked(self.node_id, now):
            self.hooks.drop(DropRecord(now, packet.id, self.node_id, "tx_dropout",
                                       packet.bytes_on_air))
            self._idle()
            return
        self.env.timeout(self._on_air(packet, now)).callbacks.append(self._finish)

    def _on_air(self, packet: Packet, now: float) -> float:
        duration = airtime_s(packet.bytes_on_air, self.byte_rate, self.preamble_s)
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
            self.hooks.drop(DropRecord(now, packet.id, self.node_id, cause,
                                       packet.bytes_on_air))
            return
        self._on_air(packet, now)

    def _finish(self, _event: object = None) -> None:
        self._idle()

    def _idle(self) -> None:
        self.busy = False
        self._attempt = 0
        if self.queue:
            self._request()

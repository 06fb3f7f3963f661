"""Two-way travel-time ranging: modem pings and their replies, and the range a pinger measures.

Lives here: ``PingMessage`` (what a ``ping`` or ``ping_reply`` packet says), ``twtt_range_m``
(the range from the pinger's own clock), ``TwoWayRanging`` (each pinger's schedule, the
replier's fixed turnaround, the pinger's measurement) and ``RangeNoise`` (timing jitter on
every measured travel time). Not here: the clocks (``clocks.py``), putting a packet on air
(``modem.py``: ``Modem.reply`` sends the reply ahead of the queue, without the MAC), or what
an agent does with a range (the agents' EKF bank).

The WHOI Micro-Modem pings another modem with ``$CCMPC,SRC,DEST`` (a mini-packet; the reply,
``$CAMPR,SRC,DEST,TRAVELTIME``, reports the one-way travel time: Micro-Modem software interface
guide) and, on the Micro-Modem 2, ``$CCCMD,PNG``; WHOI's ros_acomms simulates it in
``ros_acomms_modeling/src/modem_sim_node.py`` (``handle_ping_modem``, ``handle_ping_rx``; the
``PingReply`` message carries ``owtt`` and ``tat``, the turnaround time). The addressed modem
answers a fixed turnaround ``T`` after it has decoded the ping, counted on its own clock. The
pinger times the whole exchange on its own clock, from the ping's first bit leaving to the
reply's last bit arriving, and takes off what it knows: the turnaround and both airtimes
``A_p``, ``A_r`` (its byte rate and preamble)::

    range = c ((1 + drift_p) (t_reply_end - t_ping) - T - A_p - A_r) / 2

With ``t_reply_end - t_ping = d1/c + A_p + T/(1 + drift_r) + d2/c + A_r`` (``d1`` the distance
when the ping left, ``d2`` when the reply left) this is ``(d1 + d2) / 2`` plus
``c/2 (drift_p (t_reply_end - t_ping) - T drift_r / (1 + drift_r))``: each clock's offset
cancels (every time is a difference on one clock), and what is left of the drifts is tiny
(10 ppm on a 2 s exchange: 1.5 cm). No synchronised clocks are needed, unlike one-way ranging.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import simpy

from acomms_sim.link.clocks import Clock
from acomms_sim.link.modem import airtime_s
from acomms_sim.link.packet import Packet
from acomms_sim.link.records import TxRecord

if TYPE_CHECKING:
    from acomms_sim.link.modem import Modem
    from acomms_sim.link.traffic import PacketIds

PING = "ping"
PING_REPLY = "ping_reply"
RANGING_KINDS = frozenset({PING, PING_REPLY})


@dataclass(frozen=True, slots=True)
class PingMessage:
    """A ping (``kind`` ``ping``) or its reply (``ping_reply``): the mini-packet's source and
    destination addresses, and the ping a reply answers (its packet id)."""

    src: str
    dst: str
    ping: int


def twtt_range_m(pinger: Clock, t_ping: float, t_reply_end: float, turnaround_s: float,
                 airtime_ping_s: float, airtime_reply_s: float, sound_speed: float) -> float:
    """The range (m) a pinger measures on its own clock (see the module docstring).

    Parameters
    ----------
    pinger : Clock
    t_ping : float
        True time (s) the ping's first bit left the pinger.
    t_reply_end : float
        True time (s) the reply's last bit reached the pinger.
    turnaround_s, airtime_ping_s, airtime_reply_s : float
        What the pinger takes off: the replier's turnaround and the two airtimes (s).
    sound_speed : float
        m/s.

    Examples
    --------
    500 m away and still: 1/3 s each way, 0.04 s of airtime each way, 0.5 s of turnaround:

    >>> t_end = 10.0 + 0.04 + 1 / 3 + 0.5 + 1 / 3 + 0.04
    >>> round(twtt_range_m(Clock(offset_s=3.0), 10.0, t_end, 0.5, 0.04, 0.04, 1500.0), 9)
    500.0
    """
    round_trip = pinger.read(t_reply_end) - pinger.read(t_ping)
    return sound_speed * (round_trip - turnaround_s - airtime_ping_s - airtime_reply_s) / 2.0


class RangeNoise:
    """Gaussian jitter of ``std_s`` on every travel time a modem measures (its detector's
    timing), from one stream: ``c std_s`` of range noise one way, ``c std_s / sqrt(2)`` two way
    (two detections, each jittered, in a round trip halved)."""

    def __init__(self, std_s: float, rng: np.random.Generator) -> None:
        self.std_s = std_s
        self.rng = rng

    def one_way(self, sound_speed: float) -> float:
        """Range noise (m) of a one-way travel time."""
        return sound_speed * self.std_s * float(self.rng.standard_normal())

    def two_way(self, sound_speed: float) -> float:
        """Range noise (m) of a two-way travel time."""
        return sound_speed * self.std_s * math.sqrt(0.5) * float(self.rng.standard_normal())


RangeReceiver = Callable[[str, float, float, bool], None]
"""``receiver(other, range_m, t_range, two_way)``: a node measured ``range_m`` to ``other`` as
of time ``t_range`` (one way: when the packet left; two way: halfway between the ping leaving
and the reply leaving)."""


class TwoWayRanging:
    """Every pinger's pings, every replier's replies, and the ranges pingers measure.

    Each pinger sends a ping every ``period_s`` from its phase, to each of its destinations in
    turn (a pinger of three peers pings each one every ``3 period_s``). A ping goes through its
    modem's queue and MAC like any packet; the addressed node's modem replies ``turnaround_s``
    (on its clock) after the ping's last bit, with ``Modem.reply`` (ahead of its queue, without
    the MAC: a hardware-timed answer). Both occupy the channel: they collide, are lost to
    half-duplex and dropouts, and are traced as packets of kinds ``ping`` and ``ping_reply``.

    Parameters
    ----------
    env : simpy.Environment
    modems : dict
        Node id -> its ``Modem``.
    targets : dict
        Pinger id -> the nodes it pings, in turn.
    phases : dict
        Pinger id -> its first ping's time (s).
    period_s, turnaround_s : float
    ping_bytes, header_bytes : int
        Payload of a ping and of a reply, and the link header on air.
    byte_rate, preamble_s, sound_speed : float
    clocks : dict, optional
        Node id -> its ``Clock``; none: perfect clocks (two-way ranging needs no sync).
    ids : PacketIds
    end_s : float
        No ping is generated, and no reply sent, at or after it.
    noise : RangeNoise, optional
    """

    def __init__(self, env: simpy.Environment, modems: dict[str, Modem],
                 targets: dict[str, Sequence[str]], phases: dict[str, float], period_s: float,
                 turnaround_s: float, ping_bytes: int, header_bytes: int, byte_rate: float,
                 preamble_s: float, sound_speed: float, clocks: dict[str, Clock] | None,
                 ids: PacketIds, end_s: float, noise: RangeNoise | None = None) -> None:
        self.env = env
        self.modems = modems
        self.targets = {a: list(b) for a, b in targets.items() if b}
        self.period_s = period_s
        self.turnaround_s = turnaround_s
        self.ping_bytes = ping_bytes
        self.header_bytes = header_bytes
        self.airtime_s = airtime_s(header_bytes + ping_bytes, byte_rate, preamble_s)
        self.sound_speed = sound_speed
        self.clocks = clocks or {}
        self.ids = ids
        self.end_s = end_s
        self.noise = noise
        self._launched: dict[int, float] = {}
        """Ping id -> when its first bit left (the pinger's own record of its ping)."""
        self.processes = [env.process(self._pinger(a, phases.get(a, 0.0)))
                          for a in self.targets]

    def clock(self, node: str) -> Clock:
        return self.clocks.get(node) or Clock()

    def _packet(self, src: str, kind: str, message: PingMessage) -> Packet:
        return Packet(self.ids.take(), src, kind, bytes(self.ping_bytes), self.header_bytes,
                      self.env.now, message)

    def _pinger(self, node: str, phase: float) -> simpy.events.ProcessGenerator:
        targets = self.targets[node]
        k = 0
        while True:
            t = phase + k * self.period_s
            if t >= self.end_s:
                return
            if t > self.env.now:
                yield self.env.timeout(t - self.env.now)
            dst = targets[k % len(targets)]
            packet = self._packet(node, PING, PingMessage(node, dst, -1))
            self.modems[node].send(packet)
            k += 1

    def tx(self, record: TxRecord) -> None:
        """The tx hook: a pinger notes when each of its pings went on air."""
        if record.msg == PING:
            self._launched[record.pkt] = record.t

    def delivered(self, packet: Packet, dst: str, t_end: float) -> tuple[float, float] | None:
        """A ranging packet was delivered at ``dst`` (its last bit at ``t_end``): a ping to
        ``dst`` is answered; a reply to ``dst`` gives its range and the time the range is of
        (``(range_m, t_range)``, else None)."""
        m = packet.message
        if not isinstance(m, PingMessage) or m.dst != dst:
            return None
        if packet.kind == PING:
            wait = self.turnaround_s / (1.0 + self.clock(dst).drift)
            reply = PingMessage(dst, m.src, packet.id)
            self.env.timeout(wait).callbacks.append(
                lambda _e: self._reply(dst, reply))
            return None
        t_ping = self._launched.pop(m.ping, None)
        if t_ping is None:
            return None
        c = self.sound_speed
        r = twtt_range_m(self.clock(dst), t_ping, t_end, self.turnaround_s, self.airtime_s,
                         self.airtime_s, c)
        if self.noise is not None:
            r += self.noise.two_way(c)
        # halfway between the ping leaving and the reply leaving (its last bit at t_end)
        t_reply = t_end - self.airtime_s - r / c
        return r, 0.5 * (t_ping + t_reply)

    def _reply(self, node: str, message: PingMessage) -> None:
        if self.env.now >= self.end_s:
            return
        self.modems[node].reply(self._packet(node, PING_REPLY, message))

"""Traffic sources: when each node generates its own-position broadcast.

Lives here: ``periodic`` and ``poisson`` generation times, and ``Broadcaster``, the SimPy
process that turns them into packets for a modem. Not here: what the message says (the node's
``message_of`` callback) or how it is encoded (``packet.py``).

Periodic: the k-th broadcast at ``phase + k period + U(0, jitter)``; Poisson: exponential gaps
of mean ``period`` from ``phase``. Nothing is generated at or after the run's end.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterator
from dataclasses import dataclass
from itertools import count
from typing import Any

import numpy as np
import simpy

from acomms_sim.link.modem import Modem
from acomms_sim.link.packet import Encoding, Packet, PositionMessage, frame_payload


def periodic_times(period: float, phase: float, jitter: float,
                   rng: np.random.Generator) -> Iterator[float]:
    """Generation times ``phase + k period + U[0, jitter)``, k = 0, 1, ... (non-decreasing as
    long as ``jitter < period``)."""
    for k in count():
        yield phase + k * period + (float(rng.uniform(0.0, jitter)) if jitter > 0 else 0.0)


def poisson_times(period: float, phase: float, rng: np.random.Generator) -> Iterator[float]:
    """A Poisson process of rate ``1/period`` starting at ``phase``."""
    t = phase
    while True:
        t += float(rng.exponential(period))
        yield t


@dataclass
class PacketIds:
    """Hands out packet ids in order of generation, unique within a run."""

    next_id: int = 0

    def take(self) -> int:
        self.next_id += 1
        return self.next_id - 1


class Broadcaster:
    """Generates one node's broadcasts and hands them to its modem.

    Parameters
    ----------
    env : simpy.Environment
    node_id : str
    modem : Modem
    times : iterator of float
        Generation times (``periodic_times`` or ``poisson_times``).
    message_of : callable
        ``message_of(t) -> PositionMessage``: what the node says at ``t``.
    encoding : Encoding
    frame_bytes : int or None
    header_bytes : int
    ids : PacketIds
    end_s : float
        Nothing is generated at or after this time.
    frames_per_packet : int
        Frames of ``frame_bytes`` a packet may hold.
    """

    def __init__(self, env: simpy.Environment, node_id: str, modem: Modem,
                 times: Iterator[float], message_of: Callable[[float], PositionMessage],
                 encoding: Encoding, frame_bytes: int | None, header_bytes: int,
                 ids: PacketIds, end_s: float, frames_per_packet: int = 1) -> None:
        self.env = env
        self.node_id = node_id
        self.modem = modem
        self.times = times
        self.message_of = message_of
        self.encoding = encoding
        self.frame_bytes = frame_bytes
        self.frames_per_packet = frames_per_packet
        self.header_bytes = header_bytes
        self.ids = ids
        self.end_s = end_s
        self.stopped = False
        self.process = env.process(self._run())

    def stop(self) -> None:
        """Generate nothing more from now on (the node's traffic comes from elsewhere: an
        external program's, in ``acomms_sim.emulate``)."""
        self.stopped = True

    def _run(self) -> Generator[simpy.events.Event, Any, None]:
        for t in self.times:
            if t >= self.end_s or self.stopped:
                return
            if t > self.env.now:
                yield self.env.timeout(t - self.env.now)
                if self.stopped:
                    return
            now = self.env.now
            message = self.message_of(now)
            payload = self.encoding.encode(message)
            if self.frame_bytes is not None:
                payload = frame_payload(payload, self.frame_bytes, self.frames_per_packet)
            ids = self.ids
            pid = ids.next_id  # ids.take(), without the call
            ids.next_id = pid + 1
            self.modem.send(Packet(pid, self.node_id, PositionMessage.KIND, payload,
                                   self.header_bytes, now, message))

"""Flat trace records: what the link layer reports at its protocol boundaries.

Lives here: the three record types (``TxRecord``, ``RxRecord``, ``DropRecord``) and the list
of loss causes, beside the link that produces them (as ns-3's trace sources are declared by
the object that fires them). This module imports nothing but the standard library. Not here:
writing them anywhere (``trace/sinks.py``) or reading them back (``trace/read.py``). The link
layer builds these and hands them to whatever subscribed (``link.hooks.TraceHooks``); the
fields are those of trace.jsonl in CONTRACT.md. ``acomms_sim.trace.records`` is the same
module under its former name.
"""

from __future__ import annotations

from dataclasses import dataclass

CAUSES: tuple[str, ...] = (
    "random_loss", "burst_loss", "range", "snr", "collision", "half_duplex",
    "rx_dropout", "tx_dropout", "link_down",
)
"""Every loss cause a reception (``rx``) or a packet (``drop``) can carry."""

DROP_CAUSES: tuple[str, ...] = ("queue_full", "tx_dropout", "channel_busy", "modem_busy",
                                 "ttl_expired", "replaced", "max_retries")
"""Every cause a ``drop`` record can carry: never on air (``queue_full``, ``tx_dropout``,
``channel_busy``, ``modem_busy``), taken out of the queue (``ttl_expired``: older than its
kind's ``ttl_s``; ``replaced``: a newer message of its kind took its place, ``replace:
newest``), or given up by acknowledged delivery after ``max_attempts`` transmissions without
an ACK (``max_retries``)."""


@dataclass(slots=True)
class TxRecord:
    """A packet went on air at ``t``; its last bit left at ``t_end``."""

    t: float
    pkt: int
    src: str
    bytes: int
    t_end: float
    msg: str
    t_gen: float
    dst: str | None = None
    """The one node a unicast packet is for (None: a broadcast)."""
    attempt: int | None = None
    """With acknowledged delivery (ARQ): 1 for the first transmission, 2 for the first retry..."""


@dataclass(slots=True)
class RxRecord:
    """One reception of packet ``pkt`` at ``dst``, resolved when its last bit arrived (``t``)."""

    t: float
    pkt: int
    src: str
    dst: str
    t_start: float
    dist_m: float
    delay_s: float
    outcome: str
    cause: str | None
    snr_db: float | None
    frames: int | None = None
    """With frame errors in force (``comms.modem``, ``comms.fer_curve``): the packet's frames."""
    frames_ok: int | None = None
    """With frame errors in force: the frames the receiver decoded (``frames`` if delivered)."""
    range_m: float | None = None
    """With ``comms.clocks`` set, on a delivered reception: the one-way travel-time range (m)."""


@dataclass(slots=True)
class DropRecord:
    """A packet that never went on air (queue full, its sender under a tx dropout, ...), or that
    left the queue unsent (``ttl_expired``, ``replaced``), or whose sender gave up waiting for
    its acknowledgement (``max_retries``)."""

    t: float
    pkt: int
    src: str
    cause: str
    bytes: int
    msg: str | None = None
    """The packet's message kind (written to the trace for every kind but ``position``)."""

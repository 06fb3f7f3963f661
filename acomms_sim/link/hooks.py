"""Trace hooks: named points at the link layer's protocol boundaries that sinks subscribe to.

Lives here: ``TraceHooks``, lists of callables (tx, rx, drop), in the manner of ns-3's trace
sources. Not here: any sink (``acomms_sim.trace.sinks``): the link layer never knows who
listens.

A sink that has a method ``rx_fields(t, pkt, src, dst, t_start, dist_m, delay_s, outcome,
cause, snr_db, frames=None, frames_ok=None, range_m=None)`` (the ``RxRecord`` fields, in
order) is handed each reception's fields as arguments instead of an ``RxRecord``: when every
rx subscriber takes fields, the channel builds no record for a reception nobody else needs
(one per receiver per packet, the link layer's most frequent event).

A sink that also has ``rx_batch(t, pkt, src, dst, t_start, dist_m, delay_s, cause, snr_db)``
is handed several receptions of one packet at once: ``pkt`` and ``src`` are theirs, ``t``,
``dst``, ``t_start``, ``dist_m``, ``delay_s`` and ``cause`` sequences of equal length, in
the order the receptions are traced (``dst``, ``dist_m`` and ``delay_s`` tuples), ``snr_db``
a sequence or None (every one None); the outcome is ``"lost"`` if the cause is set, else
``"delivered"``, and frames, frames_ok and range_m are None. The channel uses it (in its
batched mode, ``link/channel.py``) when every rx subscriber has it: it must do what the same
receptions given one by one to ``rx_fields`` would.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from acomms_sim.link.records import DropRecord, RxRecord, TxRecord


@dataclass
class TraceHooks:
    """Subscribers per event; the channel and modems call ``tx``, ``rx`` and ``drop``."""

    on_tx: list[Callable[[TxRecord], None]] = field(default_factory=list)
    on_rx: list[Callable[[RxRecord], None]] = field(default_factory=list)
    on_drop: list[Callable[[DropRecord], None]] = field(default_factory=list)
    on_rx_fields: list[Callable[..., Any]] = field(default_factory=list)
    """``rx_fields`` methods: called with a reception's fields instead of an ``RxRecord``."""
    on_rx_batch: list[Callable[..., Any]] = field(default_factory=list)
    """``rx_batch`` methods of the sinks in ``on_rx_fields`` that have one."""

    def subscribe(self, sink: object) -> None:
        """Attach every ``tx``/``rx``/``drop`` method that ``sink`` has (``rx_fields`` in place
        of ``rx`` if it has both; ``rx_batch`` too if it has ``rx_fields``)."""
        for name, hooks in (("tx", self.on_tx), ("drop", self.on_drop)):
            method = getattr(sink, name, None)
            if method is not None:
                hooks.append(method)
        fields = getattr(sink, "rx_fields", None)
        if fields is not None:
            self.on_rx_fields.append(fields)
            batch = getattr(sink, "rx_batch", None)
            if batch is not None:
                self.on_rx_batch.append(batch)
        else:
            method = getattr(sink, "rx", None)
            if method is not None:
                self.on_rx.append(method)

    def tx(self, record: TxRecord) -> None:
        for h in self.on_tx:
            h(record)

    def rx(self, record: RxRecord) -> None:
        for h in self.on_rx:
            h(record)
        if self.on_rx_fields:
            emit_fields(self.on_rx_fields, record)

    def drop(self, record: DropRecord) -> None:
        for h in self.on_drop:
            h(record)


def emit_fields(hooks: list[Callable[..., Any]], r: RxRecord) -> None:
    """Call each ``rx_fields`` hook with the fields of ``r``."""
    for h in hooks:
        h(r.t, r.pkt, r.src, r.dst, r.t_start, r.dist_m, r.delay_s, r.outcome, r.cause,
          r.snr_db, r.frames, r.frames_ok, r.range_m)

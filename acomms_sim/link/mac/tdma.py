"""Fixed TDMA: one slot per node in agent order, a transmission only at the start of its slot.

Node ``i`` of ``n`` owns the slots starting at ``offset + i P + k n P`` with ``P = slot_s +
guard_s`` (k = 0, 1, ...), one packet per slot. Two transmissions in consecutive slots cannot
overlap at any receiver, nor overlap a receiver's own transmission, when
``airtime + max propagation delay <= P``; the scenario layer warns when ``slot_s`` alone is
shorter than that (the guard is extra margin). As Goby's ``MAC_FIXED_DECENTRALIZED``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Tdma:
    """Slots of ``slot_s`` plus ``guard_s`` for ``n_nodes`` nodes, the cycle starting at
    ``offset_s``."""

    n_nodes: int
    slot_s: float
    guard_s: float = 0.0
    offset_s: float = 0.0

    @property
    def period_s(self) -> float:
        """One slot with its guard."""
        return self.slot_s + self.guard_s

    @property
    def frame_s(self) -> float:
        """A whole cycle, every node's slot once."""
        return self.n_nodes * self.period_s

    def next_tx_time(self, node_index: int, now: float, airtime_s: float) -> float:
        first = self.offset_s + node_index * self.period_s
        if now <= first:
            return first
        k = math.ceil((now - first) / self.frame_s - 1e-12)
        return first + k * self.frame_s

"""Pure ALOHA: transmit as soon as the modem is idle, no carrier sense.

Source: N. Abramson, "The ALOHA system", AFIPS 1970. With Poisson traffic of rate lambda per
node, N nodes, airtime T and negligible propagation delay, a reception survives at a given
half-duplex receiver with probability ``exp(-2 (N-1) lambda T)`` (the N-2 other senders and the
receiver itself must stay silent for the vulnerable window 2T); ns-3's ``UanMacAloha``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Aloha:
    """Every request is granted at once."""

    def next_tx_time(self, node_index: int, now: float, airtime_s: float) -> float:
        return now

"""The contract of a medium-access protocol: when may the head of a node's queue go on air.

Lives here: the ``Mac`` protocol. Not here: the protocols (``aloha.py``, ``tdma.py``) or the
queue itself (``modem.py``). A MAC is consulted only when the modem is idle and has a packet.
"""

from __future__ import annotations

from typing import Protocol


class Mac(Protocol):
    """Grants transmission times."""

    def next_tx_time(self, node_index: int, now: float, airtime_s: float) -> float:
        """The earliest time >= ``now`` at which node ``node_index`` may start a transmission
        of ``airtime_s`` seconds."""
        ...

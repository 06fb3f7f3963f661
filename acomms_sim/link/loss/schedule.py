"""Authored dropout schedules: time windows in which a node or a directed link is silent.

Lives here: ``DropoutWindow`` and ``DropoutSchedule`` with the three questions the link layer
asks. Not here: random outage generators (they expand into explicit windows in the scenario
layer, so a run's schedule is always visible and replayable).

Semantics (CONTRACT.md, ``comms.dropouts``):

- a node window with mode ``tx`` (or ``both``) covering ``[start, end)`` stops the node's packets
  from going on air: a packet whose transmission would start in the window is dropped (``drop``
  record, cause ``tx_dropout``);
- mode ``rx`` (or ``both``) makes the node deaf: a reception whose arrival ``[t_start, t_end]``
  overlaps the window is lost (cause ``rx_dropout``);
- a link window ``[src, dst]`` loses that directed link's receptions whose arrival overlaps the
  window (cause ``link_down``);
- ``end`` omitted (None) means until the end of the run.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class DropoutWindow:
    """One window: ``node`` (with ``mode``) or ``link`` = (src, dst); ``end`` None = open."""

    start: float
    end: float | None = None
    node: str | None = None
    link: tuple[str, str] | None = None
    mode: str | None = None

    @property
    def stop(self) -> float:
        """End of the window, ``inf`` when open-ended."""
        return math.inf if self.end is None else self.end

    def covers(self, t: float) -> bool:
        """True when ``start <= t < end``."""
        return self.start <= t < self.stop

    def overlaps(self, a: float, b: float) -> bool:
        """True when the interval ``[a, b]`` meets the window ``[start, end)``."""
        return a < self.stop and self.start <= b


class DropoutSchedule:
    """Answers, for any time, whether a node may transmit or hear and whether a link is up."""

    def __init__(self, windows: tuple[DropoutWindow, ...] = ()) -> None:
        self.windows = tuple(windows)
        self._tx: dict[str, list[DropoutWindow]] = defaultdict(list)
        self._rx: dict[str, list[DropoutWindow]] = defaultdict(list)
        self._link: dict[tuple[str, str], list[DropoutWindow]] = defaultdict(list)
        for w in self.windows:
            if w.link is not None:
                self._link[w.link].append(w)
            elif w.node is not None:
                mode = w.mode or "tx"
                if mode in ("tx", "both"):
                    self._tx[w.node].append(w)
                if mode in ("rx", "both"):
                    self._rx[w.node].append(w)

    def tx_blocked(self, node: str, t: float) -> bool:
        """Whether ``node`` is under a tx dropout at ``t``."""
        return any(w.covers(t) for w in self._tx.get(node, ()))

    def rx_blocked(self, node: str, t_start: float, t_end: float) -> bool:
        """Whether a reception at ``node`` arriving over ``[t_start, t_end]`` meets an rx window."""
        return any(w.overlaps(t_start, t_end) for w in self._rx.get(node, ()))

    def link_blocked(self, src: str, dst: str, t_start: float, t_end: float) -> bool:
        """Whether the directed link is down at some point of ``[t_start, t_end]``."""
        return any(w.overlaps(t_start, t_end) for w in self._link.get((src, dst), ()))

    def __bool__(self) -> bool:
        return bool(self.windows)

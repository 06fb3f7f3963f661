"""The contract of a propagation model: delay and path loss between two points.

Lives here: the ``Propagation`` protocol and plain helpers shared by the models. Not here: the
formulas themselves (one module per model beside this file) or any notion of packets.

Following ns-3's ``UanPropModel`` (``GetDelay``, ``GetPathLossDb``), a propagation model answers
two questions about a pair of positions; the names carry the units.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

Point = Sequence[float]


class Propagation(Protocol):
    """What the channel asks of the water between two positions (world frame, m)."""

    @property
    def sound_speed(self) -> float:
        """Effective sound speed (m/s): what one-way travel-time ranging divides by."""
        ...

    def delay_s(self, a: Point, b: Point) -> float:
        """Travel time of sound from ``a`` to ``b`` (s)."""
        ...

    def path_loss_db(self, a: Point, b: Point, frequency_khz: float) -> float:
        """Transmission loss from ``a`` to ``b`` at ``frequency_khz`` (dB)."""
        ...


def distance_m(a: Point, b: Point) -> float:
    """Euclidean distance between two 3-D points (m); depth counts (unlike MOOS's 2-D range)."""
    return math.dist(a, b)

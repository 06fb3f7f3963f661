"""What every formation strategy shares: candidate points on the circle and the result type."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

#: Slack (rad) added to the agreement tolerance. Slots are angles on a candidate grid (72
#: candidates: 5 deg steps), so the default tolerance of 10 deg is exactly two steps, and the
#: difference of two candidates two steps apart comes out of ``np.angle`` up to a few 1e-16 rad
#: either side of ``math.radians(10)``: without the slack, float round-off decides whether two
#: views of the same formation agree (33 of the 72 two-step pairs did not). 1e-9 rad is far
#: above that round-off and far below any difference that means something (1e-8 m on a 10 m
#: circle).
AGREEMENT_SLACK_RAD = 1e-9


@dataclass(frozen=True)
class Assignment:
    """One agent's view of the whole formation.

    Attributes
    ----------
    angles : ndarray, shape (n,)
        Each agent's slot as a polar angle about the target (rad, math convention: from +x,
        counter-clockwise), in agent order.
    key : tuple of int
        A discrete label of the assignment (candidate or slot indices) used to decide whether
        two agents agree; equality of assignments is equality of keys.
    """

    angles: NDArray[np.float64] = field(compare=False)
    key: tuple[int, ...] = ()

    def agrees_with(self, other: Assignment, tolerance_rad: float) -> bool:
        """Whether two agents' views put every agent at the same slot, within
        ``tolerance_rad`` (estimates differ by centimetres between agents, so an exact match of
        candidate indices would call two views of the same formation different).

        A difference equal to the tolerance agrees, whatever its last bit:
        ``|d| <= tolerance_rad + AGREEMENT_SLACK_RAD`` (see ``AGREEMENT_SLACK_RAD``).
        """
        # each difference wrapped to (-pi, pi] as numpy's ``angle(exp(1j d))`` does it,
        # atan2(sin d, cos d) with the C library's functions (the same bits), a few agents'
        # floats at a time without numpy's per-call overhead (the recorder asks at every plan)
        limit = tolerance_rad + AGREEMENT_SLACK_RAD
        for a, b in zip(self.angles.tolist(), other.angles.tolist(), strict=True):
            d = a - b
            if not abs(math.atan2(math.sin(d), math.cos(d))) <= limit:
                return False
        return True

    def points(self, centre: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
        """The slots as world points (n, 3), at the centre's depth."""
        c = np.asarray(centre, dtype=float)
        pts = np.empty((len(self.angles), 3))
        pts[:, 0] = c[0] + radius * np.cos(self.angles)
        pts[:, 1] = c[1] + radius * np.sin(self.angles)
        pts[:, 2] = c[2]
        return pts


def candidates_on_circle(n: int) -> NDArray[np.float64]:
    """``n`` evenly spaced polar angles (rad), starting at 0."""
    return 2.0 * np.pi * np.arange(n) / n

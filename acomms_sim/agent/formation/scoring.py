"""The paper's scoring formation (Section III-C and Algorithm 1), in the reading documented here.

The paper: "each robot calculates its optimal position around the shark by giving a score to
every position at the desired distance around the shark. This score is calculated by summing
the distances from the robot's current position to the optimal position it is checking, and the
smallest distance of all the other robots' position estimates to the tracking circle around the
shark. The lowest scoring position is assumed to be the optimal point." Taken literally (adding a
distance to the others) the lowest score would pull robots *onto* each other, the opposite of
the behaviour the paper shows (robots spread around the circle). The reading implemented here
keeps the two terms and the lowest-score rule but lets the second one reward clearance:

``score_k(c) = |p_k - c| - w * min_{j != k} |c - s_j|``

with ``c`` a candidate on the circle, ``p_k`` robot k's (estimated) position and ``s_j`` the
circle point of robot j: its slot if it was already scored in this round, else the point of the
circle nearest its estimated position. Algorithm 1 loops over every robot inside each robot's
computation, so each robot scores all robots in agent order (a greedy sequence) and steers to
its own result; the whole result is what the agreement metric compares. With ``w = 2`` (default)
the clearance term outweighs the travel term, so an agent between two neighbours drifts to the
middle of its gap (with w = 1 the two gradients cancel along the circle and spacing is neutral).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acomms_sim.agent.formation.base import Assignment, candidates_on_circle


def paper_score(positions: ArrayLike, target: ArrayLike, radius: float, *,
                candidates: int = 72, spacing_weight: float = 2.0) -> Assignment:
    """Score the candidates for every robot in agent order (see the module docstring).

    Parameters
    ----------
    positions : array_like, shape (n, 2) or (n, 3)
        Each robot's position as the computing agent knows it (its own, and its estimates).
    target : array_like, shape (2,) or (3,)
        The target as the computing agent knows it.
    radius : float
        m.
    candidates : int
        Points on the circle.
    spacing_weight : float
        ``w``.

    Returns
    -------
    Assignment
        Each robot's chosen candidate (``key``: candidate indices).
    """
    p = np.ascontiguousarray(np.asarray(positions, dtype=float))
    c0 = np.asarray(target, dtype=float)
    angles, unit = _unit_circle(candidates)
    chosen = np.empty(len(p), dtype=np.int64)
    (_KERNEL[0] if _KERNEL else _kernel())(p, float(c0[0]), float(c0[1]), float(radius), unit,
                                           float(spacing_weight), chosen)
    return Assignment(angles[chosen], tuple(chosen.tolist()))


@functools.lru_cache(maxsize=8)
def _unit_circle(candidates: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The candidates' angles (m,) and their points on the unit circle (m, 2), read-only."""
    angles = candidates_on_circle(candidates)
    unit = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    angles.flags.writeable = unit.flags.writeable = False
    return angles, unit


_KERNEL: list[Any] = []


def _kernel() -> Any:
    """``_score`` compiled, on first use (numba takes a moment to import, which importing
    the formation package should not pay)."""
    if not _KERNEL:
        import numba

        _KERNEL.append(numba.njit(cache=True, nogil=True, error_model="numpy")(_score))
    return _KERNEL[0]


def _score(p: NDArray[np.float64], cx: float, cy: float, radius: float,
           unit: NDArray[np.float64], w: float,
           chosen: NDArray[np.int64]) -> None:  # pragma: no cover (compiled)
    """The module docstring's scoring, compiled whole: the candidates ``c_i = c0 + radius
    unit_i`` on the circle about ``c0 = (cx, cy)``, each robot's circle point ``s_j = c0 +
    radius (cos a_j, sin a_j)`` with ``a_j = atan2`` of its position about ``c0``, then the
    greedy sequence: robot k in agent order takes the candidate of lowest ``|p_k - c| - w
    min_{j != k} |c - s_j|`` (ties: the lowest index), and its slot becomes ``s_k``. The
    arithmetic is numpy's, operation for operation (``linalg.norm`` of a 2-vector is
    ``sqrt(dx*dx + dy*dy)``; ``atan2``, ``cos`` and ``sin`` are the C library's, as numpy's
    are without AVX-512), so the choices are the same bit for bit. ``p`` (n, 2 or more): the
    robots' positions (x and y are read); ``chosen`` (n,) receives the candidate indices."""
    n, m = p.shape[0], unit.shape[0]
    # the candidates' coordinates, and each robot's circle point
    qx, qy = np.empty(m), np.empty(m)
    for i in range(m):
        qx[i] = cx + radius * unit[i, 0]
        qy[i] = cy + radius * unit[i, 1]
    slot_pts = np.empty((n, 2))
    for k in range(n):
        a = math.atan2(p[k, 1] - cy, p[k, 0] - cx)
        slot_pts[k, 0] = cx + radius * math.cos(a)
        slot_pts[k, 1] = cy + radius * math.sin(a)
    # The nearest other slot of a candidate, min_{j != k} |c - s_j|^2: the rows j > k are
    # still the robots' circle points from the start, the rows j < k the slots chosen, fixed
    # from their round on. So it is the smaller of ``after[k]`` (the minimum over j > k, made
    # once, from the last robot back) and ``before`` (over j < k, one row more each round):
    # O(n m) in all instead of O(n^2 m). The same value as the running minimum over j in
    # order, bit for bit: each minimum is a select ``v if v < a else a`` from +inf (Python's
    # and numba's ``min(a, v)``), which never takes a NaN, so each is the least of the
    # non-NaN squares, whatever their order (they are never -0.0: a sum of squares).
    after = np.empty((n, m))
    for i in range(m):
        after[n - 1, i] = math.inf
    for k in range(n - 2, -1, -1):
        sx, sy = slot_pts[k + 1, 0], slot_pts[k + 1, 1]
        for i in range(m):
            ex, ey = qx[i] - sx, qy[i] - sy
            v, a = ex * ex + ey * ey, after[k + 1, i]
            after[k, i] = v if v < a else a
    before, nearest, score = np.empty(m), np.empty(m), np.empty(m)
    for i in range(m):
        before[i] = math.inf
    for k in range(n):
        # the nearest slot's squared distance, then one root: sqrt is monotonic (and
        # correctly rounded), so this is the smallest of the roots, bit for bit
        for i in range(m):
            a, b = after[k, i], before[i]
            nearest[i] = (a if a < b else b) if n > 1 else 0.0
        px, py = p[k, 0], p[k, 1]
        for i in range(m):
            dx, dy = qx[i] - px, qy[i] - py
            score[i] = math.sqrt(dx * dx + dy * dy) - w * math.sqrt(nearest[i])
        best, best_i = math.inf, 0
        for i in range(m):
            sc = score[i]
            if sc < best or i == 0 or (sc != sc and best == best):  # NaN: argmin's
                best, best_i = sc, i
        chosen[k] = best_i
        sx, sy = qx[best_i], qy[best_i]
        for i in range(m):
            ex, ey = qx[i] - sx, qy[i] - sy
            v, b = ex * ex + ey * ey, before[i]
            before[i] = v if v < b else b


def warm_up() -> None:
    """Load the compiled kernel (or compile it, on a machine's first run) outside a timed
    run."""
    paper_score(np.array([[1.0, 0.0], [0.0, 1.0]]), np.zeros(2), 1.0, candidates=4)

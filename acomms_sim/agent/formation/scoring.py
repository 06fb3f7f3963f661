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

import numpy as np
from numpy.typing import ArrayLike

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
    p = np.asarray(positions, dtype=float)[:, :2]
    c0 = np.asarray(target, dtype=float)[:2]
    angles = candidates_on_circle(candidates)
    pts = c0 + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (m, 2)
    rel = p - c0
    own_angle = np.arctan2(rel[:, 1], rel[:, 0])
    circle_pts = c0 + radius * np.stack([np.cos(own_angle), np.sin(own_angle)], axis=1)
    n = len(p)
    chosen = np.empty(n, dtype=int)
    slot_pts = circle_pts.copy()
    for k in range(n):
        travel = np.linalg.norm(pts - p[k], axis=1)
        others = np.delete(slot_pts, k, axis=0)
        if len(others):
            clearance = np.min(np.linalg.norm(pts[:, None, :] - others[None, :, :], axis=2),
                               axis=1)
        else:
            clearance = np.zeros(len(pts))
        score = travel - spacing_weight * clearance
        chosen[k] = int(np.argmin(score))  # ties: the lowest index, so agents agree
        slot_pts[k] = pts[chosen[k]]
    return Assignment(angles[chosen], tuple(int(i) for i in chosen))

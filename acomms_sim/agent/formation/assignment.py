"""Slot assignment: N equally spaced slots, the rotation and matching of least total travel.

Each agent, on its own estimates, places N slots evenly on the circle, tries every rotation
of them on a grid (``rotations`` steps over one slot spacing) and, for each, the optimal matching
of agents to slots (the Hungarian method, ``scipy.optimize.linear_sum_assignment``, Kuhn 1955);
it keeps the rotation whose matching has the least total squared travel. Ties are broken
deterministically (the lowest rotation index; SciPy's matching is deterministic), so agents
with the same information compute the same assignment.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import linear_sum_assignment

from acomms_sim.agent.formation.base import Assignment


def assign_slots(positions: ArrayLike, target: ArrayLike, radius: float, *,
                 rotations: int = 24, candidates: int = 72,
                 spacing_weight: float = 0.0) -> Assignment:
    """Assign every agent to one of N equally spaced slots (see the module docstring).

    Parameters
    ----------
    positions : array_like, shape (n, 2) or (n, 3)
        Each agent's position as the computing agent knows it.
    target : array_like
        The target as the computing agent knows it.
    radius : float
    rotations : int
        Rotation grid steps over one slot spacing (2 pi / n).
    candidates, spacing_weight
        Accepted for a uniform strategy signature; unused.

    Returns
    -------
    Assignment
        ``key``: the rotation index followed by each agent's slot index.
    """
    p = np.asarray(positions, dtype=float)[:, :2]
    c0 = np.asarray(target, dtype=float)[:2]
    n = len(p)
    base = 2.0 * np.pi * np.arange(n) / n
    best: tuple[float, int, np.ndarray] | None = None
    for r in range(rotations):
        ang = base + (2.0 * np.pi / n) * r / rotations
        slots = c0 + radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        cost = np.sum((p[:, None, :] - slots[None, :, :]) ** 2, axis=2)
        rows, cols = linear_sum_assignment(cost)
        total = float(cost[rows, cols].sum())
        if best is None or total < best[0] - 1e-9:
            best = (total, r, cols.copy())
    assert best is not None
    _, r, cols = best
    angles = base[cols] + (2.0 * np.pi / n) * r / rotations
    return Assignment(np.mod(angles, 2.0 * np.pi), (r, *(int(c) for c in cols)))

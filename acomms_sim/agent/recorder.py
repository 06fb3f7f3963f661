"""What a run keeps of its vehicles: sampled states, estimates and the formation log.

Lives here: ``Recorder``, plain lists filled while the run goes and turned into tables at the
end (by ``acomms_sim.runner``): ``state_rows`` (per sample and vehicle: time, id, the 12
states, then the set-point the autopilot tracks, x y z yaw; and the target's row),
``estimate_blocks`` (per sample and observer: the subjects, their estimated positions, the
upper triangle of their position covariances, and their true positions) and
``formation_log`` (per formation update: time, whether every agent that planned agrees).
Not here: the tables, the metrics (``acomms_sim.runner``, ``acomms_sim.analysis``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from acomms_sim.target import TargetPath


class Recorder:
    """The recordings of one run's vehicles.

    Parameters
    ----------
    ids : sequence of str
        The vehicles, in agent order.
    target : TargetPath
    agreement_tolerance_rad : float
        Two views of the formation agree when every slot is this close.
    """

    def __init__(self, ids: Sequence[str], target: TargetPath,
                 agreement_tolerance_rad: float) -> None:
        self.ids = list(ids)
        self.target = target
        self.tolerance = agreement_tolerance_rad
        self.state_rows: list[tuple[Any, ...]] = []
        self.estimate_blocks: list[tuple[Any, ...]] = []
        self.formation_log: list[tuple[float, bool]] = []

    def states(self, t: float, x: NDArray[np.float64], ref: NDArray[np.float64]) -> None:
        """One sample of the true states ``x`` (n, 12), the set-points ``ref`` (n, 12) and the
        target."""
        for i, a in enumerate(self.ids):  # the state, then the set-point (x y z yaw)
            self.state_rows.append((t, a, *x[i].tolist(), *ref[i, [0, 1, 2, 5]].tolist()))
        tpos, tvel = self.target.state(t)
        speed = float(math.hypot(tvel[0], tvel[1]))
        yaw = math.atan2(tvel[1], tvel[0]) if speed > 0 else 0.0
        self.state_rows.append((t, "target", *tpos.tolist(), 0.0, 0.0, yaw, speed, 0.0,
                                float(tvel[2]), 0.0, 0.0, 0.0, *[math.nan] * 4))

    def estimates(self, t: float, observer: str, subjects: Sequence[str],
                  positions: NDArray[np.float64], cov6: NDArray[np.float64],
                  truths: NDArray[np.float64]) -> None:
        """One observer's estimates at ``t`` (turned into estimates.parquet at the end)."""
        self.estimate_blocks.append((t, observer, subjects, positions, cov6, truths))

    def plans(self, t: float, views: Sequence[Any]) -> None:
        """The formation views (``Assignment``) the agents computed at ``t``, in agent order:
        whether they all agree with the first."""
        self.formation_log.append((t, all(v.agrees_with(views[0], self.tolerance)
                                          for v in views)))

"""The formation and estimation figures of metrics.json, as pure functions of recorded data.

Lives here: ``formation_metrics`` (from the states table and the formation log) and
``estimation_metrics`` (from the estimates table), with the definitions of CONTRACT.md:

- radial error = ``| distance(agent, target) - radius |``, over agents and the samples after the
  first 60 s (``settle_s``); its mean and 95th percentile;
- spacing error = at each sample, the mean over the gaps between angularly consecutive agents
  (about the target) of ``| gap - 360/N |`` in degrees; its mean after ``settle_s``;
- coverage: at each sample, the largest angular gap between neighbouring agents about the
  target, against the ideal ``360/N``: ``gap_error_deg_mean`` is the mean of
  ``largest gap - 360/N`` after ``settle_s`` (0 for an even ring; two of four agents on one
  slot leave a 180 degree gap, an error of 90). Coverage is lost while that error exceeds
  ``gap_tolerance_deg`` (45 by default) for 10 s or more in a row; ``coverage_lost_time_s`` is
  the total length of such stretches. The paper's score spreads the agents over the circle
  to cover the target from every side: a ring whose agents bunch up has every agent on the
  circle (no radial error) and still leaves a side of the target unwatched;
- ``lost``: some agent's radial error exceeds ``0.5 radius`` for 10 s or more in a row, or
  coverage is lost (both after ``settle_s``); ``lost_time_s`` the total length of the samples
  lost either way (the union over agents and over the two criteria);
- ``min_separation_m`` (agent-agent) and ``min_target_distance_m`` (agent-target) over the run;
- a collision is two bodies (two agents, or an agent and the target) closer than
  ``collision_distance``, counted once per approach (a new one only after they part again);
- ``agreement_fraction``: share of formation updates at which every agent's computed
  assignment is the same;
- ``position_rmse_m``: root mean square of the estimation error over observers, subjects and
  samples; ``nees_mean``: mean normalised estimation error squared of the position (3 for a
  consistent filter).

Both are also accumulators (``FormationAccumulator``, ``EstimationAccumulator``) fed a stretch of
samples at a time while a run streams its tables to disk (``trace.tables``); the functions feed
them a whole table at once.

Not here: the comms figures (streamed by ``trace.sinks.CommsCounter``) or plots.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray


def _tracks(states: pd.DataFrame, agents: Sequence[str]) -> tuple[
        NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Times (k,), agent positions (k, n, 3) and target positions (k, 3) on a common grid."""
    t = np.sort(states.loc[states["id"] == "target", "t"].to_numpy())
    target = states[states["id"] == "target"].sort_values("t")[["x", "y", "z"]].to_numpy()
    pos = np.stack([states[states["id"] == a].sort_values("t")[["x", "y", "z"]].to_numpy()
                    for a in agents], axis=1)
    return t, pos, target


def runs_of_true(t: NDArray[np.float64], mask: NDArray[np.bool_], min_len: float = 0.0
                 ) -> list[tuple[int, int]]:
    """The runs of True in ``mask`` as index pairs ``(first, last)`` (inclusive), those lasting
    ``min_len`` s or more on the time axis ``t``."""
    out = []
    i, k = 0, len(mask)
    while i < k:
        if not mask[i]:
            i += 1
            continue
        j = i
        while j + 1 < k and mask[j + 1]:
            j += 1
        if t[j] - t[i] >= min_len - 1e-9:
            out.append((i, j))
        i = j + 1
    return out


def _runs_at_least(mask: NDArray[np.bool_], t: NDArray[np.float64], min_len: float
                   ) -> NDArray[np.bool_]:
    """The samples of ``mask`` that belong to a run of True lasting at least ``min_len`` s."""
    out = np.zeros_like(mask)
    for i, j in runs_of_true(t, mask, min_len):
        out[i:j + 1] = True
    return out


ADD_SAMPLES = 256
"""Samples ``FormationAccumulator.add`` works on at once (for 24 agents: 276 pairs, so some
5 MB of separations at a time)."""


class FormationAccumulator:
    """The ``formation`` section of metrics.json, fed a stretch of samples at a time, so that a
    run need not hold its states (see the module docstring for the definitions).

    What it keeps grows by ``(n + 3) x 8`` bytes a sample (the time, each agent's radial error,
    the spacing and largest-gap errors: the exact 95th percentile and the runs of a lost
    formation need them all), about 8 MB for 24 agents over an hour at 10 Hz; minima and
    collision counts are running values. Fed the whole run at once or in pieces, it gives the
    same figures to the last bit (every figure is computed per sample, then reduced once over
    the concatenated samples).

    Parameters
    ----------
    n_agents : int
    radius : float
        m, the tracking circle.
    collision_distance, settle_s, lost_fraction, lost_after_s, gap_tolerance_deg : float
        As in :func:`formation_metrics`.
    """

    def __init__(self, n_agents: int, radius: float, *, collision_distance: float = 1.0,
                 settle_s: float = 60.0, lost_fraction: float = 0.5, lost_after_s: float = 10.0,
                 gap_tolerance_deg: float = 45.0) -> None:
        self.n = n = int(n_agents)
        self.radius = float(radius)
        self.collision_distance = float(collision_distance)
        self.settle_s, self.lost_fraction = float(settle_s), float(lost_fraction)
        self.lost_after_s, self.gap_tolerance_deg = float(lost_after_s), float(gap_tolerance_deg)
        self._t: list[NDArray[np.float64]] = []
        self._radial: list[NDArray[np.float64]] = []
        self._spacing: list[NDArray[np.float64]] = []
        self._gap_error: list[NDArray[np.float64]] = []
        self._pairs = np.triu_indices(n, 1)
        self._min_sep = math.inf
        self._min_dist = math.inf
        self._close: NDArray[np.bool_] | None = None  # at the last sample: pairs, then target
        self._collisions = 0
        self._updates = 0
        self._agreed = 0

    @property
    def samples(self) -> int:
        """Samples fed so far."""
        return sum(len(t) for t in self._t)

    def add(self, t: NDArray[np.float64], pos: NDArray[np.float64],
            target: NDArray[np.float64]) -> None:
        """Samples at times ``t`` (k,), in order: agent positions ``pos`` (k, n, 3) and the
        target's ``target`` (k, 3).

        Taken :data:`ADD_SAMPLES` samples at a time (the same figures, as for any pieces):
        the pairs' separations of a row group's 2,621 samples of 24 agents at once were
        three (k, 276, 3) arrays, 52 MB, the run's largest passing allocation."""
        for k in range(0, len(t), ADD_SAMPLES):
            self._add(t[k:k + ADD_SAMPLES], pos[k:k + ADD_SAMPLES], target[k:k + ADD_SAMPLES])

    def _add(self, t: NDArray[np.float64], pos: NDArray[np.float64],
             target: NDArray[np.float64]) -> None:
        if len(t) == 0:
            return
        n = self.n
        rel = pos - target[:, None, :]
        dist = np.linalg.norm(rel, axis=2)  # (k, n)
        self._t.append(np.asarray(t, dtype=float))
        self._radial.append(np.abs(dist - self.radius))
        if n > 1:
            angles = np.degrees(np.arctan2(rel[..., 1], rel[..., 0]))
            a = np.sort(np.mod(angles, 360.0), axis=1)
            gaps = np.diff(np.concatenate([a, a[:, :1] + 360.0], axis=1), axis=1)
            self._spacing.append(np.mean(np.abs(gaps - 360.0 / n), axis=1))
            self._gap_error.append(gaps.max(axis=1) - 360.0 / n)
        else:
            self._spacing.append(np.full(len(t), np.nan))
            self._gap_error.append(np.zeros(len(t)))
        i, j = self._pairs
        sep = np.linalg.norm(pos[:, i] - pos[:, j], axis=2)  # (k, pairs)
        if sep.size:
            self._min_sep = min(self._min_sep, float(sep.min()))
        self._min_dist = min(self._min_dist, float(dist.min()))
        close = np.concatenate([sep, dist], axis=1) < self.collision_distance
        # an approach: close now and not at the sample before (or close at the first sample)
        before = (np.zeros((1, close.shape[1]), dtype=bool) if self._close is None
                  else self._close[None, :])
        self._collisions += int(np.count_nonzero(close & ~np.concatenate([before, close[:-1]])))
        self._close = close[-1].copy()

    def formation(self, t: float, agreed: bool) -> None:
        """One formation update: whether every agent computed the same assignment."""
        self._updates += 1
        self._agreed += bool(agreed)

    def result(self) -> dict[str, Any] | None:
        """The ``formation`` section (None before any sample)."""
        if not self._t:
            return None
        n = self.n
        t = np.concatenate(self._t)
        radial = np.concatenate(self._radial)
        spacing = np.concatenate(self._spacing)
        gap_error = np.concatenate(self._gap_error)
        late = t >= self.settle_s
        r_late = radial[late]
        far = radial > self.lost_fraction * self.radius
        lost_mask = np.zeros(len(t), dtype=bool)
        for i in range(n):
            lost_mask |= _runs_at_least(far[:, i] & late, t, self.lost_after_s)
        coverage_lost = _runs_at_least((gap_error > self.gap_tolerance_deg) & late, t,
                                       self.lost_after_s)
        lost_mask |= coverage_lost
        step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        return {
            "radial_error_mean_m": float(r_late.mean()) if r_late.size else None,
            "radial_error_p95_m": float(np.percentile(r_late, 95)) if r_late.size else None,
            "spacing_error_mean_deg": (float(np.nanmean(spacing[late]))
                                       if n > 1 and late.any() else None),
            "gap_error_deg_mean": (float(gap_error[late].mean())
                                   if n > 1 and late.any() else None),
            "lost": bool(lost_mask.any()),
            "lost_time_s": float(np.count_nonzero(lost_mask) * step),
            "coverage_lost_time_s": float(np.count_nonzero(coverage_lost) * step),
            "min_separation_m": self._min_sep if n > 1 else None,
            "min_target_distance_m": self._min_dist,
            "collisions": self._collisions,
            # the share of True in a list of booleans, as numpy's mean of it gives
            "agreement_fraction": self._agreed / self._updates if self._updates else None,
        }


def formation_metrics(states: pd.DataFrame, agents: Sequence[str], radius: float,
                      formation_log: Sequence[tuple[float, bool]], *,
                      collision_distance: float = 1.0, settle_s: float = 60.0,
                      lost_fraction: float = 0.5, lost_after_s: float = 10.0,
                      gap_tolerance_deg: float = 45.0) -> dict[str, Any]:
    """The ``formation`` section of metrics.json (see the module docstring) from a whole
    states table (:class:`FormationAccumulator` fed it at once)."""
    acc = FormationAccumulator(len(agents), radius, collision_distance=collision_distance,
                               settle_s=settle_s, lost_fraction=lost_fraction,
                               lost_after_s=lost_after_s, gap_tolerance_deg=gap_tolerance_deg)
    acc.add(*_tracks(states, agents))
    for t, ok in formation_log:
        acc.formation(t, ok)
    result = acc.result()
    assert result is not None, "a states table without samples"
    return result


class EstimationAccumulator:
    """The ``estimation`` section of metrics.json, fed the estimate rows a stretch at a time:
    running sums of the squared error and of the NEES, each stretch summed exactly
    (``math.fsum``), so memory does not grow with the run.

    A figure may differ from numpy's mean over the whole column in the last digit: numpy sums
    pairwise (an error growing with log2 of the rows), this sum is correctly rounded per
    stretch and the stretches' sums are summed exactly too.
    """

    def __init__(self) -> None:
        self.rows = 0
        self._err2: list[float] = []
        self._nees: list[float] = []
        self._nees_rows = 0

    def add(self, err_m: NDArray[np.float64], nees: NDArray[np.float64]) -> None:
        """Rows of estimates.parquet: the error's norm (m) and the NEES of each."""
        self.rows += len(err_m)
        self._err2.append(math.fsum((err_m**2).tolist()))
        ok = nees[~np.isnan(nees)]  # as pandas' mean, which skips NaN
        self._nees_rows += len(ok)
        self._nees.append(math.fsum(ok.tolist()))

    def result(self) -> dict[str, Any]:
        """The ``estimation`` section."""
        if not self.rows:
            return {"position_rmse_m": None, "nees_mean": None}
        return {"position_rmse_m": math.sqrt(math.fsum(self._err2) / self.rows),
                "nees_mean": (math.fsum(self._nees) / self._nees_rows if self._nees_rows
                              else math.nan)}


def estimation_metrics(estimates: pd.DataFrame) -> dict[str, Any]:
    """The ``estimation`` section of metrics.json: position RMSE and mean NEES (an
    :class:`EstimationAccumulator` fed the whole table)."""
    acc = EstimationAccumulator()
    if not estimates.empty:
        acc.add(estimates["err_m"].to_numpy(), estimates["nees"].to_numpy())
    return acc.result()

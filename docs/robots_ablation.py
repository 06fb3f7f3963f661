"""Why agreement falls above six robots: ``paper-robots`` with one change at a time.

Run: ``python docs/robots_ablation.py --count 8 [--seeds 2] [--duration S] [--set KEY=VALUE]...``

Prints one markdown row: the agreement (mean and range over the seeds), the spacing error
(deg, mean over the seeds), the number of formation updates at which the views disagree (in
brackets: at which two views differ by the tolerance or more, counting a difference equal to
it within round-off), the size of the disagreement (median and range, deg: the largest slot
difference between auv1's view and the first view that differs from it by more than the
tolerance; the fleet's ``all()`` stops there) and, per agent in the greedy scoring order (auv1
first), how often its slot is the one that differs most. The views are compared by
``Assignment.agrees_with`` (the fleet's agreement metric), which this script wraps to record
the differences it tests.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

import acomms_sim
from acomms_sim.agent.formation.base import AGREEMENT_SLACK_RAD, Assignment


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=8)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--set", dest="sets", action="append", default=[])
    args = ap.parse_args()
    calls: list[tuple[Assignment, np.ndarray]] = []
    orig = Assignment.agrees_with

    def recording(self: Assignment, other: Assignment, tolerance_rad: float) -> bool:
        d = np.abs(np.angle(np.exp(1j * (self.angles - other.angles))))
        calls.append((other, np.degrees(d)))  # other: this update's first view
        return orig(self, other, tolerance_rad)

    Assignment.agrees_with = recording  # type: ignore[method-assign]
    agree, spacing, worst, who = [], [], [], []
    at_tol = 0  # updates with a slot difference of the tolerance or more, without round-off
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for seed in range(1, args.seeds + 1):
            s = acomms_sim.load_scenario("paper-robots", [f"agents.count={args.count}",
                                                          *args.sets],
                                         seed=seed, duration=args.duration)
            tol = s.formation.agreement_tolerance_deg
            calls.clear()
            res = acomms_sim.run(s)
            agree.append(res.metrics["formation"]["agreement_fraction"])
            sp = res.metrics["formation"]["spacing_error_mean_deg"]  # None before it settles
            spacing.append(np.nan if sp is None else sp)
            updates: dict[int, np.ndarray] = {}  # per update: the largest slot differences
            for other, d in calls:
                u = updates.setdefault(id(other), np.zeros(args.count))
                np.maximum(u, d, out=u)
            for u in updates.values():
                at_tol += int(u.max() >= tol - 1e-6)
                if u.max() > tol + np.degrees(AGREEMENT_SLACK_RAD):  # as agrees_with
                    worst.append(u.max())
                    who.append(int(u.argmax()))
    worst_a, who_a = np.array(worst), np.array(who)
    sets = " ".join(args.sets) or "default"
    hist = np.bincount(who_a, minlength=args.count) if len(who_a) else np.zeros(args.count)
    print(f"| {args.count} | {sets} | {np.mean(agree):.3f} ({min(agree):.2f}-{max(agree):.2f})"
          f" | {np.mean(spacing):.2f} | {len(worst_a)} ({at_tol}) | "
          + (f"{np.median(worst_a):.0f} ({worst_a.min():.0f}-{worst_a.max():.0f})"
             if len(worst_a) else "-")
          + " | " + " ".join(str(int(h)) for h in hist) + " |")


if __name__ == "__main__":
    main()

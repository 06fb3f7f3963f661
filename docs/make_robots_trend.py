"""The paper's "some stability is lost ... when the number of robots exceeds six", measured.

Run: ``python docs/make_robots_trend.py [--counts 3 4 5 6 7 8] [--seeds 3] [--duration S]
[--jobs N] [-o docs/figures/robots-trend.png]``

It runs the bundled ``paper-robots`` scenario (Fig. 4's path over an ideal channel) for each
number of agents and seed, prints one markdown row per count (means over the seeds) and draws
the trend. Besides metrics.json's figures it measures the formation's *rotation*: the mean
absolute rate (deg/s) at which the agents' angles about the target change, in the frame that
turns with the target's heading, after 60 s; an ideal formation that holds its slots has 0.
``--jobs N`` runs N of the (count, seed) runs at a time in separate processes (default 1);
each run is independent, so the table is the same for any N.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

import acomms_sim

COLUMNS = [("formation.spacing_error_mean_deg", "spacing error (deg)"),
           ("formation.gap_error_deg_mean", "largest-gap error (deg)"),
           ("formation.radial_error_p95_m", "radial error p95 (m)"),
           ("rotation_deg_s", "rotation (deg/s)"),
           ("formation.agreement_fraction", "agreement"),
           ("formation.collisions", "close approaches (< 1 m)"),
           ("formation.min_separation_m", "min separation (m)")]


def rotation_deg_s(states, agents, settle_s: float = 60.0) -> float:
    """Mean |d(angle about the target, in the target's heading frame)/dt| over agents."""
    tgt = states[states.id == "target"].sort_values("t")
    t = tgt.t.to_numpy()
    late = t >= settle_s
    rates = []
    for a in agents:
        p = states[states.id == a].sort_values("t")
        ang = np.unwrap(np.arctan2(p.y.to_numpy() - tgt.y.to_numpy(),
                                   p.x.to_numpy() - tgt.x.to_numpy()) - tgt.yaw.to_numpy())
        rates.append(np.abs(np.diff(ang[late])) / np.diff(t[late]))
    return float(np.degrees(np.mean(np.concatenate(rates))))


def run(count: int, seed: int, duration: float | None) -> dict[str, float]:
    warnings.simplefilter("ignore")
    s = acomms_sim.load_scenario("paper-robots", [f"agents.count={count}"], seed=seed,
                                 duration=duration)
    res = acomms_sim.run(s)
    f = res.metrics["formation"]
    row = {f"formation.{k}": float(v) for k, v in f.items() if v is not None}
    row["rotation_deg_s"] = rotation_deg_s(res.states(), [f"auv{k + 1}" for k in range(count)])
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[3, 4, 5, 6, 7, 8])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("-o", "--out", type=Path,
                    default=Path(__file__).parent / "figures" / "robots-trend.png")
    args = ap.parse_args()
    table: dict[int, dict[str, list[float]]] = {}
    pairs = [(count, seed) for count in args.counts for seed in range(1, args.seeds + 1)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if args.jobs > 1:
            from concurrent.futures import ProcessPoolExecutor

            big_first = sorted(pairs, key=lambda p: -p[0])  # the longest runs start first
            with ProcessPoolExecutor(args.jobs) as pool:
                done = dict(zip(big_first, pool.map(run, *zip(*big_first, strict=True),
                                                    [args.duration] * len(pairs)), strict=True))
            rows = [done[p] for p in pairs]
        else:
            rows = [run(count, seed, args.duration) for count, seed in pairs]
    for (count, _), row in zip(pairs, rows, strict=True):
        for k, v in row.items():
            table.setdefault(count, {}).setdefault(k, []).append(v)
    print("| robots | " + " | ".join(label for _, label in COLUMNS) + " |")
    print("| --- |" + " --- |" * len(COLUMNS))
    for count, cols in table.items():
        cells = []
        for key, _ in COLUMNS:
            v = np.array(cols.get(key, [np.nan]))
            cells.append(f"{v.mean():.2f} ({v.min():.2f}-{v.max():.2f})")
        print(f"| {count} | " + " | ".join(cells) + " |")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True)
    counts = list(table)
    for ax, (key, label) in zip(axes.flat, [c for c in COLUMNS if c[0] != "formation."
                                            "min_separation_m"], strict=False):
        vals = [np.array(table[c].get(key, [np.nan])) for c in counts]
        for c, v in zip(counts, vals, strict=True):
            ax.plot([c] * len(v), v, "o", color="tab:blue", alpha=0.35, ms=4)
        ax.plot(counts, [v.mean() for v in vals], "-o", color="tab:blue", label="mean")
        ax.set_title(label, fontsize=10)
        ax.axvline(6.5, color="tab:red", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("robots")
        ax.set_xticks(counts)
    fig.suptitle(f"paper-robots: {args.seeds} seed(s) per count (dots), mean (line); dashed: "
                 "the paper's 'exceeds six'", fontsize=11)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(args.out)


if __name__ == "__main__":
    main()

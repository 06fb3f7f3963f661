"""A sweep's speed-up from a second worker, and whether its results stay byte for byte.

Run: ``python benchmarks/bench_sweep.py [--base paper-fig5] [--duration S] [--workers 1 2]
[--repeat 1] [--against DIR]``

Writes a 40-run sweep (by default ``paper-fig5`` as bundled, 400 simulated seconds, its three
agents with the default closed-loop estimator; ``comms.loss`` Bernoulli with ``p`` in 0, 0.1,
0.2, 0.3, ten seeds each) and runs it as a user would, ``python -m acomms_sim sweep FILE --out DIR
--workers N`` in a new process (so each count pays its own interpreter, imports and cluster
start), once per ``--workers`` value and ``--repeat`` times (the counts alternating), each
into a fresh folder with every run's outputs kept. For each it prints the wall time of the
command (median of the repeats) and the summed simulation time of its runs (metrics
``runtime.wall_s``); then the ratio of the first worker count's wall time to each other's
(target, issue 12: at least 1.7 on 2 workers, printed with it) and whether the results are
byte-identical: results.csv without the columns that measure the machine (``runtime.wall_s``,
``runtime.realtime_factor``, ``runtime.receptions_per_s``) or name the folder (``run_dir``),
and every run's ``trace.jsonl``. With ``--against DIR`` (another checkout, e.g. a worktree of
main) each repeat runs the counts with this checkout and then with DIR's acomms_sim, so both
see the same minute's load; the byte-for-byte comparison is then against this checkout's first
count. Speed is a property of the machine: note the load average (printed) with the figures.

``--duration S`` shortens the runs. Until 24 December 2026 the default was 20 s: each run is
then about 0.1 s of simulation and the command is mostly start-up that a second worker cannot
share (the interpreters' and the fork server's imports, about 3 s), so the ratio measures
start-up (1.2-1.3x), not a sweep's work (docs/performance.md, "Sweeps").
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WALL_CLOCK = ("runtime.wall_s", "runtime.realtime_factor", "runtime.receptions_per_s",
              "run_dir")
"""results.csv columns that measure the machine or name the folder, not the run."""


def sweep_file(folder: Path, base: str, duration: float | None) -> Path:
    """The sweep, its runs ``duration`` s long (None: as the base scenario is bundled)."""
    path = folder / "bench-sweep.yaml"
    fixed: dict[str, object] = {"comms.loss.kind": "bernoulli"}
    if duration is not None:
        fixed = {"duration": duration, **fixed}
    path.write_text(json.dumps({
        "version": 1, "name": "bench-sweep", "base": base, "master_seed": 1, "seeds": 10,
        "set": fixed,
        "grid": {"comms.loss.p": [0.0, 0.1, 0.2, 0.3]}}), encoding="utf-8")
    return path


def bundled_duration(base: str) -> float:
    """The base scenario's own duration (s), as the sweep's runs have it without ``--duration``
    (read in a child, so this script imports nothing of acomms_sim)."""
    out = subprocess.run([sys.executable, "-c", "import sys, acomms_sim; print(acomms_sim"
                          ".load_scenario(sys.argv[1]).duration)", base],
                         env=dict(os.environ, PYTHONPATH=str(HERE)), capture_output=True,
                         text=True, check=True)
    return float(out.stdout.strip())


def table_bytes(results_csv: Path) -> bytes:
    """results.csv without the wall-clock columns, as bytes (the other cells untouched)."""
    with open(results_csv, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    keep = [i for i, name in enumerate(rows[0]) if name not in WALL_CLOCK]
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    for r in rows:
        w.writerow([r[i] for i in keep])
    return out.getvalue().encode()


def traces_digest(out: Path) -> str:
    h = hashlib.sha256()
    for trace in sorted((out / "runs").glob("*/trace.jsonl")):
        h.update(trace.parent.name.encode())
        h.update(trace.read_bytes())
    return h.hexdigest()


HERE = Path(__file__).resolve().parents[1]
"""The checkout this script belongs to (its acomms_sim is the one measured)."""


def once(path: Path, out: Path, workers: int, root: Path = HERE) -> dict[str, float]:
    """One ``acomms-sim sweep`` command with the acomms_sim of checkout ``root``, timed from its
    start to its exit."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(root), os.environ.get("PYTHONPATH", "")])}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "acomms_sim", "sweep", str(path), "--out", str(out),
                    "--workers", str(workers)], check=True, env=env,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    with open(out / "results.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    sim = sum(float(r["runtime.wall_s"]) for r in rows if r["runtime.wall_s"])
    return {"wall": wall, "sim": sim, "runs": len(rows),
            "ok": sum(r["status"] == "ok" for r in rows)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="paper-fig5")
    ap.add_argument("--duration", type=float, default=None,
                    help="each run's simulated seconds (default: the base scenario's own)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--against", type=Path, default=None, metavar="DIR",
                    help="another checkout (e.g. a worktree of main): each repeat runs every "
                         "worker count with this checkout, then with DIR's acomms_sim, and "
                         "both are summed up (side by side, the same minute's load)")
    args = ap.parse_args()
    print(f"python {platform.python_version()} on {platform.machine()}, {os.cpu_count()} cores,"
          f" load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    length = (f"{args.duration:g} s" if args.duration is not None else
              f"{bundled_duration(args.base):g} s (as bundled)")
    print(f"sweep: {args.base}, duration {length}, comms.loss.p 0/0.1/0.2/0.3 x 10 seeds = 40 "
          "runs")
    trees = {"this checkout": HERE}
    if args.against is not None:
        trees[f"against {args.against}"] = args.against.resolve()
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        folder = Path(tmp)
        path = sweep_file(folder, args.base, args.duration)
        walls: dict[tuple[str, int], list[float]] = {(t, w): [] for t in trees
                                                     for w in args.workers}
        tables: dict[tuple[str, int], bytes] = {}
        traces: dict[tuple[str, int], str] = {}
        for k in range(args.repeat):
            for i, (t, root) in enumerate(trees.items()):
                for w in args.workers:
                    out = folder / f"t{i}-w{w}-{k}"
                    r = once(path, out, w, root)
                    walls[t, w].append(r["wall"])
                    tables.setdefault((t, w), table_bytes(out / "results.csv"))
                    traces.setdefault((t, w), traces_digest(out))
                    same = (table_bytes(out / "results.csv") == tables[t, w]
                            and traces_digest(out) == traces[t, w])
                    print(("" if len(trees) == 1 else f"{t}: ")
                          + f"workers {w}: wall {r['wall']:.2f} s, runs' own simulation "
                          f"{r['sim']:.2f} s in all, {r['ok']:.0f}/{r['runs']:.0f} ok"
                          + ("" if same else "; DIFFERS from this count's first repeat"))
                    import shutil

                    shutil.rmtree(out)
        first = args.workers[0]
        ref = next(iter(trees))
        med = {key: statistics.median(v) for key, v in walls.items()}
        for t in trees:
            for w in args.workers[1:]:
                same = tables[t, w] == tables[ref, first]
                same_traces = traces[t, w] == traces[ref, first]
                ratio = med[t, first] / med[t, w]
                verdict = (f" (target 1.7: {'met' if ratio >= 1.7 else 'NOT met'})"
                           if (first, w) == (1, 2) else "")
                print(("" if len(trees) == 1 else f"{t}: ")
                      + f"median wall {first} worker(s) {med[t, first]:.2f} s, {w} workers "
                      f"{med[t, w]:.2f} s: ratio {ratio:.2f}x{verdict}"
                      f"; results.csv byte-identical (without {', '.join(WALL_CLOCK)}): "
                      f"{'yes' if same else 'NO'}; every trace.jsonl byte-identical: "
                      f"{'yes' if same_traces else 'NO'}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()

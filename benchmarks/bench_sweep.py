"""A sweep's speed-up from a second worker, and whether its results stay byte for byte.

Run: ``python benchmarks/bench_sweep.py [--base paper-fig5] [--duration 20] [--workers 1 2]
[--repeat 1]``

Writes a 40-run sweep (by default ``paper-fig5`` at 20 simulated seconds, its three agents
with the default closed-loop estimator; ``comms.loss`` Bernoulli with ``p`` in 0, 0.1, 0.2,
0.3, ten seeds each) and runs it as a user would, ``python -m acomms_sim sweep FILE --out DIR
--workers N`` in a new process (so each count pays its own interpreter, imports and cluster
start), once per ``--workers`` value and ``--repeat`` times (the counts alternating), each
into a fresh folder with every run's outputs kept. For each it prints the wall time of the
command (median of the repeats) and the summed simulation time of its runs (metrics
``runtime.wall_s``); then the ratio of the first worker count's wall time to each other's
(target, issue 12: at least 1.7 on 2 workers) and whether the results are byte-identical:
results.csv without the columns that measure the machine (``runtime.wall_s``,
``runtime.realtime_factor``, ``runtime.receptions_per_s``) or name the folder (``run_dir``),
and every run's ``trace.jsonl``. Speed is a property of the machine: note the load average
(printed) with the figures.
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


def sweep_file(folder: Path, base: str, duration: float) -> Path:
    path = folder / "bench-sweep.yaml"
    path.write_text(json.dumps({
        "version": 1, "name": "bench-sweep", "base": base, "master_seed": 1, "seeds": 10,
        "set": {"duration": duration, "comms.loss.kind": "bernoulli"},
        "grid": {"comms.loss.p": [0.0, 0.1, 0.2, 0.3]}}), encoding="utf-8")
    return path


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


def once(path: Path, out: Path, workers: int) -> dict[str, float]:
    """One ``acomms-sim sweep`` command, timed from its start to its exit."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")])}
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
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    print(f"python {platform.python_version()} on {platform.machine()}, {os.cpu_count()} cores,"
          f" load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"sweep: {args.base}, duration {args.duration:g} s, comms.loss.p 0/0.1/0.2/0.3 x 10 "
          "seeds = 40 runs")
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        folder = Path(tmp)
        path = sweep_file(folder, args.base, args.duration)
        walls: dict[int, list[float]] = {w: [] for w in args.workers}
        tables: dict[int, bytes] = {}
        traces: dict[int, str] = {}
        for k in range(args.repeat):
            for w in args.workers:
                out = folder / f"w{w}-{k}"
                r = once(path, out, w)
                walls[w].append(r["wall"])
                tables.setdefault(w, table_bytes(out / "results.csv"))
                traces.setdefault(w, traces_digest(out))
                same = (table_bytes(out / "results.csv") == tables[w]
                        and traces_digest(out) == traces[w])
                print(f"workers {w}: wall {r['wall']:.2f} s, runs' own simulation "
                      f"{r['sim']:.2f} s in all, {r['ok']:.0f}/{r['runs']:.0f} ok"
                      + ("" if same else "; DIFFERS from this count's first repeat"))
                if w != args.workers[-1] or k != args.repeat - 1:
                    import shutil

                    shutil.rmtree(out)
        first = args.workers[0]
        med = {w: statistics.median(v) for w, v in walls.items()}
        for w in args.workers[1:]:
            same = tables[w] == tables[first]
            same_traces = traces[w] == traces[first]
            print(f"median wall {first} worker(s) {med[first]:.2f} s, {w} workers {med[w]:.2f} s:"
                  f" ratio {med[first] / med[w]:.2f}x"
                  f"; results.csv byte-identical (without {', '.join(WALL_CLOCK)}): "
                  f"{'yes' if same else 'NO'}; every trace.jsonl byte-identical: "
                  f"{'yes' if same_traces else 'NO'}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()

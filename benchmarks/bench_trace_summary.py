"""Benchmark: ``acomms-sim trace summary`` of a 1,000,000-record trace (target: 5 s, 500 MB).

Writes a synthetic trace (:func:`acomms_sim.trace.synth.write_synthetic_trace`: six agents,
collisions, half-duplex, random loss and dropouts), then measures, each in a fresh process so
that nothing is cached or already imported:

- ``summary(path)`` from Python: wall time of the call, peak resident memory of the process;
- ``python -m acomms_sim trace summary --json path``: wall time from start to exit (imports
  included) and peak resident memory (``wait4``).

Usage::

    python benchmarks/bench_trace_summary.py [--records 1000000] [--repeat 3] [--trace FILE]

The figures are recorded in docs/performance.md ("Trace summary").
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

API = """
import sys, time
t0 = time.perf_counter()
from acomms_sim.trace import summary
t1 = time.perf_counter()
s = summary(sys.argv[1])
t2 = time.perf_counter()
# VmHWM (peak resident memory) belongs to this program's address space; ru_maxrss would
# include the parent's memory at fork time.
hwm = [ln for ln in open("/proc/self/status") if ln.startswith("VmHWM")][0].split()[1]
print(f"{t1 - t0:.3f} {t2 - t1:.3f} {int(hwm) / 1024:.1f} {s['totals']['receptions']}")
"""

GENERATE = """
import sys
from acomms_sim.trace.synth import write_synthetic_trace
write_synthetic_trace(sys.argv[1], int(sys.argv[2]))
"""


def run_api(path: Path) -> tuple[float, float, float]:
    out = subprocess.run([sys.executable, "-c", API, str(path)], capture_output=True, text=True,
                         check=True)
    imp, call, rss, _ = out.stdout.split()
    return float(imp), float(call), float(rss)


def run_cli(path: Path) -> tuple[float, float]:
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "acomms_sim", "trace", "summary", "--json",
                             str(path)], stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"the CLI failed with exit code {proc.returncode}")
    return wall, usage.ru_maxrss / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--trace", type=Path, help="use (or create) this trace file")
    args = ap.parse_args()

    tmp = tempfile.TemporaryDirectory()
    path = args.trace or Path(tmp.name) / "trace.jsonl"
    if not path.exists():
        # In another process, so that this one stays small: a child's ru_maxrss (wait4)
        # starts from its parent's resident memory at fork time.
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", GENERATE, str(path), str(args.records)],
                       check=True)
        print(f"wrote {path} in {time.perf_counter() - t0:.1f} s")
    n_lines = sum(1 for _ in open(path, "rb")) - 1
    size_mb = path.stat().st_size / 1e6
    print(f"trace: {n_lines} records, {size_mb:.0f} MB")
    print(f"python {platform.python_version()}, {os.cpu_count()} CPUs, {platform.machine()}")

    api = [run_api(path) for _ in range(args.repeat)]
    cli = [run_cli(path) for _ in range(args.repeat)]
    calls = [a[1] for a in api]
    print(f"summary() call:      median {statistics.median(calls):.2f} s "
          f"(min {min(calls):.2f}, max {max(calls):.2f}); import {api[0][0]:.2f} s; "
          f"peak RSS max {max(a[2] for a in api):.0f} MB")
    walls = [c[0] for c in cli]
    print(f"CLI trace summary:   median {statistics.median(walls):.2f} s "
          f"(min {min(walls):.2f}, max {max(walls):.2f}) from start to exit; "
          f"peak RSS max {max(c[1] for c in cli):.0f} MB")
    ok = max(walls) <= 5.0 and max(c[1] for c in cli) <= 500.0
    print("target (<= 5 s, <= 500 MB):", "met" if ok else "NOT met")
    tmp.cleanup()


if __name__ == "__main__":
    main()

"""Benchmark: peak memory of a 24-agent run as it grows longer (target: <= 500 MB, no growth).

Runs ``acomms-sim run`` on paper-fig4 with ``agents.count`` 24 for 10, 30 and 60 simulated
minutes, every output written (trace.jsonl, states.parquet, estimates.parquet, metrics.json,
scenario.resolved.yaml; no plots unless ``--plots``), each in a fresh process, and prints the
peak resident memory of that process (``ru_maxrss`` from ``wait4``: this script stays small, so
what the child inherits at fork time does not count), its wall time and the files' sizes.

The estimator is ``constant_velocity`` unless ``--set`` says otherwise, as in every figure of
docs/performance.md's "Memory" (chosen when 24 closed-loop agents ran at 0.5x real time).
What a run holds in memory hardly depends on the estimator (the same rows are recorded): with
``--set estimation.motion_model=closed_loop``, the bundled default, the peaks were 427, 433
and 436 MB against 418, 428 and 445 MB, the hour in 78 s (24 December 2026).

The target (issue 12): at most 500 MB for the hour, and no growth with the run's length: the
60-minute peak within 10 % of the 10-minute one.

Before the measured runs, a warm-up: the same run for 5 simulated seconds (with the plots if
``--plots``), its peak printed but not counted, so that numba's cache of compiled kernels is
warm (a run that compiles them peaks some 150 MB higher: docs/performance.md) and the
measured runs are the ones a user makes after the first.

With ``--plots`` the run draws its PNGs too (after the simulation, in the same process: the
peak is the larger of the run's and the drawing's). ``--plot-only`` draws the PNGs of runs
already in ``--keep DIR`` (``acomms-sim plot RUN -o RUN/plots``, each in a fresh process) and
prints that process's peak: the figures' own memory, without the simulation's.

Usage::

    python benchmarks/bench_memory.py [--minutes 10 30 60] [--agents 24] [--plots] [--keep DIR]
                                      [--set KEY=VALUE ...] [--parallel] [--plot-only]

The figures are recorded in docs/performance.md ("Memory").
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def start(scenario: str, agents: int, minutes: float, out: Path, plots: bool,
          overrides: list[str]) -> subprocess.Popen[str]:
    """Start one run in a fresh process."""
    cmd = [sys.executable, "-m", "acomms_sim", "run", scenario, "--out", str(out), "--force",
           "--force-large", "--quiet", "--set", f"agents.count={agents}",
           "--duration", str(minutes * 60.0)]
    for o in overrides:
        cmd += ["--set", o]
    if not plots:
        cmd.append("--no-plots")
    return subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)


def finish(proc: subprocess.Popen[str], out: Path, t0: float) -> dict[str, float]:
    """Wait for a run: its peak RSS (MB), wall time (s) and output sizes (MB)."""
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read() if proc.stderr else ""
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise SystemExit(f"the run failed with exit code {code}:\n{err}")
    metrics = json.loads((out / "metrics.json").read_text())
    sizes = {name: (out / name).stat().st_size / 1e6
             for name in ("trace.jsonl", "states.parquet", "estimates.parquet")}
    return {"rss_mb": usage.ru_maxrss / 1024, "wall_s": wall,
            "rtf": metrics["runtime"]["realtime_factor"], **sizes}


def plot_only(out: Path) -> dict[str, float]:
    """Draw a kept run's PNGs in a fresh process: its peak RSS (MB) and wall time (s)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "acomms_sim", "plot", str(out), "-o",
                             str(out / "plots")], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    err = proc.stderr.read() if proc.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"acomms-sim plot {out} failed:\n{err}")
    return {"rss_mb": usage.ru_maxrss / 1024, "wall_s": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, nargs="+", default=[10, 30, 60])
    ap.add_argument("--agents", type=int, default=24)
    ap.add_argument("--scenario", default="paper-fig4")
    ap.add_argument("--plots", action="store_true", help="also draw the PNGs")
    ap.add_argument("--parallel", action="store_true",
                    help="start the runs together (each one's peak is its own; the wall times "
                         "then say nothing)")
    ap.add_argument("--keep", type=Path, help="write the runs here (default: a temporary folder)")
    ap.add_argument("--plot-only", action="store_true",
                    help="only draw the PNGs of the runs already in --keep (a fresh process "
                         "each), printing the drawing's peak")
    ap.add_argument("--set", dest="overrides", action="append", metavar="KEY=VALUE",
                    help="a scenario override (repeatable; default: "
                         "estimation.motion_model=constant_velocity)")
    args = ap.parse_args()

    overrides = args.overrides or ["estimation.motion_model=constant_velocity"]
    print(f"python {platform.python_version()} on {platform.machine()}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f} at start; {args.scenario}, "
          f"{' '.join(overrides)}")
    tmp = tempfile.TemporaryDirectory()
    base = args.keep or Path(tmp.name)
    if not args.plot_only:  # numba's kernels compiled and cached before anything is measured
        warm = base / "warm-up"
        t0 = time.perf_counter()
        r = finish(start(args.scenario, args.agents, 5.0 / 60.0, warm, args.plots, overrides),
                   warm, t0)
        print(f"warm-up (5 s, not counted): peak RSS {r['rss_mb']:.0f} MB; wall "
              f"{r['wall_s']:.0f} s", flush=True)
    peaks = []
    outs = [base / f"{minutes:g}min" for minutes in args.minutes]
    running: dict[float, tuple[subprocess.Popen[str], float]] = {}
    if args.plot_only:
        if args.keep is None:
            raise SystemExit("--plot-only needs --keep DIR (the runs to draw)")
        for minutes, out in zip(args.minutes, outs, strict=True):
            r = plot_only(out)
            peaks.append(r["rss_mb"])
            print(f"{args.agents} agents, {minutes:4g} min: acomms-sim plot peak RSS "
                  f"{r['rss_mb']:6.0f} MB; wall {r['wall_s']:6.0f} s; load average "
                  f"{os.getloadavg()[0]:.1f}", flush=True)

    def launch(minutes: float, out: Path) -> None:
        running[minutes] = (start(args.scenario, args.agents, minutes, out, args.plots,
                                  overrides), time.perf_counter())

    if args.parallel and not args.plot_only:
        for minutes, out in zip(args.minutes, outs, strict=True):
            launch(minutes, out)
    for minutes, out in zip([] if args.plot_only else args.minutes, outs, strict=False):
        if minutes not in running:  # one after the other
            launch(minutes, out)
        proc, t0 = running[minutes]
        r = finish(proc, out, t0)
        peaks.append(r["rss_mb"])
        print(f"{args.agents} agents, {minutes:4g} min: peak RSS {r['rss_mb']:6.0f} MB; "
              f"wall {r['wall_s']:6.0f} s (x{r['rtf']:.1f}); trace {r['trace.jsonl']:.0f} MB, "
              f"states {r['states.parquet']:.0f} MB, estimates {r['estimates.parquet']:.0f} MB; "
              f"load average {os.getloadavg()[0]:.1f}", flush=True)
    growth = (peaks[-1] - peaks[0]) / peaks[0] if len(peaks) > 1 else 0.0
    within = max(peaks) <= 500.0
    flat = growth <= 0.10
    print(f"peak RSS at most 500 MB: {'met' if within else 'NOT met'} (max {max(peaks):.0f} MB); "
          f"no growth (longest within 10 % of the shortest): {'met' if flat else 'NOT met'} "
          f"({growth:+.1%})")
    tmp.cleanup()


if __name__ == "__main__":
    main()

"""Link-layer speed: receptions resolved per wall-second on aloha-ring (1000 simulated s).

Run: ``python benchmarks/bench_link.py [--repeat 5] [--duration 1000] [--ns3 PYTHON]``

Prints, for the trace written to disk (JsonlSink, as ``acomms-sim run`` does) and without
(the metrics counter only), the receptions resolved, the best and median wall time of the
simulation (building excluded) and receptions per wall-second.

``--ns3 PYTHON`` also runs ns-3's UAN module on the same workload and the same transmit times
(``benchmarks/ns3_aloha_ring.py --phases acomms --trace both``, with ``PYTHON`` the python of
the virtualenv ns-3 is installed in, see benchmarks/README.md), between two rounds of
acomms-sim's runs, and prints the ratio of the medians, acomms-sim over ns-3: without the
trace against ns-3 without tracing, with the trace against ns-3 with ``EnableAsciiAll`` (and
against ns-3 without tracing), in wall time and in CPU time (``time.process_time`` around
the same calls), and of the best wall times (the runs the other jobs disturbed least). On a
shared machine the ratio, measured within one run of this script, moves less with the load
than either figure, and the CPU-time ratio less than the wall-time one.
Issue 12's target: at least 0.5 without the trace and 0.4 with it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import acomms_sim
from acomms_sim.runner import trace_header
from acomms_sim.scenario.build import build_world
from acomms_sim.trace.sinks import CommsCounter, JsonlSink

CASES = ("trace written", "no trace")


def once(scenario: acomms_sim.Scenario, trace_path: Path | None) -> tuple[int, float, float]:
    """One run: receptions, wall time and CPU time of the simulation (building excluded)."""
    world = build_world(scenario)
    counter = CommsCounter(world.nodes, scenario.duration)
    world.hooks.subscribe(counter)
    sink = None
    if trace_path is not None:
        sink = JsonlSink(trace_path, trace_header(scenario))
        world.hooks.subscribe(sink)
    t0, c0 = time.perf_counter(), time.process_time()
    world.run()
    if sink is not None:
        sink.close()
    return counter.receptions, time.perf_counter() - t0, time.process_time() - c0


def acomms_round(s: acomms_sim.Scenario, repeat: int, tmp: str,
                 walls: dict[str, list[float]], cpus: dict[str, list[float]]) -> int:
    """``repeat`` runs of each case, alternating, added to ``walls`` and ``cpus``; the
    receptions."""
    n = 0
    for _ in range(repeat):
        for label in CASES:
            path = Path(tmp) / "trace.jsonl" if label == "trace written" else None
            n, wall, cpu = once(s, path)
            walls[label].append(wall)
            cpus[label].append(cpu)
    return n


def ns3_round(python: str, repeat: int,
              duration: float) -> dict[str, tuple[int, list[float], list[float]]]:
    """ns-3's runs (its own process and virtualenv): case -> (receptions, walls, cpus)."""
    script = Path(__file__).with_name("ns3_aloha_ring.py")
    proc = subprocess.run([python, str(script), "--phases", "acomms", "--trace", "both",
                           "--repeat", str(repeat), "--duration", repr(duration), "--json"],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        raise SystemExit(f"ns-3 run failed ({python} {script})")
    out = {}
    for line in proc.stdout.splitlines():
        if line.startswith("{"):
            row = json.loads(line)
            out[row["case"]] = (row["receptions"], row["walls"], row["cpus"])
        elif line.startswith("ns3 "):
            print(line)
    return out


def summary(label: str, n: int, walls: list[float],
            cpus: list[float]) -> tuple[float, float, float]:
    """Print a case's figures; return receptions per second of median wall and CPU time and
    of the best wall time."""
    best, median, cpu = min(walls), statistics.median(walls), statistics.median(cpus)
    print(f"{label:24s} {n:6d} receptions, {len(walls):2d} runs: wall best {best:.4f} s, "
          f"median {median:.4f} s -> {n / best:,.0f} receptions/s (best), {n / median:,.0f} "
          f"(median); CPU median {cpu:.4f} s -> {n / cpu:,.0f}")
    return n / median, n / cpu, n / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--duration", type=float, default=1000.0)
    ap.add_argument("--ns3", metavar="PYTHON", default=None,
                    help="the python of ns-3's virtualenv: also run ns-3 and print the ratio")
    args = ap.parse_args()
    s = acomms_sim.load_scenario("aloha-ring", duration=args.duration)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"python {platform.python_version()} on {platform.machine()}, "
          f"{platform.processor() or platform.platform()}, {os.cpu_count()} CPUs, "
          f"load average {load:.1f} at start")
    walls: dict[str, list[float]] = {label: [] for label in CASES}
    cpus: dict[str, list[float]] = {label: [] for label in CASES}
    with tempfile.TemporaryDirectory() as tmp:
        n = acomms_round(s, args.repeat, tmp, walls, cpus)
        ns3 = ns3_round(args.ns3, args.repeat, args.duration) if args.ns3 else None
        if ns3 is not None:  # a second round after ns-3's, so that both saw the same load
            acomms_round(s, args.repeat, tmp, walls, cpus)
    rate = {label: summary(f"acomms-sim {label}", n, walls[label], cpus[label])
            for label in CASES}
    if ns3 is None:
        return
    ns3_rate = {case: summary(f"ns-3 {case}", *ns3[case])
                for case in ("no trace", "ascii trace")}
    for i, clock in enumerate(("wall time, medians", "CPU time, medians",
                               "wall time, best runs")):
        untraced, traced = rate["no trace"][i], rate["trace written"][i]
        print(f"ratio acomms-sim / ns-3 ({clock}): no trace "
              f"{untraced / ns3_rate['no trace'][i]:.2f} (target 0.5); trace written "
              f"{traced / ns3_rate['ascii trace'][i]:.2f} against ns-3's ascii trace, "
              f"{traced / ns3_rate['no trace'][i]:.2f} against ns-3 untraced (target 0.4)")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average {load:.1f} at the end")


if __name__ == "__main__":
    main()

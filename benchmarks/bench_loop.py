"""The whole loop's speed (issue 12 item 2): paper-fig6 with either estimator, and 3-24 agents.

Run: ``python benchmarks/bench_loop.py [--repeat 3] [--base DIR] [--agents 3 6 12 24]
[--duration-n 100]``

Each case runs in a fresh interpreter (``PYTHONPATH`` set to the checkout measured), builds the
world, subscribes the trace's JSON-lines sink as ``acomms-sim run`` does, and times
``World.run`` (what metrics.json's ``runtime.realtime_factor`` times): wall time and the
process's CPU time (``time.process_time``), which moves less when other jobs share the cores.
Cases:

- ``paper-fig6`` as bundled (estimator ``closed_loop``, the default) and with
  ``estimation.motion_model=constant_velocity``, 400 s (targets: 500x and 1000x);
- N agents (3, 6, 12, 24) tracking a target cruising at 0.5 m/s (``bench_agents.py``'s
  scenario) for ``--duration-n`` simulated seconds with the default estimator (targets: 100x
  at 12, 30x at 24), and the exponent ``b`` of the least-squares fits ``cpu = a N^b`` and
  ``wall = a N^b``.

From 300 closed-loop filters (18 agents) part of each prediction step runs on a second thread
(``behaviour.paper.PredictAhead``) when the run may use two cores: there the CPU time counts
both threads and exceeds the wall time. ``ACOMMS_SIM_THREADS=1`` in the environment keeps
every run on one thread (the children inherit it).

With ``--base DIR`` (another checkout, e.g. ``git worktree add /tmp/loop-base COMMIT``) every
case runs there too, alternating with this checkout run by run at the same load; each line
names its tree, its estimator model and the load average (``os.getloadavg``) at its start.
Every figure is the median of the repeats (best in brackets).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, tempfile, time
from pathlib import Path
import acomms_sim
from acomms_sim.runner import trace_header
from acomms_sim.scenario.build import build_world
from acomms_sim.trace.sinks import CommsCounter, JsonlSink
spec = json.loads(sys.argv[1])
if spec["bundled"]:
    s = acomms_sim.load_scenario(spec["bundled"], spec["sets"])
else:
    s = acomms_sim.Scenario.model_validate(spec["scenario"])
world = build_world(s)
world.hooks.subscribe(CommsCounter(world.nodes, s.duration))
with tempfile.TemporaryDirectory() as d:
    sink = JsonlSink(Path(d) / "trace.jsonl", trace_header(s))
    world.hooks.subscribe(sink)
    world.tickers.append(sink.tick)
    w0, c0 = time.perf_counter(), time.process_time()
    world.run()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    sink.close()
print(json.dumps({"wall": wall, "cpu": cpu, "duration": s.duration,
                  "model": s.estimation.motion_model}))
"""


def agents_scenario(n: int, duration: float) -> dict:
    """bench_agents.py's scenario: N agents, a target cruising at 0.5 m/s."""
    return {"version": 1, "name": f"bench-{n}", "seed": 1, "duration": duration,
            "agents": {"count": n},
            "target": {"start": [0, 0, -10], "motion": {"kind": "segments", "segments": [
                {"duration": duration / 2, "speed": 0.5, "heading_deg": 0},
                {"duration": duration / 2, "speed": 0.5, "turn_rate_deg_s": 0.5}]}},
            "comms": {"header_bytes": 12, "broadcast_phase": "random"}}


def once(tree: Path, spec: dict) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg", PYTHONWARNINGS="ignore")
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as cwd:
        out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(spec)], env=env,
                             cwd=cwd, capture_output=True, text=True, check=True)
    res: dict = json.loads(out.stdout.strip().splitlines()[-1])
    res["load"] = load
    return res


def line(label: str, tree: str, runs: list[dict]) -> str:
    d = runs[0]["duration"]
    walls = [r["wall"] for r in runs]
    cpus = [r["cpu"] for r in runs]
    loads = [r["load"] for r in runs]
    return (f"{label:<30} [{runs[0]['model']:>17}] {tree:>4}: "
            f"wall x{d / statistics.median(walls):5.0f}"
            f" (best x{d / min(walls):4.0f}), cpu x{d / statistics.median(cpus):5.0f}"
            f" (best x{d / min(cpus):4.0f}); load {min(loads):.1f}-{max(loads):.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--base", type=Path, default=None, help="another checkout to compare")
    ap.add_argument("--agents", type=int, nargs="*", default=[3, 6, 12, 24])
    ap.add_argument("--duration-n", type=float, default=100.0,
                    help="simulated seconds of each N-agent run")
    ap.add_argument("--skip-fig6", action="store_true")
    args = ap.parse_args()
    trees = {"this": HERE} | ({"base": args.base.resolve()} if args.base else {})
    print(f"python {platform.python_version()} on {platform.machine()}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f} at start; trees: "
          + ", ".join(f"{k}={v}" for k, v in trees.items()))
    cases: list[tuple[str, dict]] = []
    if not args.skip_fig6:
        cases.append(("paper-fig6", {"bundled": "paper-fig6", "sets": []}))
        cases.append(("paper-fig6 constant_velocity", {
            "bundled": "paper-fig6", "sets": ["estimation.motion_model=constant_velocity"]}))
    for n in args.agents:
        cases.append((f"{n} agents, {args.duration_n:.0f} s", {
            "bundled": None, "scenario": agents_scenario(n, args.duration_n)}))
    per_n: dict[str, dict[int, dict[str, float]]] = {k: {} for k in trees}
    for label, spec in cases:
        runs: dict[str, list[dict]] = {k: [] for k in trees}
        for _ in range(args.repeat):  # alternate the trees run by run, at the same load
            for name, tree in trees.items():
                runs[name].append(once(tree, spec))
        for name in trees:
            print(line(label, name, runs[name]), flush=True)
            if spec["bundled"] is None:
                n = spec["scenario"]["agents"]["count"]
                per_n[name][n] = {k: statistics.median(r[k] for r in runs[name])
                                  for k in ("cpu", "wall")}
    for name, costs in per_n.items():
        if len(costs) >= 2:
            ns = np.array(sorted(costs), dtype=float)
            for kind in ("cpu", "wall"):  # (cpu: both threads' where the worker runs)
                b, log_a = np.polyfit(np.log(ns), np.log([costs[int(n)][kind] for n in ns]), 1)
                print(f"cost vs N [{'closed_loop':>17}] {name:>4}: {kind} ~ "
                      f"{math.exp(log_a):.3g} s * N^{b:.2f} per {args.duration_n:.0f} "
                      f"simulated s (N = {', '.join(str(int(n)) for n in ns)})")


if __name__ == "__main__":
    main()

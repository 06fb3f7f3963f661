"""Link-layer speed: receptions resolved per wall-second on aloha-ring (1000 simulated s).

Run: ``python benchmarks/bench_link.py [--repeat 5] [--duration 1000]``

Prints, for the trace written to disk (JsonlSink, as ``acomms-sim run`` does) and without
(the metrics counter only), the receptions resolved, the best and median wall time of the
simulation (building excluded) and receptions per wall-second. The reference the project
measures itself against: ns-3's UAN module resolves about 750,000 receptions per wall-second
on this workload on these 2-core machines (benchmarks/ns3_aloha_ring.py); the target for this
layer is at least 100,000 per second with the trace written.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import tempfile
import time
from pathlib import Path

import acomms_sim
from acomms_sim.runner import trace_header
from acomms_sim.scenario.build import build_world
from acomms_sim.trace.sinks import CommsCounter, JsonlSink


def once(scenario: acomms_sim.Scenario, trace_path: Path | None) -> tuple[int, float]:
    world = build_world(scenario)
    counter = CommsCounter(world.nodes, scenario.duration)
    world.hooks.subscribe(counter)
    sink = None
    if trace_path is not None:
        sink = JsonlSink(trace_path, trace_header(scenario))
        world.hooks.subscribe(sink)
    t0 = time.perf_counter()
    world.run()
    if sink is not None:
        sink.close()
    return counter.receptions, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--duration", type=float, default=1000.0)
    args = ap.parse_args()
    s = acomms_sim.load_scenario("aloha-ring", duration=args.duration)
    print(f"python {platform.python_version()} on {platform.machine()}, "
          f"{platform.processor() or platform.platform()}")
    with tempfile.TemporaryDirectory() as tmp:
        for label, path in (("trace written", Path(tmp) / "trace.jsonl"),
                            ("no trace", None)):
            walls = []
            for _ in range(args.repeat):
                n, wall = once(s, path)
                walls.append(wall)
            best, median = min(walls), statistics.median(walls)
            print(f"{label:14s} receptions {n:7d}  wall best {best:.3f} s  median {median:.3f} s"
                  f"  -> {n / best:,.0f} receptions/s (best), {n / median:,.0f} (median)")


if __name__ == "__main__":
    main()

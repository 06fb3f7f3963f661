"""The whole loop's speed: dynamics, control, EKF banks, formation and the link layer.

Run: ``python benchmarks/bench_agents.py [--repeat 3] [--motion-model MODEL] [--agents 3 6]
[--profile]``

Runs N agents (3 and 6) tracking a target cruising at 0.5 m/s for 400 simulated seconds at the
paper's rates (control 20 Hz, estimator step 0.05 s, formation 1 Hz, broadcasts 1 Hz, states
sampled at 10 Hz) and prints the real-time factor (simulated seconds per wall second, building
and writing excluded), best and median of the repeats, with the CPU time of the process for
the same span (less sensitive to other load on the machine), and the load average. Each line
names the estimator's motion model it ran (``--motion-model``: ``constant_velocity``,
``closed_loop``, or ``both``, the default, one after the other). Targets (issue 4, with
constant velocity): at least 200x for 3 agents and 50x for 6. With --profile, the top entries
of a cProfile of one 3-agent run of the first model.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import statistics
import time

import acomms_sim
from acomms_sim.scenario.build import build_world
from acomms_sim.trace.sinks import CommsCounter

MODELS = ("constant_velocity", "closed_loop")


def scenario(n: int, motion_model: str = "constant_velocity") -> acomms_sim.Scenario:
    return acomms_sim.Scenario.model_validate({
        "version": 1, "name": f"bench-{n}", "seed": 1, "duration": 400.0,
        "agents": {"count": n}, "estimation": {"motion_model": motion_model},
        "target": {"start": [0, 0, -10], "motion": {"kind": "segments", "segments": [
            {"duration": 200, "speed": 0.5, "heading_deg": 0},
            {"duration": 200, "speed": 0.5, "turn_rate_deg_s": 0.5}]}},
        "comms": {"header_bytes": 12, "broadcast_phase": "random"}})


def once(s: acomms_sim.Scenario) -> tuple[float, float]:
    world = build_world(s)
    world.hooks.subscribe(CommsCounter(world.nodes, s.duration))
    w0, c0 = time.perf_counter(), time.process_time()
    world.run()
    return time.perf_counter() - w0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--motion-model", choices=[*MODELS, "both"], default="both",
                    help="the estimator's motion model (default: both, one after the other)")
    ap.add_argument("--agents", type=int, nargs="+", default=[3, 6])
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    models = MODELS if args.motion_model == "both" else (args.motion_model,)
    print(f"python {platform.python_version()} on {platform.machine()}, "
          f"load average {os.getloadavg()[0]:.1f} at start")
    for model in models:
        for n in args.agents:
            s = scenario(n, model)
            walls, cpus = zip(*(once(s) for _ in range(args.repeat)), strict=True)
            print(f"{model:17s} {n} agents, {s.duration:.0f} s: wall best {min(walls):.2f} s "
                  f"(x{s.duration / min(walls):.0f}), median {statistics.median(walls):.2f} s "
                  f"(x{s.duration / statistics.median(walls):.0f}); cpu best {min(cpus):.2f} s "
                  f"(x{s.duration / min(cpus):.0f}); load {os.getloadavg()[0]:.1f}")
    if args.profile:
        world = build_world(scenario(3, models[0]))
        prof = cProfile.Profile()
        prof.runcall(world.run)
        pstats.Stats(prof).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()

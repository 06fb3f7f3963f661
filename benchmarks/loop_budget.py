"""Where a whole run's time goes, piece by piece, inside the run (issue 12, item 2).

Run: ``python benchmarks/loop_budget.py [SCENARIO] [--set KEY=VALUE ...]`` (default
paper-fig6 as bundled, 400 s; e.g. ``--set estimation.motion_model=constant_velocity``).

Runs the scenario as ``acomms-sim run --no-plots`` does (``acomms_sim.run`` into a temporary
folder: trace.jsonl, states.parquet and estimates.parquet written), wraps the loop's pieces in
``time.perf_counter`` and prints, for each piece, its total, its share per control period and
per call (each without the other pieces it calls: the EKF updates are not in the receptions
that deliver them), and what is left (SimPy, the fleet's clock, the link layer's other
processes, and the wrapping itself, about 0.3 us a call). A microbenchmark times a piece on its
own, with its data in cache; inside a run the same piece costs more (two to three times for a
record at three agents, docs/performance.md, "the loop, sixth pass"), and this is what shows
it. The total runs slower than unwrapped (``bench_loop.py``) by the wrapping.
"""

from __future__ import annotations

import argparse
import collections
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import acomms_sim
from acomms_sim.agent import fleet, navigation, planner, plant, recorder
from acomms_sim.agent.behaviour import paper
from acomms_sim.link import channel

PIECES: list[tuple[Any, str, str]] = [
    (paper.ClosedLoopPredictor, "predict", "closed-loop prediction"),
    (fleet.Fleet, "_record", "record (states, estimates, sink)"),
    (plant.Plant, "track_and_advance", "references and plant step"),
    (plant.Plant, "step", "plant step"),
    (paper.PaperAgent, "plan", "formation update (plan)"),
    (fleet.Fleet, "_ping", "pinger fixes"),
    (planner.Planner, "update_at", "planner references"),
    (navigation.NavigationError, "step", "navigation error"),
    (recorder.Recorder, "plans", "formation agreement"),
    (channel.Channel, "transmit", "channel: transmit"),
    (channel.Channel, "_on_last_bit", "channel: receptions resolved"),
    (paper.PaperAgent, "on_message", "EKF updates (on_message)"),
]


def wrap(cls: Any, name: str, label: str, total: collections.Counter[str],
         calls: collections.Counter[str], inner: list[float]) -> None:
    """Time ``cls.name`` into ``total[label]``, less the wrapped pieces it calls (``inner``:
    a stack of the time taken by the wrapped calls inside each open one)."""
    f: Callable[..., Any] = getattr(cls, name)
    clock = time.perf_counter

    def timed(*a: Any, **k: Any) -> Any:
        inner.append(0.0)
        t0 = clock()
        try:
            return f(*a, **k)
        finally:
            took = clock() - t0
            total[label] += took - inner.pop()
            inner[-1] += took
            calls[label] += 1

    setattr(cls, name, timed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="paper-fig6")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    total: collections.Counter[str] = collections.Counter()
    calls: collections.Counter[str] = collections.Counter()
    inner = [0.0]
    for cls, name, label in PIECES:
        wrap(cls, name, label, total, calls, inner)
    warnings.simplefilter("ignore")
    s = acomms_sim.load_scenario(args.scenario, args.sets)
    with tempfile.TemporaryDirectory() as d:
        res = acomms_sim.run(s, Path(d) / "run")
    wall = res.metrics["runtime"]["wall_s"]  # World.run's, as metrics.json times it
    periods = round(s.duration * s.control.rate_hz) + 1
    print(f"{args.scenario} {' '.join(args.sets)}: {s.duration:.0f} s simulated in {wall:.3f} s "
          f"({s.duration / wall:.0f}x, wrapped), {periods} control periods, "
          f"{wall / periods * 1e6:.1f} us each; estimator {s.estimation.motion_model}")
    print(f"{'piece':34} {'total':>9} {'per period':>11} {'per call':>10} {'calls':>7}")
    for label, t in total.most_common():
        print(f"{label:34} {t * 1e3:7.1f} ms {t / periods * 1e6:8.1f} us "
              f"{t / calls[label] * 1e6:7.1f} us {calls[label]:7d}")
    rest = wall - sum(total.values())
    print(f"{'the rest':34} {rest * 1e3:7.1f} ms {rest / periods * 1e6:8.1f} us")


if __name__ == "__main__":
    main()

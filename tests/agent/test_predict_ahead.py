"""Part of the closed-loop prediction on the other core (``paper.PredictAhead``, ``agent.worker``).

The reference is the run on one thread: with the worker forced on (any number of filters),
a run's outputs are the same bytes, and the worker's share, the rows predicted at the step
and the rows predicted again (their inputs changed meanwhile) were all exercised. The worker
hands back what the call raised; ``cores`` reads the environment as documented.
"""

from __future__ import annotations

import filecmp
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import acomms_sim
from acomms_sim.agent import worker
from acomms_sim.agent.behaviour import paper
from acomms_sim.agent.control.compiled import rows_differ
from acomms_sim.scenario.build import build_world

pytestmark = pytest.mark.filterwarnings("ignore::acomms_sim.scenario.ScenarioWarning")


def _run(out: Path, threads: str, monkeypatch: pytest.MonkeyPatch, sets: list[str]
         ) -> paper.PredictAhead | None:
    monkeypatch.setenv(worker.THREADS_ENV, threads)
    s = acomms_sim.load_scenario("paper-fig5", overrides=sets)
    seen: list[paper.PredictAhead | None] = []

    def driver(world):  # type: ignore[no-untyped-def]
        seen.append(world.fleet.services[0].ahead)
        return world.run()

    acomms_sim.run(s, out, driver=driver)
    return seen[0]


@pytest.mark.parametrize("sets", [
    ["duration=40"],  # three agents, six filters
    ["duration=15", "agents.count=6", "estimation.predict_method=rk4"],  # 30 filters
])
def test_a_run_with_the_worker_is_the_run_on_one_thread(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, sets: list[str]) -> None:
    monkeypatch.setattr(paper, "AHEAD_MIN_FILTERS", 0)
    one = _run(tmp_path / "one", "1", monkeypatch, sets)
    two = _run(tmp_path / "two", "2", monkeypatch, sets)
    assert one is None and two is not None
    # every path was taken: filters from the worker, filters predicted again because an EKF
    # update or a new plan changed them meanwhile, filters predicted at the step
    assert two.reused > 0 and two.redone > 0 and two.here > 0
    # each filter once a step: a step every 0.05 s from 0.05 s to the end, the first one
    # predicted as on one thread (nothing was started before it)
    duration = float(sets[0].split("=")[1])
    assert two.reused + two.redone + two.here == (round(duration / 0.05) - 1) * two.m
    assert filecmp.cmp(tmp_path / "one" / "trace.jsonl", tmp_path / "two" / "trace.jsonl",
                       shallow=False)
    for table in ("states", "estimates"):
        a = pd.read_parquet(tmp_path / "one" / f"{table}.parquet")
        b = pd.read_parquet(tmp_path / "two" / f"{table}.parquet")
        pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_the_worker_is_used_from_the_threshold_on(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(worker.THREADS_ENV, "2")

    def ahead(n: int) -> paper.PredictAhead | None:
        s = acomms_sim.load_scenario("paper-fig5", overrides=[f"agents.count={n}",
                                                               "duration=1"])
        return build_world(s).fleet.services[0].ahead

    # N agents: N (N - 1) filters; 17 agents 272, 18 agents 306 (the threshold: 300)
    assert paper.AHEAD_MIN_FILTERS == 300
    assert ahead(17) is None
    a = ahead(18)
    assert a is not None and a.m == 306 and a.ahead == 204  # two thirds to start with
    monkeypatch.setenv(worker.THREADS_ENV, "1")
    assert ahead(18) is None


def test_rows_differ_compares_bits() -> None:
    a = np.array([[1.0, 2.0], [0.0, np.nan], [3.0, 4.0], [5.0, 6.0]])
    b = a.copy()
    b[1, 0] = -0.0  # equal as floats, other bits
    b[2, 1] = np.nextafter(4.0, 5.0)
    out = np.zeros(4, dtype=np.bool_)
    out[3] = True  # (already marked: stays marked)
    rows_differ(a.view(np.int64), b.view(np.int64), out)
    assert out.tolist() == [False, True, True, True]  # the NaN row is equal to itself


def test_the_worker_runs_a_call_and_hands_back_what_it_raised() -> None:
    box: list[int] = []
    job = worker.worker().submit(box.append, (7,))
    job.wait()
    assert box == [7] and not job.running()

    def fails() -> None:
        raise ValueError("from the worker")

    job = worker.worker().submit(fails, ())
    with pytest.raises(ValueError, match="from the worker"):
        job.wait()
    job = worker.worker().submit(box.append, (8,))  # and the worker goes on
    job.wait()
    assert box == [7, 8]


@pytest.mark.parametrize(("threads", "omp", "expected"), [
    ("1", None, 1), ("3", None, 3), ("0", None, 1), ("two", None, 1),
    (None, "1", 1), ("2", "1", 2), (None, None, None)])
def test_cores_reads_the_environment(monkeypatch: pytest.MonkeyPatch, threads: str | None,
                                     omp: str | None, expected: int | None) -> None:
    for name, value in ((worker.THREADS_ENV, threads), ("OMP_NUM_THREADS", omp)):
        if value is None:
            monkeypatch.delenv(name, raising=False)
        else:
            monkeypatch.setenv(name, value)
    if expected is None:  # neither set: the cores this process may use, at most two
        monkeypatch.setattr(worker.os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
        assert worker.cores() == 2
        monkeypatch.setattr(worker.os, "sched_getaffinity", lambda pid: {5})
        assert worker.cores() == 1
    else:
        assert worker.cores() == expected


def test_the_ticks_plans_are_in_the_workers_inputs(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The next step is handed to the worker once the behaviours woken at the tick have run
    # (ClosedLoopPredictor.tock, that is _hand_over): a plan made at a tick does not make its
    # filters predicted again. With every reception lost (no EKF update between ticks
    # either), nothing is: each filter step is the worker's or made at the step, (40 / 0.05 -
    # 1) steps of six filters.
    monkeypatch.setattr(paper, "AHEAD_MIN_FILTERS", 0)
    sets = ["duration=40", "comms.loss={kind: bernoulli, p: 1.0}"]
    two = _run(tmp_path / "two", "2", monkeypatch, sets)
    one = _run(tmp_path / "one", "1", monkeypatch, sets)
    assert two is not None and one is None
    assert two.redone == 0 and two.reused > 0
    assert two.reused + two.here == 799 * 6
    assert filecmp.cmp(tmp_path / "one" / "trace.jsonl", tmp_path / "two" / "trace.jsonl",
                       shallow=False)
    for table in ("states", "estimates"):
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "one" / f"{table}.parquet"),
                                      pd.read_parquet(tmp_path / "two" / f"{table}.parquet"),
                                      check_exact=True)
    # handed over at once after the step instead (before the tick's plans), the plans'
    # filters are predicted again: the agents did plan meanwhile
    tick = paper.ClosedLoopPredictor.tick

    def tick_then_start(self, k, t):  # type: ignore[no-untyped-def]
        tick(self, k, t)
        if self.ahead is not None and k % self.every == 0 and k > 0:
            self.ahead.start((k + self.every) * self.control_dt)

    monkeypatch.setattr(paper.ClosedLoopPredictor, "tick", tick_then_start)
    monkeypatch.setattr(paper.ClosedLoopPredictor, "_hand_over", lambda self, k, t: None)
    early = _run(tmp_path / "early", "2", monkeypatch, sets)
    assert early is not None and early.redone > 0
    assert filecmp.cmp(tmp_path / "one" / "trace.jsonl", tmp_path / "early" / "trace.jsonl",
                       shallow=False)

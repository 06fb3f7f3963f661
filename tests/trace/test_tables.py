"""states.parquet and estimates.parquet streamed in row groups: the same tables as built whole
at the end, valid files after an interrupt, and a row group never cut in two by a signal."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

import acomms_sim
from acomms_sim.analysis.metrics import estimation_metrics, formation_metrics
from acomms_sim.runner import recorded_tables
from acomms_sim.scenario.build import build_world
from acomms_sim.scenario.schedule import resolve_dropouts
from acomms_sim.trace import tables
from acomms_sim.world import RunInterrupted, interrupt_if_stepping, interrupts_deferred

ROOT = Path(__file__).resolve().parents[2]


def _whole(s):
    """The tables and figures of a run kept in memory by the recorder's MemorySink and built
    at the end, as every run did before the tables were streamed."""
    world = build_world(s)
    world.run()
    states, estimates = recorded_tables(world, s)
    fleet = world.fleet
    formation = formation_metrics(states, fleet.ids, s.formation.radius, fleet.formation_log,
                                  collision_distance=s.formation.collision_distance,
                                  gap_tolerance_deg=s.formation.gap_tolerance_deg)
    return states, estimates, formation, estimation_metrics(estimates)


BUOY = ["agents.count=null", "agents.list=[{id: auv1}, {id: auv2}, {id: auv3}, "
        "{id: buoy, vehicle: static, start: [5, 5, -2]}]"]
SHORT = ["duration=12", "comms.dropouts=[]"]


@pytest.mark.parametrize("extra", [[], BUOY])
def test_tables_streamed_in_many_row_groups_equal_the_tables_built_at_the_end(
        tmp_path, monkeypatch, extra):
    # 12 s of paper-fig5 at 10 Hz: 121 samples of 4 state rows (and a static buoy's 2) and 6
    # estimate rows; row groups of at most 50 rows: 11 of states, 14 of estimates
    s = resolve_dropouts(acomms_sim.load_scenario("paper-fig5", [*SHORT, *extra]))
    states, estimates, formation, estimation = _whole(s)
    monkeypatch.setattr(tables, "GROUP_ROWS", 50)
    res = acomms_sim.run(s, tmp_path / "run")
    for name, want in (("states.parquet", states), ("estimates.parquet", estimates)):
        f = pq.ParquetFile(tmp_path / "run" / name)
        assert f.metadata.num_row_groups >= 9
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "run" / name), want,
                                      check_exact=True)
    assert len(states) == 121 * 4 + 2 * bool(extra) and len(estimates) == 121 * 6
    assert res.metrics["formation"] == formation
    # correctly rounded sums against numpy's pairwise ones: the last digit or two
    for key, value in estimation.items():
        assert res.metrics["estimation"][key] == pytest.approx(value, rel=1e-13)
    # kept in memory (no folder): the same tables
    mem = acomms_sim.run(s)
    pd.testing.assert_frame_equal(mem.states(), states, check_exact=True)
    pd.testing.assert_frame_equal(mem.estimates(), estimates, check_exact=True)
    assert mem.metrics["formation"] == formation


def test_an_interrupted_run_leaves_valid_tables_of_what_was_simulated(tmp_path, monkeypatch):
    # stopped after 3 s of simulated time, with row groups of 50 rows written on the way:
    # both files have their footer, hold the first rows of the full run's tables, and no
    # temporary file is left
    s = resolve_dropouts(acomms_sim.load_scenario("paper-fig5", SHORT))
    states, estimates, _, _ = _whole(s)
    monkeypatch.setattr(tables, "GROUP_ROWS", 50)
    now = [0.0]
    res = acomms_sim.run(s, tmp_path / "run", on_progress=lambda t: now.__setitem__(0, t),
                         should_stop=lambda: now[0] >= 3.0)
    assert res.metrics["interrupted"] is True
    end = res.metrics["runtime"]["sim_time_s"]
    assert 3.0 <= end < 12.0
    got_states = pd.read_parquet(tmp_path / "run" / "states.parquet")
    got_est = pd.read_parquet(tmp_path / "run" / "estimates.parquet")
    k = int(np.floor(end * 10 + 1e-9)) + 1  # samples at 0, 0.1, ..., end
    assert len(got_states) == 4 * k and len(got_est) == 6 * k
    pd.testing.assert_frame_equal(got_states, states.iloc[:4 * k], check_exact=True)
    pd.testing.assert_frame_equal(got_est, estimates.iloc[:6 * k], check_exact=True)
    assert pq.ParquetFile(tmp_path / "run" / "states.parquet").metadata.num_row_groups > 1
    assert res.metrics["formation"] is not None
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == [
        "estimates.parquet", "metrics.json", "scenario.resolved.yaml", "states.parquet",
        "trace.jsonl"]


def test_a_signal_inside_a_deferred_block_stops_the_run_when_the_block_ends(make_scenario):
    # the handler asks to stop in the middle of the block: the block runs to its end (it
    # stands for a row group being written), then the run stops at once
    world = build_world(make_scenario(duration=5.0))
    done: list[str] = []

    def handler(signum, frame):
        interrupt_if_stepping()

    def writer(env):
        yield env.timeout(0.5)
        with interrupts_deferred():
            done.append("begun")
            os.kill(os.getpid(), signal.SIGTERM)
            done.append("ended")
        done.append("after")  # never: the run stopped when the block ended

    world.starters.append(lambda w: w.env.process(writer(w.env)) and None)
    old = signal.signal(signal.SIGTERM, handler)
    try:
        stats = world.run()
    finally:
        signal.signal(signal.SIGTERM, old)
    assert stats.interrupted and done == ["begun", "ended"]
    assert stats.sim_time_s == pytest.approx(0.5)
    with pytest.raises(RunInterrupted):  # outside a run's loop: nothing is deferred or raised
        with interrupts_deferred():
            interrupt_if_stepping()
            raise RunInterrupted


def test_an_interrupt_during_a_row_group_stops_the_run_when_the_record_ends(
        tmp_path, monkeypatch):
    # the table sink defers interrupts inline (not through interrupts_deferred): an interrupt
    # asked for while a row group of states.parquet is being written (as a signal handler
    # would) lets the write and the rest of that record finish, then stops the run there
    monkeypatch.setattr(tables, "GROUP_ROWS", 50)  # 12 samples of 4 rows a group
    done: list[str] = []
    write_states = tables.TableSink._write_states

    def interrupted_write(self, samples, end=None):  # type: ignore[no-untyped-def]
        if end is None and not done:
            interrupt_if_stepping()
            done.append("asked")
        write_states(self, samples, end)
        if done == ["asked"]:
            done.append("written")

    monkeypatch.setattr(tables.TableSink, "_write_states", interrupted_write)
    s = resolve_dropouts(acomms_sim.load_scenario("paper-fig5", SHORT))
    res = acomms_sim.run(s, tmp_path / "run")
    assert done == ["asked", "written"] and res.metrics["interrupted"] is True
    # the first group is written when the 13th sample comes (at 1.2 s): the run stops there,
    # that sample recorded with its estimates
    assert res.metrics["runtime"]["sim_time_s"] == pytest.approx(1.2)
    states = pd.read_parquet(tmp_path / "run" / "states.parquet")
    estimates = pd.read_parquet(tmp_path / "run" / "estimates.parquet")
    assert states["t"].max() == pytest.approx(1.2) and estimates["t"].max() == pytest.approx(1.2)
    assert len(states) == 4 * 13 and len(estimates) == 6 * 13


def test_sigint_leaves_valid_tables(tmp_path):
    # the CLI, interrupted once a fleet's run is under way: exit 130, both tables readable,
    # sampled up to where the run stopped, and metrics.json has the formation figures
    out = tmp_path / "long"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-m", "acomms_sim", "run", "paper-fig5", "-o",
                             str(out), "--duration", "3600", "--quiet"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    trace = out / "trace.jsonl"
    deadline = time.monotonic() + 300
    while not (trace.is_file() and trace.stat().st_size > 5_000):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    m = json.loads((out / "metrics.json").read_text())
    assert m["interrupted"] is True and m["formation"] is not None
    states = pd.read_parquet(out / "states.parquet")
    estimates = pd.read_parquet(out / "estimates.parquet")
    end = m["runtime"]["sim_time_s"]
    assert 0 < states["t"].max() <= end + 1e-9 and len(estimates) == 6 * len(states) // 4


def test_system_memory_pool_switches_arrow_to_malloc_and_back():
    import pyarrow as pa

    from acomms_sim.trace.tables import system_memory_pool

    before = pa.default_memory_pool().backend_name
    with system_memory_pool():
        assert pa.default_memory_pool().backend_name == "system"
    assert pa.default_memory_pool().backend_name == before


def test_the_cli_asks_arrow_for_the_system_allocator_unless_told_otherwise(monkeypatch):
    # ARROW_DEFAULT_MEMORY_POOL is read when arrow loads: main() sets it first, keeping a
    # value the user set
    import importlib

    app_module = importlib.import_module("acomms_sim.cli.app")  # the module, not its Typer
    seen = []
    monkeypatch.setattr(app_module, "_register", lambda: None)
    monkeypatch.setattr(app_module, "app", lambda: seen.append(os.environ[POOL]))
    monkeypatch.setattr("acomms_sim.cli.common.install_interrupt_handlers", lambda: None)
    monkeypatch.setattr("sys.argv", ["acomms-sim", "run"])
    monkeypatch.setenv(POOL, "placeholder")
    monkeypatch.delenv(POOL)  # restored to what it was (unset, or the user's) after the test
    app_module.main()
    monkeypatch.setenv(POOL, "jemalloc")
    app_module.main()
    assert seen == ["system", "jemalloc"]


POOL = "ARROW_DEFAULT_MEMORY_POOL"


def test_only_the_time_and_the_names_are_dictionary_encoded(tmp_path):
    # the floats are written in plain pages (a dictionary for each would overflow and fall
    # back); the time and the names repeat, so they keep their dictionaries; the data read
    # back are the tables built at the end
    s = resolve_dropouts(acomms_sim.load_scenario("paper-fig5", SHORT))
    states, estimates, _, _ = _whole(s)
    acomms_sim.run(s, tmp_path / "run")
    for name, want, coded in (("states.parquet", states, {"t", "id"}),
                              ("estimates.parquet", estimates, {"t", "observer", "subject"})):
        meta = pq.ParquetFile(tmp_path / "run" / name).metadata
        group = meta.row_group(0)
        dictionary = {group.column(i).path_in_schema for i in range(group.num_columns)
                      if group.column(i).has_dictionary_page}
        assert dictionary == coded
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "run" / name), want,
                                      check_exact=True)

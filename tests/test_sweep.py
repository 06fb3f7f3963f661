"""Sweeps: expansion and seeds by hand, located errors, and a small sweep on a local Dask
cluster whose results agree with single runs."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import acomms_sim
from acomms_sim.cli.app import _register, app
from acomms_sim.scenario import ScenarioError
from acomms_sim.sweep import SweepConfig, derived_seed, expand, load_sweep, points

_register()
runner = CliRunner()


def test_grid_times_zip_times_seeds():
    cfg = SweepConfig(base="tdma-ring", seeds=3, grid={"a": [1, 2], "b": ["x", "y", "z"]},
                      zip={"c": [10, 20], "d": [0.1, 0.2]})
    pts = points(cfg)
    assert len(pts) == 2 * 3 * 2  # every grid combination with each zip row
    assert pts[0] == {"a": 1, "b": "x", "c": 10, "d": 0.1}
    assert pts[1] == {"a": 1, "b": "x", "c": 20, "d": 0.2}
    runs = expand(cfg)
    assert len(runs) == 12 * 3 and [r.index for r in runs] == list(range(36))
    assert runs[4].overrides == ('a=1', 'b="x"', 'c=20', 'd=0.2')


def test_seeds_are_stable_when_the_sweep_grows():
    small = expand(SweepConfig(base="x", seeds=2, grid={"a": [1, 2]}))
    big = expand(SweepConfig(base="x", seeds=5, grid={"a": [1, 2, 3]}))
    by_key = {(r.point, r.seed) for r in big}
    assert all((r.point, r.seed) in by_key for r in small)
    seed = np.random.SeedSequence([1, 0, 1]).generate_state(1)[0] >> 1
    assert small[1].seed == derived_seed(1, 0, 1) == int(seed)
    assert len({r.seed for r in big}) == len(big)


def test_zip_lists_must_match_and_bad_values_are_located(tmp_path):
    with pytest.raises(ValueError, match="equal lengths"):
        SweepConfig(base="x", zip={"a": [1, 2], "b": [1]})
    p = tmp_path / "s.yaml"
    p.write_text("version: 1\nbase: tdma-ring\ngrid:\n  comms.byte_rate: [100, -5]\n")
    with pytest.raises(ScenarioError) as info:
        load_sweep(p)
    (issue,) = info.value.issues
    assert (issue.line, issue.col, issue.path) == (4, 3, "grid.comms.byte_rate")
    assert "-5 is too small" in issue.message and "comms.byte_rate=-5" in issue.message


def test_sweep_runs_on_dask_and_matches_single_runs(tmp_path):
    sweep = tmp_path / "s.yaml"
    sweep.write_text(json.dumps({
        "version": 1, "name": "t", "base": "tdma-ring", "master_seed": 7, "seeds": 2,
        "set": {"duration": 10}, "grid": {"comms.loss.kind": ["bernoulli"],
                                          "comms.loss.p": [0.0, 0.5]}}))
    out = tmp_path / "out"
    res = runner.invoke(app, ["sweep", str(sweep), "-o", str(out), "--workers", "2"])
    assert res.exit_code == 0, res.output
    table = pd.read_parquet(out / "results.parquet")
    assert list(table.columns[:5]) == ["comms.loss.kind", "comms.loss.p", "seed", "status",
                                       "error"]
    assert len(table) == 4 and set(table.status) == {"ok"}
    assert table["comms.pdr"][table["comms.loss.p"] == 0.0].tolist() == [1.0, 1.0]
    # each row is the run you get alone with the same overrides and seed
    row = table.iloc[3]
    alone = acomms_sim.run(acomms_sim.load_scenario(
        "tdma-ring", ["duration=10", 'comms.loss.kind="bernoulli"', "comms.loss.p=0.5"],
        seed=int(row.seed)))
    assert row["comms.delivered"] == alone.metrics["comms"]["delivered"]
    assert (out / "runs" / "00003" / "trace.jsonl").is_file()
    assert pd.read_csv(out / "results.csv").shape == table.shape
    # never overwritten without --force; the plot
    assert runner.invoke(app, ["sweep", str(sweep), "-o", str(out)]).exit_code == 2
    png = tmp_path / "p.png"
    res = runner.invoke(app, ["sweep", "plot", str(out), "-o", str(png), "--x",
                              "comms.loss.p", "--y", "comms.pdr"])
    assert res.exit_code == 0 and png.stat().st_size > 10_000
    res = runner.invoke(app, ["sweep", "plot", str(out), "-o", str(png), "--x", "nope",
                              "--y", "comms.pdr"])
    assert res.exit_code == 2 and "not a column" in res.output


def test_a_failing_run_is_a_row(tmp_path):
    from acomms_sim.sweep import run_one

    row = run_one("tdma-ring", ("duration=5", "comms.byte_rate=-1"), 1, None)
    assert row["status"] == "failed" and "byte_rate" in row["error"]


WALL_CLOCK = {"runtime.wall_s", "runtime.realtime_factor", "runtime.receptions_per_s", "run_dir"}


def _table_without_wall_clock(results_csv):
    import csv
    import io

    rows = list(csv.reader(results_csv.open(newline="", encoding="utf-8")))
    keep = [i for i, name in enumerate(rows[0]) if name not in WALL_CLOCK]
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([[r[i] for i in keep] for r in rows])
    return buf.getvalue()


def test_results_do_not_depend_on_the_number_of_workers(tmp_path):
    # the same sweep on 1 and 2 local workers: results.csv byte for byte but for the columns
    # that measure the machine (wall time) or name the folder, and every trace byte for byte
    from acomms_sim.sweep import run_sweep

    sweep = tmp_path / "s.yaml"
    sweep.write_text(json.dumps({
        "version": 1, "name": "t", "base": "tdma-ring", "master_seed": 3, "seeds": 3,
        "set": {"duration": 8, "comms.loss.kind": "bernoulli"},
        "grid": {"comms.loss.p": [0.1, 0.4]}}))
    for w in (1, 2):
        run_sweep(sweep, tmp_path / f"w{w}", workers=w)
    one, two = (_table_without_wall_clock(tmp_path / f"w{w}" / "results.csv") for w in (1, 2))
    assert one == two and len(one.splitlines()) == 7
    assert "runtime.events" in one.splitlines()[0]  # the event count is the run's, kept
    for k in range(6):
        a, b = (tmp_path / f"w{w}" / "runs" / f"{k:05d}" / "trace.jsonl" for w in (1, 2))
        assert a.read_bytes() == b.read_bytes()


def test_local_workers_fork_from_a_server_that_imported_the_simulator():
    # a worker is a fork of one server process that imported acomms_sim's run modules, with
    # the environment a spawned Dask worker gets (OMP_NUM_THREADS=1, a fixed hash seed)
    import contextlib
    from multiprocessing import forkserver

    from dask.distributed import Client

    from acomms_sim.sweep import _local_cluster, start_worker_server

    if not start_worker_server():
        pytest.skip("no fork server on this platform")
    probe = ("(__import__('os').getppid(), 'acomms_sim.runner' in __import__('sys').modules,"
             " __import__('os').environ.get('OMP_NUM_THREADS'),"
             " __import__('os').environ.get('PYTHONHASHSEED'))")
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(Client(_local_cluster(2, stack)))
        seen = client.run(eval, probe)
    server = forkserver._forkserver._forkserver_pid  # type: ignore[attr-defined]
    assert len(seen) == 2
    assert all(tuple(v) == (server, True, "1", "6640") for v in seen.values()), seen

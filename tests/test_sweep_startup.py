"""A sweep's start-up: the workers' fork server started first, with the settings Dask would use,
and the command's own imports kept to what validation needs (docs/performance.md, "Sweeps").

No test measures time: each checks what runs, in what order, with which values.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import typer

from acomms_sim.cli.app import starts_local_workers

app_module = sys.modules["acomms_sim.cli.app"]  # the module (acomms_sim.cli.app is the app)

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, **env: str) -> str:
    """``code``'s stdout, run in a fresh interpreter (nothing imported yet) with ``env``."""
    clean = {k: v for k, v in os.environ.items()
             if not k.startswith("DASK_") and k not in (
                 "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                 "MALLOC_TRIM_THRESHOLD_")}
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True, env={**clean, "PYTHONPATH": str(ROOT), **env})
    return out.stdout


@pytest.mark.parametrize(("args", "expected"), [
    (["sweep", "s.yaml"], True),
    (["sweep", "s.yaml", "--out", "d", "--workers", "2"], True),
    (["sweep", "s.yaml", "--scheduler", "tcp://h:8786"], False),
    (["sweep", "s.yaml", "--scheduler=tcp://h:8786"], False),
    (["sweep", "plot", "d", "-o", "f.png"], False),
    (["sweep", "s.yaml", "--help"], False),
    (["sweep"], False),
    (["run", "paper-fig5"], False),
    ([], False),
])
def test_which_command_lines_start_the_server_first(args, expected):
    assert starts_local_workers(args) is expected


def test_main_starts_the_server_before_the_commands_and_freezes_at_exit(monkeypatch):
    # the order main() does things in, for a local sweep and for another command
    import gc

    import acomms_sim.cli.common as common
    import acomms_sim.worker_server as ws

    calls: list[str] = []
    monkeypatch.setattr(common, "install_interrupt_handlers", lambda: None)
    monkeypatch.setattr(ws, "start_worker_server", lambda: calls.append("server") or True)
    monkeypatch.setattr(app_module, "_register", lambda: calls.append("register"))
    monkeypatch.setattr(app_module, "app", lambda: calls.append("app"))
    monkeypatch.setattr(gc, "freeze", lambda: calls.append("freeze"))
    for argv, expected in [
            (["acomms-sim", "sweep", "s.yaml", "--workers", "2"],
             ["server", "register", "app", "freeze"]),
            (["acomms-sim", "sweep", "s.yaml", "--scheduler", "tcp://h:1"],
             ["register", "app", "freeze"]),
            (["acomms-sim", "run", "paper-fig5"], ["register", "app"])]:
        calls.clear()
        monkeypatch.setattr(sys, "argv", argv)
        app_module.main()
        assert calls == expected, argv


def test_settings_before_distributed_is_imported_are_dask_s_own():
    # read without importing distributed, the start method and the worker environment are what
    # distributed's configuration and its Nanny give once imported: the defaults of
    # distributed.yaml (OMP_NUM_THREADS 1, ...), an OMP_NUM_THREADS already set kept (3, as the
    # Nanny keeps it), a DASK_ variable over the defaults, and the Nanny's hash seed 6640
    code = (
        "import json, sys\n"
        "from acomms_sim.worker_server import _dask_settings\n"
        "early = _dask_settings()\n"
        "light = 'distributed' not in sys.modules and 'numpy' not in sys.modules\n"
        "from distributed.nanny import _get_env_variables\n"
        "nanny = _get_env_variables('distributed.nanny.pre-spawn-environ')\n"
        "print(json.dumps([light, early, _dask_settings(), nanny]))\n")
    light, early, late, nanny = json.loads(_python(code, OMP_NUM_THREADS="3"))
    assert light is True
    assert early == late
    assert early == ["spawn", {"MALLOC_TRIM_THRESHOLD_": "65536", "OMP_NUM_THREADS": "3",
                               "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                               "PYTHONHASHSEED": "6640"}]
    assert early[1] == {**nanny, "PYTHONHASHSEED": "6640"}
    light, early, late, nanny = json.loads(_python(
        code, DASK_DISTRIBUTED__WORKER__MULTIPROCESSING_METHOD="fork"))
    assert early == late and early[0] == "fork"


def test_no_server_where_dask_is_told_to_fork():
    # the configuration's own start method wins: no fork server is started
    out = _python(
        "from multiprocessing import forkserver\n"
        "from acomms_sim.worker_server import start_worker_server\n"
        "print(start_worker_server(), forkserver._forkserver._forkserver_pid)\n",
        DASK_DISTRIBUTED__WORKER__MULTIPROCESSING_METHOD="fork")
    assert out.split() == ["False", "None"]


def test_user_errors_does_not_import_the_simulator_and_still_catches_its_errors(capsys):
    # entering user_errors imports neither scenario.build nor the link layer (nor filterpy's
    # scipy.stats, nor numba, which come with them; the scenario schema is all); a BuildError
    # (once build is imported, as it must be to raise one) is still one line and exit 2
    out = _python(
        "import sys\n"
        "from acomms_sim.cli.common import user_errors\n"
        "with user_errors():\n"
        "    pass\n"
        "print(*(m in sys.modules for m in ('acomms_sim.scenario.build', "
        "'acomms_sim.link.packet', 'scipy.stats', 'numba', 'acomms_sim.scenario.schema')))\n")
    assert out.split() == ["False", "False", "False", "False", "True"]
    from acomms_sim.cli.common import user_errors
    from acomms_sim.scenario.build import BuildError

    with pytest.raises(typer.Exit) as info, user_errors():
        raise BuildError("no such plug-in 'x'")
    assert info.value.exit_code == 2
    assert capsys.readouterr().err == "error: no such plug-in 'x'\n"
    with pytest.raises(KeyError), user_errors():  # not a user's error: unchanged
        raise KeyError("k")


def test_run_sweep_given_a_loaded_sweep_does_not_validate_it_again(tmp_path, monkeypatch):
    # the CLI validates once and hands what load_sweep returned to run_sweep
    import acomms_sim.sweep as sweep

    p = tmp_path / "s.yaml"
    p.write_text(json.dumps({"version": 1, "name": "t", "base": "tdma-ring", "seeds": 1,
                             "set": {"duration": 2}}))
    loaded = sweep.load_sweep(p)

    def refuse(path):
        raise AssertionError("validated twice")

    monkeypatch.setattr(sweep, "load_sweep", refuse)
    out = sweep.run_sweep(p, tmp_path / "out", workers=1, keep_runs=False, loaded=loaded)
    rows = (tmp_path / "out" / "results.csv").read_text(encoding="utf-8").splitlines()
    assert out == tmp_path / "out" / "results.parquet" and len(rows) == 2
    assert ",ok," in rows[1]


class _HereClient:
    """A stand-in for a Dask client that runs each task at once, in this process."""

    def __init__(self) -> None:
        self.parts: list[list[tuple[str, ...]]] = []

    def submit(self, fn, source, part, pure=False):
        self.parts.append(part)
        return fn(source, part)

    def gather(self, results):
        return list(results)


@pytest.mark.parametrize("n", [1, 2, 3, 7])
def test_validation_in_parts_gives_load_sweep_s_errors(tmp_path, n):
    # 30 runs with a bad byte rate: load_sweep stops at 20 errors; split into n parts (as the
    # workers get them) the same 20, in the same order, located at grid.comms.byte_rate
    from acomms_sim.scenario import ScenarioError
    from acomms_sim.sweep import MAX_ISSUES, _check_on, load_sweep, read_sweep

    p = tmp_path / "s.yaml"
    p.write_text("version: 1\nbase: tdma-ring\ngrid:\n  comms.byte_rate: ["
                 + ", ".join(str(-k) for k in range(1, 31)) + "]\n")
    with pytest.raises(ScenarioError) as here:
        load_sweep(p)
    client = _HereClient()
    with pytest.raises(ScenarioError) as parts:
        _check_on(client, read_sweep(p), n)
    assert len(here.value.issues) == MAX_ISSUES == 20
    assert parts.value.issues == here.value.issues
    assert [len(q) for q in client.parts] == [len(q) for q in
                                              [list(range(30))[k:k + -(-30 // n)]
                                               for k in range(0, 30, -(-30 // n))]]
    first = here.value.issues[0]
    assert (first.line, first.col, first.path) == (4, 3, "grid.comms.byte_rate")
    assert "comms.byte_rate=-1)" in first.message


def test_the_cli_reports_a_bad_run_before_it_touches_the_folder(tmp_path):
    # a sweep whose second grid value is bad, run by the command line on a local worker: the
    # workers validate, the command prints load_sweep's located line, exits 2, and makes no
    # output folder
    from acomms_sim.scenario import ScenarioError
    from acomms_sim.sweep import load_sweep

    p = tmp_path / "s.yaml"
    p.write_text("version: 1\nbase: tdma-ring\nset: {duration: 2}\n"
                 "grid:\n  comms.byte_rate: [100, -5]\n")
    with pytest.raises(ScenarioError) as info:
        load_sweep(p)
    out = subprocess.run([sys.executable, "-m", "acomms_sim", "sweep", str(p), "--out",
                          str(tmp_path / "out"), "--workers", "1"], capture_output=True,
                         text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 2
    assert out.stderr == info.value.format() + "\n"
    assert out.stderr.startswith(f"{p}:5:3: grid.comms.byte_rate: ")
    assert not (tmp_path / "out").exists()


_KERNELS = ("{n: len(k.signatures) for n, k in vars(__import__("
            "'acomms_sim.agent.control.compiled', fromlist=['_'])).items() "
            "if hasattr(k, 'signatures')}")
"""An expression: each compiled kernel's count of loaded overloads (numba's ``signatures``)."""


def test_workers_are_forked_with_the_kernels_loaded_and_without_the_mark(tmp_path):
    # a fresh interpreter with the workers' imports has loaded no kernel; a worker, before its
    # first task, has loaded them (the server's warm_up): a paper-fig5 run (its plant on the
    # kernels) then loads none more; the server's mark is in neither the worker's environment
    # nor this process's; the run's trace is byte for byte the same run's in this process
    import contextlib

    from dask.distributed import Client

    import acomms_sim
    from acomms_sim.sweep import WORKER_PRELOAD, _local_cluster, run_one, start_worker_server
    from acomms_sim.worker_server import SERVER_MARK

    if not start_worker_server():
        pytest.skip("no fork server on this platform")
    assert SERVER_MARK not in os.environ
    fresh = json.loads(_python(
        "import json\n" + "".join(f"import {m}\n" for m in WORKER_PRELOAD)
        + f"print(json.dumps({_KERNELS}))\n"))
    assert fresh and set(fresh.values()) == {0}
    overrides = ("duration=3",)
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(Client(_local_cluster(1, stack)))
        (before,) = client.run(eval, _KERNELS).values()
        (marked,) = client.run(eval, f"{SERVER_MARK!r} in __import__('os').environ").values()
        row = client.submit(run_one, "paper-fig5", overrides, 5, str(tmp_path / "w"),
                            pure=False).result()
        (after,) = client.run(eval, _KERNELS).values()
    assert row["status"] == "ok", row
    assert marked is False
    assert before == after
    assert set(before) == set(fresh) and sum(before.values()) > 0
    assert all(before[k] > 0 for k in ("advance_plant", "predict_closed_loop", "joseph_update"))
    acomms_sim.run(acomms_sim.load_scenario("paper-fig5", list(overrides), seed=5),
                   tmp_path / "here")
    assert ((tmp_path / "w" / "trace.jsonl").read_bytes()
            == (tmp_path / "here" / "trace.jsonl").read_bytes())


def test_a_local_cluster_samples_less_unless_the_user_set_it():
    # the workers run no statistical profiler (no "profile" callback) and tick every second,
    # the system monitor every 2 s; a value the user's configuration sets (a 50 ms tick) wins
    import contextlib

    import dask
    from dask.distributed import Client

    from acomms_sim.sweep import _local_cluster

    keys = ("distributed.worker.profile.enabled", "distributed.admin.tick.interval",
            "distributed.admin.system-monitor.interval")
    for user, tick in (({}, "1s"), ({"distributed.admin.tick.interval": "50ms"}, "50ms")):
        with dask.config.set(user), contextlib.ExitStack() as stack:
            client = stack.enter_context(Client(_local_cluster(1, stack)))
            (seen,) = client.run(lambda dask_worker: (
                [dask.config.get(k) for k in keys],
                "profile" in dask_worker.periodic_callbacks,
                dask_worker.periodic_callbacks["tick"].callback_time)).values()
            here = client.cluster.scheduler.periodic_callbacks["tick"].callback_time
        assert list(seen) == [[False, tick, "2s"], False, {"1s": 1000, "50ms": 50}[tick]]
        assert here == {"1s": 1000, "50ms": 50}[tick]
    assert dask.config.get("distributed.admin.tick.interval") == "20ms"  # not left set here

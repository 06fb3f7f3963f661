"""Monte-Carlo and parameter sweeps on Dask: many runs of one scenario, one table of results.

Lives here: the sweep file's schema (CONTRACT.md, "Sweep file"), its expansion into runs
(``grid``: every combination; ``zip``: lists varied together; ``seeds`` runs per point, each with
a seed derived from ``master_seed``), ``run_one`` (one run, in a worker) and ``run_sweep``
(a local Dask cluster by default, an existing scheduler with ``scheduler``), which writes
``results.csv`` and ``results.parquet``: one row per run with a column per varied key path,
``seed``, ``status`` (``ok`` or ``failed``), ``error``, ``run_dir`` and every metrics.json
figure flattened with dots. Not here: the models, or plotting (``sweep_plot``).

Local workers fork from one server process that has imported the simulator once
(``start_worker_server``, in ``worker_server.py``): spawned workers would each start a fresh
interpreter and import dask, numpy, pandas, scipy and acomms_sim themselves, seconds of
start-up that a sweep of short runs pays before its first row (docs/performance.md, "Sweeps").

Seeds: run ``k`` of point ``i`` gets ``SeedSequence([master_seed, i, k])``'s first 31-bit word,
so adding seeds or points never changes the seeds of the runs already there.
"""

from __future__ import annotations

import itertools
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from acomms_sim.scenario.bounds import Bounds
from acomms_sim.scenario.load import (
    Issue,
    ScenarioError,
    located_issues,
    parse_yaml,
    read_text,
    resolve_source,
)
from acomms_sim.scenario.schema import Name
from acomms_sim.worker_server import WORKER_PRELOAD as WORKER_PRELOAD
from acomms_sim.worker_server import start_worker_server

MAX_RUNS = 100_000
"""The most runs one sweep may hold (points x seeds); validation loads every distinct one."""


class SweepConfig(BaseModel):
    """A sweep file."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    version: Literal[1] = 1
    name: Name = "sweep"
    base: str = Field(description="a scenario path (relative to the sweep file) or bundled name")
    master_seed: Annotated[int, Bounds(0, 2**63 - 1, integer=True, why=(
        "a 64-bit seed for numpy's SeedSequence"))] = 1
    seeds: Annotated[int, Bounds(1, MAX_RUNS, integer=True, why=(
        "a sweep runs at most 100000 runs"))] = Field(1, description="runs per parameter point")
    set: dict[str, Any] = Field(default_factory=dict, description="fixed overrides")
    grid: dict[str, list[Any]] = Field(default_factory=dict, description="every combination")
    zip: dict[str, list[Any]] = Field(default_factory=dict, description="varied together")

    @model_validator(mode="after")
    def _shapes(self) -> SweepConfig:
        for key, values in self.grid.items():
            if not values:
                raise ValueError(f"grid.{key} is empty")
        lengths = {len(v) for v in self.zip.values()}
        if len(lengths) > 1:
            raise ValueError(f"zip lists must have equal lengths, got {sorted(lengths)}")
        both = set(self.grid) & set(self.zip)
        if both:
            raise ValueError(f"keys both in grid and zip: {sorted(both)}")
        total = self.seeds * max(lengths, default=1)
        for values in self.grid.values():
            total *= len(values)
        if total > MAX_RUNS:
            raise ValueError(f"the sweep has {total} runs (expected at most {MAX_RUNS}: "
                             "fewer grid values or seeds)")
        return self

    def varied(self) -> list[str]:
        """The varied key paths, grid first, in file order."""
        return [*self.grid, *self.zip]


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep."""

    index: int
    point: int
    point_values: dict[str, Any]
    seed: int
    overrides: tuple[str, ...]


def derived_seed(master_seed: int, point: int, k: int) -> int:
    """The seed of run ``k`` of point ``point`` (stable when points or seeds are added)."""
    return int(np.random.SeedSequence([master_seed, point, k]).generate_state(1)[0] >> 1)


def _yaml_value(value: Any) -> str:
    return json.dumps(value)  # JSON is YAML: typed by the schema when loaded


def points(cfg: SweepConfig) -> list[dict[str, Any]]:
    """Every parameter point: the grid's combinations, each with every zip row."""
    grid_keys = list(cfg.grid)
    combos = list(itertools.product(*(cfg.grid[k] for k in grid_keys))) if grid_keys else [()]
    n_zip = len(next(iter(cfg.zip.values()))) if cfg.zip else 1
    out = []
    for combo in combos:
        for j in range(n_zip):
            p = dict(zip(grid_keys, combo, strict=True))
            p.update({k: v[j] for k, v in cfg.zip.items()})
            out.append(p)
    return out


def expand(cfg: SweepConfig) -> list[RunSpec]:
    """Every run: points x seeds, with its overrides (fixed ``set`` first, then the point's)."""
    fixed = tuple(f"{k}={_yaml_value(v)}" for k, v in cfg.set.items())
    runs: list[RunSpec] = []
    for i, p in enumerate(points(cfg)):
        varied = tuple(f"{k}={_yaml_value(v)}" for k, v in p.items())
        for k in range(cfg.seeds):
            runs.append(RunSpec(len(runs), i, p, derived_seed(cfg.master_seed, i, k),
                                fixed + varied))
    return runs


@dataclass(frozen=True)
class SweepFile:
    """A sweep file read and its own schema checked (:func:`read_sweep`), its runs' scenarios
    not yet loaded (:func:`check_runs`)."""

    path: Path
    config: SweepConfig
    source: Path
    """The base scenario's file."""
    marks: Any
    """Where each key is in the file (``scenario.load.parse_yaml``), to locate a run's error."""


def read_sweep(path: str | Path) -> SweepFile:
    """Read a sweep file and check it against the sweep file's schema (not its runs' scenarios:
    :func:`load_sweep` does both)."""
    p = Path(path)
    if not p.exists():
        raise ScenarioError([Issue(str(path), 1, 1, "", "no such sweep file (expected a path "
                                   "to a sweep YAML file)")])
    data, marks = parse_yaml(read_text(p, str(p)), str(p))  # a FIFO or device is refused
    if not isinstance(data, dict):
        raise ScenarioError([Issue(str(p), 1, 1, "", "a sweep file is a mapping (expected keys "
                                   "version, base, seeds, set, grid, zip)")])
    try:
        cfg = SweepConfig.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(located_issues(exc, data, marks, str(p), model=SweepConfig)
                            ) from None
    base = (p.parent / cfg.base) if (p.parent / cfg.base).is_file() else cfg.base
    return SweepFile(p, cfg, resolve_source(base), marks)


MAX_ISSUES = 20
"""Validation stops once this many errors are found (a bad grid value fails many runs)."""


def distinct_overrides(cfg: SweepConfig) -> list[tuple[str, ...]]:
    """Each distinct run scenario's overrides, in run order (seeds share a scenario)."""
    return list(dict.fromkeys(spec.overrides for spec in expand(cfg)))


def check_runs(source: str | Path, overrides: list[tuple[str, ...]]
               ) -> list[tuple[tuple[str, ...], list[Issue]]]:
    """Load the scenario of each override list: those that fail, with their errors, in order,
    until :data:`MAX_ISSUES` errors are found. Where the simulator is imported (this process,
    or a worker of the sweep's cluster)."""
    from acomms_sim.scenario.load import load

    failed: list[tuple[tuple[str, ...], list[Issue]]] = []
    for o in overrides:
        try:
            load(source, o)
        except ScenarioError as exc:
            failed.append((o, list(exc.issues)))
            if sum(len(i) for _, i in failed) >= MAX_ISSUES:
                break
    return failed


def located_run_issues(sweep: SweepFile, failed: list[tuple[tuple[str, ...], list[Issue]]]
                       ) -> list[Issue]:
    """:func:`check_runs`' errors located in the sweep file: at the key of ``grid``, ``zip``
    or ``set`` that gave the bad value, with the run they belong to."""
    cfg, marks, p = sweep.config, sweep.marks, sweep.path
    issues: list[Issue] = []
    for overrides, errors in failed:
        for i in errors:
            key = i.path.split(".")
            section = "grid" if any(i.path.startswith(g) for g in cfg.grid) else (
                "zip" if any(i.path.startswith(z) for z in cfg.zip) else "set")
            owner = next((k for k in (*cfg.grid, *cfg.zip, *cfg.set)
                          if i.path.startswith(k) or k.startswith(".".join(key))), None)
            at = marks.key.get((section, owner)) if owner else None
            line, col = at if at else (1, 1)
            text = i.message.split(" [from --set ")[0]
            msg = f"{text} (in the run with {', '.join(overrides)})"
            issues.append(Issue(str(p), line, col, f"{section}.{owner or i.path}", msg))
        if len(issues) >= MAX_ISSUES:
            break
    return issues


def load_sweep(path: str | Path) -> tuple[SweepConfig, Path]:
    """Read and validate a sweep file; returns it and the base scenario's file.

    Every run's scenario is validated too, so a bad value in ``grid`` is an error here, before
    anything runs, located in the sweep file.
    """
    sweep = read_sweep(path)
    issues = located_run_issues(sweep, check_runs(sweep.source,
                                                  distinct_overrides(sweep.config)))
    if issues:
        raise ScenarioError(issues)
    return sweep.config, sweep.source


SWEEP_FILES = ("sweep.resolved.yaml", "results.csv", "results.parquet")
"""The files a sweep writes into its folder (besides ``runs/``)."""


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"comms": {"pdr": 1}}`` -> ``{"comms.pdr": 1}`` (dicts of causes included), by
    ``pandas.json_normalize``, in the order the figures have in ``d`` (metrics.json's order,
    which json_normalize would change by putting the top-level figures first)."""
    import pandas as pd

    if not d:
        return {}
    rec: dict[str, Any] = {str(k): v for k, v in
                           pd.json_normalize(d, sep=".").to_dict(orient="records")[0].items()}

    def position(key: str) -> tuple[int, ...]:
        node: Any = d
        out = []
        try:
            for part in key.split("."):
                out.append(list(node).index(part))
                node = node[part]
        except (ValueError, TypeError):  # a key with a dot in it: after the others
            return (len(d),)
        return tuple(out)

    return {f"{prefix}{k}": rec[k] for k in sorted(rec, key=position)}


def run_one(source: str, overrides: tuple[str, ...], seed: int, run_dir: str | None
            ) -> dict[str, Any]:
    """One run of a sweep, in a worker: its flattened metrics, or the error that stopped it.

    The run's folder is taken with ``force``: when Dask retries a task whose worker died, the
    retry takes over the folder its first attempt left half written (the dead worker's lock is
    stale by construction, see :mod:`acomms_sim.outdir`); a live duplicate is still refused.
    """
    import warnings

    import acomms_sim

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = acomms_sim.load_scenario(source, list(overrides), seed=seed)
            res = acomms_sim.run(s, run_dir, force=True)
        m = {k: v for k, v in res.metrics.items() if k not in ("schema", "scenario", "seed")}
        return {"status": "ok", "error": None, **flatten(m)}
    except Exception as exc:  # a failed run is a row, not the end of the sweep
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}


JOURNAL = "rows.jsonl"
"""Each finished run's row, one strict-JSON line appended as it arrives (with ``run``, its
index): what an interrupted or killed sweep keeps, and what ``--resume`` reads."""


class SweepMismatchError(ValueError):
    """``resume`` into a folder whose sweep is not the one given."""


class SweepInterrupted(Exception):
    """A sweep stopped by SIGINT/SIGTERM; the finished rows are written. ``done`` rows of
    ``total``."""

    def __init__(self, done: int, total: int) -> None:
        super().__init__(f"{done} of {total} runs finished")
        self.done, self.total = done, total


def _resolved(cfg: SweepConfig, source: Path) -> dict[str, Any]:
    return {**cfg.model_dump(mode="json"), "base_file": str(source)}


def _kept_rows(out_dir: Path, cfg: SweepConfig, source: Path,
               n_runs: int) -> dict[int, dict[str, Any]]:
    """The ``ok`` rows of an earlier attempt of the same sweep in ``out_dir`` (for resume)."""
    import yaml

    resolved = out_dir / "sweep.resolved.yaml"
    from acomms_sim.outdir import LOCK_NAME

    if not any(p.name != LOCK_NAME for p in out_dir.iterdir()):
        return {}  # a new folder: every row is missing
    if not resolved.is_file():
        raise SweepMismatchError(f"{out_dir}: no sweep.resolved.yaml (expected the output "
                                 "folder of an earlier attempt of this sweep to resume)")
    before = yaml.safe_load(resolved.read_text(encoding="utf-8"))
    if before != _resolved(cfg, source):
        changed = sorted(k for k in {*before, *_resolved(cfg, source)}
                         if before.get(k) != _resolved(cfg, source).get(k))
        raise SweepMismatchError(f"{out_dir}: the sweep there differs from this one in "
                                 f"{', '.join(changed)} (expected the same sweep file to "
                                 "resume; run it into a new --out)")
    rows: dict[int, dict[str, Any]] = {}
    journal = out_dir / JOURNAL
    if journal.is_file():
        for line in journal.read_text(encoding="utf-8").splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue  # a line cut short by a kill: that run is run again
            if isinstance(row, dict) and isinstance(row.get("run"), int):
                rows[row["run"]] = row
    elif (out_dir / "results.parquet").is_file():
        import pandas as pd

        table = pd.read_parquet(out_dir / "results.parquet")
        if "run" in table.columns:
            for rec in json.loads(table.to_json(orient="records")):
                rows[int(rec["run"])] = rec
    return {i: r for i, r in rows.items() if r.get("status") == "ok" and 0 <= i < n_runs}


def run_sweep(path: str | Path, out: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, force: bool = False, keep_runs: bool = True,
              resume: bool = False,
              on_result: Callable[[int, int], None] | None = None,
              loaded: tuple[SweepConfig, Path] | None = None,
              check_on_workers: bool = False) -> Path:
    """Run a sweep file and write ``results.csv`` and ``results.parquet`` into ``out``.

    Parameters
    ----------
    path : sweep file
    out : output folder (refused if not empty, unless ``force`` or ``resume``)
    workers : int, optional
        Local cluster size (default: the number of cores).
    scheduler : str, optional
        Address of an existing Dask scheduler to use instead of a local cluster.
    keep_runs : bool
        Write each run's outputs into ``out/runs/NNNNN`` (else in memory only).
    resume : bool
        Keep the ``ok`` rows of an earlier attempt of the same sweep in ``out`` and run only
        the rows that are missing or failed.
    on_result : callable, optional
        ``on_result(done, total)`` after each run (kept rows count as done).
    loaded : (SweepConfig, Path), optional
        What ``load_sweep(path)`` returned, when the caller has validated the sweep already
        (the CLI, to report bad input before it prints anything else): not validated again.
    check_on_workers : bool
        Where local workers fork from the server (:func:`start_worker_server`) and not
        ``resume``: read the sweep file here but let the cluster's workers load every run's
        scenario (the check :func:`load_sweep` makes, the same errors raised here, before the
        output folder is touched or any run starts). The workers import the simulator anyway;
        this process then need not, which takes seconds off the sweep's start
        (docs/performance.md, "Sweeps"). Elsewhere ignored.

    Returns
    -------
    Path
        ``out / "results.parquet"``. A run that failed is a row with ``status`` ``failed``.

    Raises
    ------
    SweepInterrupted
        On SIGINT/SIGTERM (KeyboardInterrupt, or the CLI's own interrupt), after writing the
        finished rows.
    """
    import contextlib

    from acomms_sim.outdir import claim

    forking = scheduler is None and start_worker_server()  # its imports overlap validation
    sweep = (read_sweep(path) if check_on_workers and forking and not resume
             and loaded is None else None)
    if sweep is not None:
        cfg, source = sweep.config, sweep.source
    else:
        cfg, source = loaded if loaded is not None else load_sweep(path)
    with contextlib.ExitStack() as stack:
        client = None
        if sweep is not None:
            client = _client(None, workers, stack)
            _check_on(client, sweep, workers or os.cpu_count() or 1)
        out_dir = Path(out)
        lock = claim(out_dir, force=force or resume,
                     owned=() if resume else (*SWEEP_FILES, JOURNAL))
        try:
            kept = _kept_rows(out_dir, cfg, source, len(expand(cfg))) if resume else {}
            return _run_sweep(cfg, source, out_dir, workers=workers, scheduler=scheduler,
                              keep_runs=keep_runs, kept=kept, on_result=on_result,
                              client=client, stack=stack)
        finally:
            lock.release()


def _check_on(client: Any, sweep: SweepFile, n: int) -> None:
    """:func:`load_sweep`'s validation of every run's scenario, by the cluster's workers (in
    ``n`` parts, in order): the same errors, raised here."""
    todo = distinct_overrides(sweep.config)
    size = -(-len(todo) // n)
    parts = [todo[k:k + size] for k in range(0, len(todo), size)]
    failed = [f for part in client.gather([
        client.submit(check_runs, str(sweep.source), part, pure=False) for part in parts])
        for f in part]
    issues = located_run_issues(sweep, failed)
    if issues:
        raise ScenarioError(issues)


def _client(scheduler: str | None, workers: int | None, stack: Any) -> Any:
    """A Dask client of ``scheduler``, or of a new local cluster, closed by ``stack`` (the
    client first, then the cluster and its start method)."""
    from dask.distributed import Client

    client = Client(scheduler) if scheduler is not None else Client(
        _local_cluster(workers, stack))
    stack.callback(client.close)
    return client


LOCAL_SETTINGS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}
"""Dask settings of a sweep's local cluster, each where the user's configuration leaves Dask's
default: what only a dashboard reads (a local sweep's has none) sampled less or not at all.
The workers' statistical profiler samples the running task's stack every 10 ms (about 4 % of a
worker's CPU on paper-fig5 runs); the event loops' tick check, every 20 ms in the scheduler, each
nanny, worker and the client, only warns of a loop blocked for more than
``distributed.admin.tick.limit`` (3 s, unchanged); the system monitor's CPU and memory samples,
every 0.5 s, feed the dashboard (the nannies' memory limit has its own check, unchanged). An
idle 2-worker cluster's own process went from about 4 % of a core to 2 %."""


def _local_cluster(workers: int | None, stack: Any) -> Any:
    """A local cluster of ``workers`` processes (default: the cores), one thread each, that
    fork from the server of :func:`start_worker_server` (its start method held in ``stack``
    while the cluster lives, so a restarted worker forks too), with :data:`LOCAL_SETTINGS`."""
    import dask
    from dask.distributed import LocalCluster

    defaults = dask.config.merge(*dask.config.defaults)
    stack.enter_context(dask.config.set({
        key: value for key, value in LOCAL_SETTINGS.items()
        if dask.config.get(key) == dask.config.get(key, config=defaults)}))
    if start_worker_server():
        stack.enter_context(dask.config.set(
            {"distributed.worker.multiprocessing-method": "forkserver"}))
    return stack.enter_context(LocalCluster(
        n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
        dashboard_address=None))


def _run_sweep(cfg: SweepConfig, source: Path, out_dir: Path, *, workers: int | None,
               scheduler: str | None, keep_runs: bool, kept: dict[int, dict[str, Any]],
               on_result: Callable[[int, int], None] | None, client: Any,
               stack: Any) -> Path:
    """The runs not in ``kept``, on ``client`` (if None, one made when there are runs to do,
    into ``stack``, which is closed before the results are written)."""
    import yaml
    from dask.distributed import as_completed

    from acomms_sim.outdir import dumps_strict, write_text_atomic

    write_text_atomic(out_dir / "sweep.resolved.yaml",
                      yaml.safe_dump(_resolved(cfg, source), sort_keys=False))
    specs = expand(cfg)
    run_dirs = [str(out_dir / "runs" / f"{s.index:05d}") if keep_runs else None for s in specs]
    rows: dict[int, dict[str, Any]] = dict(kept)
    journal = open(out_dir / JOURNAL, "w", encoding="utf-8")
    for i in sorted(rows):
        journal.write(dumps_strict(rows[i]) + "\n")
    journal.flush()
    todo = [s for s in specs if s.index not in rows]
    if on_result is not None and rows:
        on_result(len(rows), len(specs))
    try:
        if todo:
            if client is None:
                client = _client(scheduler, workers, stack)
            futures = {client.submit(run_one, str(source), s.overrides, s.seed,
                                     run_dirs[s.index], pure=False): s for s in todo}
            # with_results: each row is fetched by Dask's event loop as its run finishes, not
            # by a round trip of this thread's own per future
            for fut, result in as_completed(futures, with_results=True):
                spec = futures[fut]
                row = {**spec.point_values, "seed": spec.seed, **result,
                       "run": spec.index, "run_dir": run_dirs[spec.index]}
                rows[spec.index] = row
                journal.write(dumps_strict(row) + "\n")
                journal.flush()
                if on_result is not None:
                    on_result(len(rows), len(specs))
    except BaseException as exc:
        from acomms_sim.interrupt import Interrupted

        if not isinstance(exc, KeyboardInterrupt | Interrupted):
            raise
        _write_results(cfg, rows, out_dir)
        raise SweepInterrupted(len(rows), len(specs)) from None
    finally:
        journal.close()
        stack.close()  # the client, the local cluster, then the start method
    return _write_results(cfg, rows, out_dir)


def _write_results(cfg: SweepConfig, rows: dict[int, dict[str, Any]], out_dir: Path) -> Path:
    """results.csv and results.parquet from the rows there are (each file appears whole)."""
    import pandas as pd

    from acomms_sim.outdir import atomic_path

    front = [*cfg.varied(), "seed", "status", "error"]
    table = pd.DataFrame([rows[i] for i in sorted(rows)], columns=None if rows else front)
    table = table[[*front, *[c for c in table.columns if c not in front]]]
    with atomic_path(out_dir / "results.csv") as tmp:
        table.to_csv(tmp, index=False)
    with atomic_path(out_dir / "results.parquet") as tmp:
        table.to_parquet(tmp, index=False)
    return out_dir / "results.parquet"


def sweep_plot(folder: str | Path, out: str | Path, x: str, y: str) -> Path:
    """Mean and spread of metric ``y`` against varied key ``x`` (one line per other varied
    value), from a sweep's results."""
    import pandas as pd

    from acomms_sim.analysis.plots import pyplot

    table = pd.read_parquet(Path(folder) / "results.parquet")
    for col in (x, y):
        if col not in table.columns:
            raise KeyError(f"{col!r} is not a column of the results (expected one of: "
                           f"{', '.join(map(str, table.columns))})")
    ok = table[table["status"] == "ok"]
    others = [c for c in _varied_columns(table) if c != x]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    groups: list[tuple[Any, pd.DataFrame]] = (list(ok.groupby(others)) if others
                                              else [("all", ok)])
    for label, g in groups:
        stats = g.groupby(x)[y].agg(["mean", "std", "count"]).reset_index()
        ax.errorbar(stats[x].astype(str) if stats[x].dtype == object else stats[x],
                    stats["mean"], yerr=stats["std"].fillna(0.0), marker="o", capsize=3,
                    label=str(label))
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.grid(alpha=0.3)
    if others:
        ax.legend(title=", ".join(others), fontsize=8)
    ax.set_title(f"{y} against {x} (mean and standard deviation over seeds)")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return Path(out)


def _varied_columns(table: Any) -> list[str]:
    cols = list(table.columns)
    return cols[: cols.index("seed")] if "seed" in cols else []

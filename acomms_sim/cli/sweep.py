"""``acomms-sim sweep``: Monte-Carlo and parameter sweeps on Dask, and their plot."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from acomms_sim.cli.app import app
from acomms_sim.cli.common import EXIT_INTERRUPTED, fail, is_terminal, user_errors

EXIT_RUNS_FAILED = 3
"""`sweep`'s exit code when it finished but some runs failed."""


@app.command("sweep")
def sweep_command(
    target: Annotated[str, typer.Argument(help="A sweep file, or `plot` to plot a sweep's "
                                               "results.", metavar="SWEEP|plot")],
    folder: Annotated[Path | None, typer.Argument(help="With `plot`: the sweep's output "
                                                       "folder.", metavar="[DIR]")] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Output folder (default: "
                                             "runs/sweep-<name>); with `plot`: the PNG.")
                   ] = None,
    workers: Annotated[int | None, typer.Option(help="Local Dask workers (default: cores).",
                                                min=1)] = None,
    scheduler: Annotated[str | None, typer.Option(help="Address of an existing Dask "
                                                       "scheduler (tcp://host:8786).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite a non-empty output "
                                                        "folder.")] = False,
    no_runs: Annotated[bool, typer.Option("--no-runs", help="Keep only the results table, "
                                                            "not each run's outputs.")] = False,
    resume: Annotated[bool, typer.Option("--resume", help="Into the --out of an earlier "
                                         "attempt of this sweep: keep its finished rows, run "
                                         "only the missing or failed ones.")] = False,
    allow_failures: Annotated[bool, typer.Option("--allow-failures", help="Exit 0 even when "
                                                 "some runs failed (their rows say why).")
                              ] = False,
    x: Annotated[str | None, typer.Option("--x", help="With `plot`: the varied key path on "
                                                      "the x axis.")] = None,
    y: Annotated[str | None, typer.Option("--y", help="With `plot`: the metric "
                                                      "(e.g. comms.pdr).")] = None,
) -> None:
    """Run a parameter sweep on Dask (a local cluster, or --scheduler), or plot one.

    `acomms-sim sweep SWEEP [--out DIR] [--workers N] [--scheduler ADDRESS]` writes
    results.csv and results.parquet, one row per run; `acomms-sim sweep plot DIR -o FILE.png
    --x KEY --y METRIC` draws a metric against a varied key.

    Exit codes: 0 every run ok; 3 the sweep finished but some runs failed (their rows say why;
    --allow-failures gives 0); 2 bad input (the sweep file, an output folder that is not empty
    without --force or --resume); 130 interrupted (the finished rows are written: --resume runs
    the rest); 1 internal error.
    """
    if target == "plot":
        _plot(folder, out, x, y)
        return
    if scheduler is None:
        from acomms_sim.worker_server import start_worker_server

        start_worker_server()  # the workers' imports, on another core while this validates
    from acomms_sim.outdir import OutputError
    from acomms_sim.sweep import (
        SweepInterrupted,
        SweepMismatchError,
        expand,
        load_sweep,
        read_sweep,
        run_sweep,
    )

    # on local workers, they load every run's scenario (run_sweep's check_on_workers): this
    # process checks only the sweep file's own schema here and never imports the simulator
    loaded = None
    with user_errors():
        if scheduler is None:
            cfg = read_sweep(target).config
        else:
            loaded = load_sweep(target)
            cfg = loaded[0]
    from acomms_sim.scenario.schema import default_out_dir  # never outside runs/

    out_dir = out if out is not None else default_out_dir(f"sweep-{cfg.name}")
    total = len(expand(cfg))
    progress: Any = None
    task: Any = None
    if is_terminal():
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

        # redrawn twice a second, not rich's default 10: about 0.5 % of a core instead of 2 %,
        # taken from the workers while the runs go (docs/performance.md, "Sweeps")
        progress = Progress("[bold]sweep", BarColumn(), MofNCompleteColumn(),
                            TimeRemainingColumn(), transient=True, refresh_per_second=2)
        progress.start()
        task = progress.add_task("runs", total=total)

    def tick(done: int, n: int) -> None:
        if progress is not None:
            progress.update(task, completed=done)

    try:
        with user_errors():
            path = run_sweep(target, out_dir, workers=workers, scheduler=scheduler,
                             force=force, keep_runs=not no_runs, resume=resume, on_result=tick,
                             loaded=loaded, check_on_workers=scheduler is None)
    except (OutputError, SweepMismatchError) as exc:
        raise fail(f"error: {exc}") from None
    except SweepInterrupted as exc:
        raise fail(f"interrupted: {exc}; the finished rows are in {out_dir / 'results.csv'} "
                   f"(acomms-sim sweep {target} --out {out_dir} --resume runs the rest)",
                   EXIT_INTERRUPTED) from None
    except OSError as exc:
        raise fail(f"error: cannot reach the Dask scheduler or write the results: {exc}"
                   ) from None
    finally:
        if progress is not None:
            progress.stop()
    import pandas as pd

    table = pd.read_parquet(path)
    failed = int((table["status"] != "ok").sum())
    typer.echo(f"{len(table)} runs ({failed} failed) -> {path.parent / 'results.csv'}, {path}")
    if failed and not allow_failures:
        raise fail(f"error: {failed} of {len(table)} runs failed (see the error column; "
                   "--resume runs them again, --allow-failures exits 0)", EXIT_RUNS_FAILED)


def _plot(folder: Path | None, out: Path | None, x: str | None, y: str | None) -> None:
    from acomms_sim.sweep import sweep_plot

    if folder is None or out is None or x is None or y is None:
        raise fail("error: sweep plot needs DIR, -o FILE.png, --x KEY and --y METRIC")
    if not (folder / "results.parquet").is_file():
        raise fail(f"error: {folder}: no results.parquet (expected a sweep's output folder)")
    try:
        sweep_plot(folder, out, x, y)
    except KeyError as exc:
        raise fail(f"error: {exc.args[0]}") from None
    typer.echo(str(out))

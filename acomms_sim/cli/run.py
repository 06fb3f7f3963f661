"""``acomms-sim run``, ``validate`` and ``scenarios``: running and checking scenario files."""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Annotated, Any

import typer

from acomms_sim.cli.app import app
from acomms_sim.cli.common import (
    EXIT_INTERRUPTED,
    Progress,
    StopFlag,
    fail,
    is_terminal,
    print_warnings,
    user_errors,
)


@app.command("run")
def run_command(
    scenario: Annotated[str, typer.Argument(help="A scenario file, or a bundled scenario's "
                                                 "name (see `acomms-sim scenarios`).")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Output folder "
                                             "(default: runs/<scenario name>).")] = None,
    seed: Annotated[int | None, typer.Option(help="Override the scenario's seed.")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="Override a key: --set comms.loss.p=0.2 (repeatable; VALUE is YAML).")
    ] = None,
    duration: Annotated[float | None, typer.Option(help="Override the duration (s).")] = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Write no PNG files.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite a non-empty output "
                                                        "folder.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar or "
                                                              "summary.")] = False,
    force_large: Annotated[bool, typer.Option(
        "--force-large", help="Run even when the expected memory or trace size is too large "
                              "for this machine (refused otherwise, with the estimate).")
    ] = False,
    interactive: Annotated[bool, typer.Option(
        "--interactive", help="Open a live window paced in real time; the arrow keys steer "
                              "the target (speed and heading), space stops it, 1-9 switch an "
                              "agent's transmitter off and on, alt+1-9 its receiver, q quits.")
    ] = False,
    speedup: Annotated[float, typer.Option(help="With --interactive: simulated seconds per "
                                                "wall second.", min=0.01)] = 1.0,
) -> None:
    """Run one scenario and write its output folder (trace.jsonl, metrics.json, ...).

    Exit codes: 0 done; 2 bad input (scenario, --set, an output folder that is not empty
    without --force); 130 interrupted (what was simulated is flushed, metrics.json says
    "interrupted": true); 1 internal error.
    """
    from acomms_sim.runner import OutputError, WorkTooLargeError, run
    from acomms_sim.scenario import load
    from acomms_sim.scenario.schema import default_out_dir

    with user_errors():
        loaded = load(scenario, set_ or [], seed=seed, duration=duration)
    print_warnings(loaded.warnings)
    s = loaded.scenario
    out_dir = out if out is not None else default_out_dir(s.name)
    session = None
    if interactive:
        session = _interactive_session(s, speedup)
    progress = Progress(s.duration, enabled=not quiet and is_terminal() and not interactive)
    with StopFlag() as stop, user_errors(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            results = run(s, out_dir, force=force, on_progress=progress,
                          should_stop=lambda: stop.set, plots=not no_plots,
                          build_options=session.build_options if session else None,
                          driver=session.drive if session else None, force_large=force_large)
        except WorkTooLargeError as exc:
            raise fail(f"error: {scenario}: {exc}") from None
        except OutputError as exc:
            raise fail(f"error: {exc}") from None
        finally:
            progress.close()
    m = results.metrics
    if session is not None:
        # the resolved scenario replays what was steered
        from acomms_sim.outdir import write_text_atomic
        from acomms_sim.scenario import dump_resolved

        write_text_atomic(out_dir / "scenario.resolved.yaml",
                          dump_resolved(session.steered_scenario(results.scenario)))
    finish(m, out_dir, quiet)


def finish(m: dict[str, Any], out_dir: Path, quiet: bool) -> None:
    """End a command that ran a scenario: exit 130 naming the partial outputs if it was
    interrupted, else print the summary (unless ``quiet``)."""
    if m["interrupted"]:
        typer.echo(f"interrupted at t = {m['runtime']['sim_time_s']:.1f} s; partial outputs "
                   f"in {out_dir}", err=True)
        raise typer.Exit(EXIT_INTERRUPTED)
    if not quiet:
        _summary(m, out_dir)


def _interactive_session(s: Any, speedup: float) -> Any:
    """The live window's session, or a clear error when no window can be opened."""
    import os

    import matplotlib

    from acomms_sim.interactive import InteractiveSession
    from acomms_sim.scenario.build import vehicle_ids

    if not vehicle_ids(s):
        raise fail("error: --interactive steers the target of vehicle agents; this scenario has "
                   "only static nodes")
    backend = matplotlib.get_backend().lower()
    headless = backend in ("agg", "pdf", "svg", "ps", "cairo", "template") or (
        os.name == "posix" and not os.environ.get("DISPLAY")
        and not os.environ.get("WAYLAND_DISPLAY") and "macosx" not in backend)
    if headless:
        raise fail(f"error: --interactive needs a display (matplotlib backend {backend!r}, "
                   "no DISPLAY); run without --interactive, or on a desktop")
    return InteractiveSession(s, speedup=speedup)


def _impact_line(out_dir: Path) -> str | None:
    """What the comms cost the estimates: error against age of information."""
    if not (out_dir / "estimates.parquet").is_file():
        return None
    from acomms_sim.analysis.impact import impact_summary

    try:
        imp = impact_summary(out_dir)
    except (FileNotFoundError, ValueError):
        return None
    if not imp.get("samples"):
        return None
    r, slope = imp.get("pearson_r"), imp.get("error_growth_m_per_s")
    return (f"estimation error {_num(imp.get('error_mean_m'))} m mean; against age of "
            f"information r = {_num(r)}, +{_num(slope)} m per s of AoI "
            "(acomms-sim trace impact)")


def _formation_line(f: dict[str, Any]) -> str:
    """``held`` needs both the ring (radial error) and its coverage (largest gap) kept."""
    coverage = f.get("coverage_lost_time_s") or 0.0
    if f["lost"]:
        held = f"LOST for {f['lost_time_s']:.0f} s"
        if coverage:
            held += f" (coverage lost {coverage:.0f} s)"
    else:
        held = "held"
    return (f"{held}; radial error {_num(f['radial_error_mean_m'])} m mean, spacing "
            f"{_num(f['spacing_error_mean_deg'])} deg, largest gap "
            f"+{_num(f.get('gap_error_deg_mean'))} deg over 360/N, {f['collisions']} "
            f"collisions, agreement {_num(f['agreement_fraction'])}")


def _lost_line(c: dict[str, Any]) -> str:
    """Receptions lost by cause, and the packets that never went on air (a silent agent's
    suppressed broadcasts are drops, not lost receptions)."""
    lost = ", ".join(f"{k} {v}" for k, v in c["lost_by_cause"].items()) or "none"
    drops = c.get("drops_by_cause") or {}
    if drops:
        lost += "; never sent: " + ", ".join(f"{k} {v}" for k, v in drops.items())
    return lost


def _summary(m: dict[str, Any], out_dir: Path) -> None:
    c = m["comms"]
    f = m.get("formation")
    lost = _lost_line(c)
    rows = [
        ("scenario", f"{m['scenario']} (seed {m['seed']}, {m['duration_s']:g} s, "
                     f"{m['n_agents']} nodes)"),
        ("packets", f"{c['packets_sent']} sent, {c['receptions']} receptions, "
                    f"{c['delivered']} delivered (PDR {c['pdr']:.3f})"),
        ("lost", lost),
        ("latency / AoI", f"{_num(c['latency_mean_s'])} s mean latency, "
                          f"{_num(c['aoi_mean_s'])} s mean age of information"),
        ("channel", f"{c['channel_utilization']:.3f} utilisation"),
        *([("formation", _formation_line(f))] if f else []),
        *([("comms cost", line)] if (line := _impact_line(out_dir)) else []),
        ("runtime", f"{m['runtime']['wall_s']:.2f} s wall, "
                    f"{m['runtime']['realtime_factor']:.0f}x real time"),
        ("output", str(out_dir)),
    ]
    if is_terminal():
        from rich.console import Console
        from rich.table import Table

        table = Table(show_header=False, box=None)
        for k, v in rows:
            table.add_row(f"[bold]{k}[/bold]", v)
        Console().print(table)
    else:
        for k, v in rows:
            typer.echo(f"{k}: {v}")


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


@app.command("plot")
def plot_command(
    run: Annotated[Path, typer.Argument(help="A run's output folder.")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Folder for the PNGs "
                                             "(default: the run folder).")] = None,
) -> None:
    """Draw a run's figures: trajectories.png, errors.png and comms.png.

    trajectories.png is in the paper's Fig. 4 style (target green, agents blue, silent
    stretches red); errors.png shows the formation and estimation error against time, with
    the dropout windows shaded; comms.png the deliveries per link and the age of information.
    """
    from acomms_sim.analysis.plots import plot_run

    folder = run.parent if run.name == "trace.jsonl" else run
    for needed in ("trace.jsonl", "states.parquet"):
        if not (folder / needed).is_file():
            raise fail(f"error: {folder}: no {needed} (expected a run's output folder)")
    for path in plot_run(folder, out):
        typer.echo(str(path))


@app.command("validate")
def validate_command(
    scenarios: Annotated[list[str], typer.Argument(help="Scenario files or bundled names.")],
) -> None:
    """Check scenario files without running them: `ok` per file, or every error found.

    A schedule file (a CSV, or a YAML list of dropout windows) is checked on its own: its
    windows' shape, not the nodes they name (that needs the scenario that uses it).
    """
    from acomms_sim.runner import WorkTooLargeError, check_work
    from acomms_sim.scenario import ScenarioError, load
    from acomms_sim.scenario.schedule import is_schedule_file, load_schedule

    bad = False
    for name in scenarios:
        try:
            if is_schedule_file(name):
                windows = load_schedule(name)
                typer.echo(f"{name}: ok ({len(windows)} windows)")
                continue
            loaded = load(name)
        except ScenarioError as exc:
            bad = True
            for line in exc.format().splitlines():
                typer.echo(line, err=True)
            continue
        print_warnings(loaded.warnings)
        try:
            check_work(loaded.scenario, Path.cwd())
        except WorkTooLargeError as exc:
            typer.echo(f"warning: {name}: {exc}", err=True)
        typer.echo(f"{name}: ok")
    if bad:
        raise typer.Exit(2)


@app.command("scenarios")
def scenarios_command() -> None:
    """List the bundled scenarios with a one-line description each."""
    import yaml

    from acomms_sim.scenario import bundled_scenarios

    rows = []
    for name, path in bundled_scenarios().items():
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        text = " ".join(str(data.get("description", "")).split())
        first = re.split(r"(?<!Fig)(?<!e\.g)\.\s", text, maxsplit=1)[0].rstrip(".")
        rows.append((name, first + "."))
    if is_terminal():
        from rich.console import Console
        from rich.table import Table

        table = Table("scenario", "description")
        for r in rows:
            table.add_row(*r)
        Console().print(table)
    else:
        for name, text in rows:
            typer.echo(f"{name}\t{text}")

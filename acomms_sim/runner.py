"""Running a scenario end to end: build, attach sinks, simulate, write the output folder.

Lives here: ``run`` (the Python API behind ``acomms-sim run``), ``Results`` and the output-
folder rules of CONTRACT.md (never overwrite a non-empty folder without ``force``; an
interrupted run still leaves a valid trace and a metrics.json saying ``"interrupted": true``).
Not here: parsing the command line (``cli/``) or the models.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from acomms_sim.analysis.metrics import EstimationAccumulator, FormationAccumulator
from acomms_sim.outdir import (
    FolderLock,
    OutputBusyError,
    OutputError,
    OutputExistsError,
    atomic_path,
    claim,
    dumps_strict,
    write_text_atomic,
)
from acomms_sim.scenario.build import build_world
from acomms_sim.scenario.load import check, dump_resolved, load_scenario
from acomms_sim.scenario.schema import Scenario, sound_speed_of
from acomms_sim.trace.sinks import SCHEMA as TRACE_SCHEMA
from acomms_sim.trace.sinks import CommsCounter, JsonlSink, MemorySink
from acomms_sim.trace.tables import (
    ESTIMATE_COLUMNS,
    STATE_COLUMNS,
    TableSink,
    estimate_frame,
)

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["ESTIMATE_COLUMNS", "OUTPUT_FILES", "STATE_COLUMNS", "OutputBusyError", "OutputError",
           "OutputExistsError", "Results", "WorkEstimate", "WorkTooLargeError", "check_work",
           "estimate_work", "prepare_out", "recorded_tables", "run", "table_recorder",
           "trace_header"]

METRICS_SCHEMA = "acomms-sim.metrics/1"
OUTPUT_FILES = ("scenario.resolved.yaml", "trace.jsonl", "metrics.json", "states.parquet",
                "estimates.parquet", "trajectories.png", "errors.png", "comms.png", "states.png")


@dataclass
class Results:
    """What a run produced.

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario (outages expanded into windows).
    metrics : dict
        metrics.json's content.
    out : Path or None
        The output folder, if the run wrote one.
    """

    scenario: Scenario
    metrics: dict[str, Any]
    out: Path | None
    _memory: MemorySink | None = None
    _states: pd.DataFrame | None = None
    _estimates: pd.DataFrame | None = None

    def states(self) -> pd.DataFrame:
        """Sampled states: columns ``t, id, x, y, z, roll, pitch, yaw, u, v, w, p, q, r``."""
        if self._states is not None:
            return self._states
        import pandas as pd

        return pd.read_parquet(self.out / "states.parquet") if self.out else pd.DataFrame()

    def estimates(self) -> pd.DataFrame:
        """Sampled estimates: ``t, observer, subject, x, y, z, var_x, var_y, var_z`` (and the
        error ``err_m`` against the truth and its ``nees``)."""
        if self._estimates is not None:
            return self._estimates
        import pandas as pd

        return pd.read_parquet(self.out / "estimates.parquet") if self.out else pd.DataFrame()

    def trace(self) -> pd.DataFrame:
        """The packet trace, one row per record (tx, rx and drop), in order."""
        import pandas as pd

        if self.out is not None:
            from acomms_sim.trace import read

            return read(self.out / "trace.jsonl")
        assert self._memory is not None
        rows = ([{"ev": "tx", **_asdict(r)} for r in self._memory.txs]
                + [{"ev": "rx", **_asdict(r)} for r in self._memory.rxs]
                + [{"ev": "drop", **_asdict(r)} for r in self._memory.drops])
        df = pd.DataFrame(rows)
        return df.sort_values("t", kind="stable").reset_index(drop=True) if len(df) else df


def _asdict(record: Any) -> dict[str, Any]:
    return {k: getattr(record, k) for k in record.__slots__}


def prepare_out(out: Path, force: bool) -> FolderLock:
    """Create ``out`` and lock it for this run; refuse a non-empty one unless ``force`` (then
    clear our own files), and a folder another live run is writing even with ``force``.

    Returns the held lock (see :mod:`acomms_sim.outdir`); release it when done.
    """
    return claim(out, force=force, owned=OUTPUT_FILES)


class WorkTooLargeError(ValueError):
    """A run whose expected memory or trace size is absurd for this machine (refused unless
    ``force_large``); ``str()`` says the estimate."""


@dataclass(frozen=True)
class WorkEstimate:
    """What a run is expected to cost, from its scenario alone (an upper-bound sketch, not a
    promise: losses, queues and dropouts only lower the counts).

    Attributes
    ----------
    packets : int
        Packets put on air: every node's own-position broadcast, ``duration / period`` each.
    records : int
        Trace records: each packet's tx and one rx per other node.
    trace_bytes : int
        About 190 bytes per record in trace.jsonl.
    state_rows, estimate_rows : int
        states.parquet rows (vehicles and the target, at ``min(output.state_rate,
        control.rate_hz)``), and estimates.parquet rows (each vehicle's estimate of every
        other vehicle, at the same rate).
    memory_bytes : int
        What the run holds until its end. With an output folder the tables are streamed to
        it, so only the static nodes' rows (800 bytes each) and the formation metrics'
        samples (``(v + 3) x 8`` bytes a sample, see
        ``analysis.metrics.FormationAccumulator``). In memory (no output folder), the
        tables (about 800 bytes per state row, 300 per estimate row, measured on the bundled
        paper scenarios) and the records.
    integration_steps : int
        Plant integration steps, ``duration x control.rate_hz x control.substeps``.
    filter_steps : int
        EKF-bank updates: every control step, each vehicle's filter of every other vehicle
        predicts, ``duration x control.rate_hz x v (v - 1)`` for ``v`` vehicles. With the
        packets' receptions this is what a run's wall time grows with (the bank is N^2).
    """

    packets: int
    records: int
    trace_bytes: int
    state_rows: int
    estimate_rows: int
    memory_bytes: int
    integration_steps: int
    filter_steps: int = 0


def estimate_work(s: Scenario, *, in_memory: bool = False) -> WorkEstimate:
    """The expected cost of running ``s`` (see :class:`WorkEstimate`)."""
    from acomms_sim.scenario.build import vehicle_ids

    n = len(s.agents.ids())
    v = len(vehicle_ids(s))
    d = float(s.duration)
    packets = int(n * math.ceil(d / float(s.comms.broadcast_period)))
    records = packets * max(n, 1)
    rate = min(float(s.output.state_rate), float(s.control.rate_hz)) if v else 0.0
    samples = int(d * rate) + 1 if v else 0
    state_rows = samples * (v + 1) if v else 2 * n
    estimate_rows = samples * v * (v - 1)
    if in_memory:
        memory = state_rows * 800 + estimate_rows * 300 + records * 150
    else:
        memory = 2 * (n - v) * 800 + samples * (v + 3) * 8
    steps = int(d * float(s.control.rate_hz) * (s.control.substeps or 1)) if v else 0
    filters = int(d * float(s.control.rate_hz)) * v * (v - 1) if v else 0
    return WorkEstimate(packets, records, records * 190, state_rows, estimate_rows, memory,
                        steps, filters)


MAX_WORK_UNITS = 10**10
"""The most work (EKF-bank updates plus trace records) a run may ask for without
``--force-large``: at the whole loop's best measured cost (docs/performance.md: 3 agents with
``constant_velocity``, 20 Hz, about 250x real time, so some 30,000 filter updates per wall
second) that is about four days of one core. A count, so the check does not depend on how fast
this machine is."""


def _gib(x: float) -> str:
    return f"{x / 2**30:.3g} GiB"


def check_work(s: Scenario, out: Path | None) -> WorkEstimate:
    """Refuse a run this machine cannot hold: memory above half the physical memory, a
    trace larger than the free space where it is written, or more work than
    :data:`MAX_WORK_UNITS` (EKF-bank updates plus trace records).

    Raises
    ------
    WorkTooLargeError
        With the estimate and the way to proceed (``force_large`` / ``--force-large``).
    """
    import os
    import shutil

    est = estimate_work(s, in_memory=out is None)
    problems = []
    try:
        ram = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        ram = 0
    if ram and est.memory_bytes > ram / 2:
        problems.append(f"about {_gib(est.memory_bytes)} of memory ({est.state_rows:,} state "
                        f"rows, {est.estimate_rows:,} estimate rows) where this machine has "
                        f"{_gib(ram)}")
    if out is not None:
        where = out
        while not where.exists() and where != where.parent:
            where = where.parent
        try:
            free = shutil.disk_usage(where).free
        except OSError:
            free = 0
        if free and est.trace_bytes > free:
            problems.append(f"a trace of about {_gib(est.trace_bytes)} ({est.records:,} "
                            f"records) where {where} has {_gib(free)} free")
    work = est.filter_steps + est.records
    if work > MAX_WORK_UNITS:
        problems.append(f"about {work:.3g} units of work ({est.filter_steps:,} EKF-bank updates, "
                        f"{est.records:,} trace records; the limit is {MAX_WORK_UNITS:.0e}, "
                        "days of one core)")
    if problems:
        raise WorkTooLargeError(
            f"this run would need {' and '.join(problems)} (expected a run that fits: shorten "
            "duration, lower output.state_rate or the node count; or pass --force-large to run "
            "it anyway)")
    return est


def trace_header(s: Scenario) -> dict[str, Any]:
    """Line 1 of trace.jsonl after its schema (CONTRACT.md, plus the fields a reader needs to
    interpret the trace on its own: duration, framing, broadcast period, dropout windows)."""
    from acomms_sim.scenario.schedule import window_dicts, windows_of

    c = s.comms
    return {
        "scenario": s.name, "seed": s.seed, "nodes": s.agents.ids(),
        "byte_rate": c.byte_rate, "sound_speed": sound_speed_of(c.sound_speed),
        "duration": s.duration, "header_bytes": c.header_bytes, "preamble_s": c.preamble_s,
        "broadcast_period": c.broadcast_period,
        "dropouts": window_dicts(windows_of(s)),
    }


def run(scenario: Scenario | str | Path, out: str | Path | None = None, *,
        force: bool = False, on_progress: Callable[[float], None] | None = None,
        should_stop: Callable[[], bool] | None = None, plots: bool = False,
        build_options: dict[str, Any] | None = None,
        driver: Callable[[Any], Any] | None = None, force_large: bool = False) -> Results:
    """Run a scenario.

    Parameters
    ----------
    scenario : Scenario, or a path or bundled name
    out : str or Path, optional
        Output folder; None keeps everything in memory.
    force : bool
        Overwrite a non-empty output folder.
    on_progress, should_stop : callable, optional
        See ``World.run``.
    plots : bool
        Also write trajectories.png, errors.png and comms.png into ``out`` (the CLI does,
        unless ``--no-plots``).
    build_options : dict, optional
        Passed to ``scenario.build.build_world`` (``env``, ``target``).
    driver : callable, optional
        ``driver(world) -> RunStats`` runs the world instead of ``World.run`` (the interactive
        mode's window loop).
    force_large : bool
        Run even when :func:`check_work` finds the run too large for this machine.

    Returns
    -------
    Results

    Examples
    --------
    >>> import acomms_sim
    >>> res = acomms_sim.run(acomms_sim.load_scenario("aloha-ring", ["duration=20"]))
    >>> res.metrics["comms"]["receptions"] == 7 * res.metrics["comms"]["packets_sent"]
    True
    """
    if isinstance(scenario, Scenario):
        s = scenario
        check(s)  # a Scenario built in Python has not met the cross-section checks yet
    else:
        s = load_scenario(scenario)
    from acomms_sim.scenario.schedule import resolve_dropouts

    s = resolve_dropouts(s)
    out_dir = Path(out) if out is not None else None
    if not force_large:
        check_work(s, out_dir)
    lock = prepare_out(out_dir, force) if out_dir is not None else None
    try:
        results = _run_into(s, out_dir, on_progress=on_progress, should_stop=should_stop,
                            build_options=build_options, driver=driver)
        if plots and out_dir is not None and not results.metrics["interrupted"]:
            # drawn once the run's world is gone, so that its memory serves the figures
            _plot_atomically(out_dir)
        return results
    finally:
        if lock is not None:
            lock.release()


def _run_into(s: Scenario, out_dir: Path | None, *,
              on_progress: Callable[[float], None] | None,
              should_stop: Callable[[], bool] | None,
              build_options: dict[str, Any] | None,
              driver: Callable[[Any], Any] | None) -> Results:
    """``run`` once the output folder (if any) is held: every file but the streamed trace is
    written under a temporary name and renamed when complete."""
    if out_dir is not None:
        write_text_atomic(out_dir / "scenario.resolved.yaml", dump_resolved(s))
    world = build_world(s, **(build_options or {}))
    counter = CommsCounter(world.nodes, s.duration, header_bytes=s.comms.header_bytes)
    world.hooks.subscribe(counter)
    memory: MemorySink | None = None
    sink: JsonlSink | None = None
    if out_dir is not None:
        sink = JsonlSink(out_dir / "trace.jsonl", trace_header(s))
        world.hooks.subscribe(sink)
        world.tickers.append(sink.tick)
    else:
        memory = MemorySink()
        world.hooks.subscribe(memory)
    recorder = table_recorder(world, s, out_dir)
    try:
        stats = (driver(world) if driver is not None
                 else world.run(on_progress=on_progress, should_stop=should_stop))
    finally:
        try:
            if sink is not None:
                sink.close()
        finally:
            # the tables' footers, also after an interrupt (or an error): valid partial files
            recorder.close(min(world.env.now, s.duration))
    if world.schedule.live:
        s = _record_live_windows(s, world, out_dir)
    formation = estimation = None
    if world.fleet is not None:
        formation = recorder.formation_acc.result()
        if formation is not None:
            estimation = recorder.estimation_acc.result()
    states = estimates = None
    if out_dir is None:
        states, estimates = recorder.tables()
    metrics = {
        "schema": METRICS_SCHEMA, "scenario": s.name, "seed": s.seed,
        "duration_s": float(s.duration), "n_agents": len(world.nodes),
        "interrupted": stats.interrupted,
        "formation": formation, "estimation": estimation,
        "comms": counter.as_dict(),
        "runtime": {"wall_s": stats.wall_s, "realtime_factor": stats.realtime_factor,
                    "events": stats.events, "sim_time_s": stats.sim_time_s,
                    "receptions_per_s": (counter.receptions / stats.wall_s
                                         if stats.wall_s > 0 else None)},
    }
    # Strict JSON: a figure that is undefined (no samples; a non-finite value) is null.
    text = dumps_strict(metrics, indent=2) + "\n"
    metrics = json.loads(text)
    if out_dir is not None:
        write_text_atomic(out_dir / "metrics.json", text)
    return Results(s, metrics, out_dir, memory, states, estimates)


def _record_live_windows(s: Scenario, world: Any, out_dir: Path | None) -> Scenario:
    """The scenario with the windows opened during the run (conditions, keys) as explicit
    windows; with an output folder, scenario.resolved.yaml and the trace header say so too
    (the trace is copied once behind its new first line), so the resolved scenario replays the
    run byte for byte."""
    import shutil

    from acomms_sim.scenario.schedule import with_recorded_windows

    s = with_recorded_windows(s, world.schedule.recorded)
    if out_dir is not None:
        write_text_atomic(out_dir / "scenario.resolved.yaml", dump_resolved(s))
        trace = out_dir / "trace.jsonl"
        with open(trace, "rb") as src, atomic_path(trace) as tmp, open(tmp, "wb") as dst:
            src.readline()
            dst.write((json.dumps({"schema": TRACE_SCHEMA, **trace_header(s)}) + "\n").encode())
            shutil.copyfileobj(src, dst, 1 << 20)
    return s


def _plot_atomically(out_dir: Path) -> None:
    """Draw the run's PNGs into a hidden folder, then rename each into ``out_dir``."""
    import os
    import shutil

    from acomms_sim.analysis.plots import plot_run
    from acomms_sim.outdir import PART_MARK

    scratch = out_dir / f".plots{PART_MARK}{os.getpid()}"
    try:
        for png in plot_run(out_dir, scratch):
            os.replace(png, out_dir / png.name)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def table_recorder(world: Any, s: Scenario, out_dir: Path | None) -> TableSink:
    """The recorder of a run's states and estimates (streamed into ``out_dir``, or kept when
    None), with the metric accumulators of metrics.json, attached to the world's fleet."""
    from acomms_sim.scenario.build import vehicle_ids
    from acomms_sim.scenario.schema import start_positions

    fleet = world.fleet
    moving = set(vehicle_ids(s))
    statics = {node: p for node, p in start_positions(s).items() if node not in moving}
    formation = (FormationAccumulator(len(fleet.ids), s.formation.radius,
                                      collision_distance=s.formation.collision_distance,
                                      gap_tolerance_deg=s.formation.gap_tolerance_deg)
                 if fleet is not None else None)
    recorder = TableSink(fleet.ids if fleet is not None else [], statics, out_dir,
                             formation=formation, estimation=EstimationAccumulator())
    if fleet is not None:
        fleet.recorder.sink = recorder
    return recorder


def recorded_tables(world: Any, s: Scenario) -> tuple[pd.DataFrame, pd.DataFrame]:
    """states and estimates as tables, from a world run with the fleet's default
    ``MemorySink``: the fleet's samples, and each static node at the start and the end of
    what was simulated."""
    import pandas as pd

    from acomms_sim.scenario.build import vehicle_ids
    from acomms_sim.scenario.schema import start_positions

    fleet = world.fleet
    rows = list(fleet.state_rows) if fleet is not None else []
    moving = set(vehicle_ids(s))
    end = min(world.env.now, s.duration)
    for node, p in start_positions(s).items():
        if node not in moving:
            rows += [(t, node, *p, *[0.0] * 9, *[float("nan")] * 4)
                     for t in sorted({0.0, float(end)})]
    states = pd.DataFrame(rows, columns=STATE_COLUMNS)
    states = states.sort_values(["t", "id"], kind="stable").reset_index(drop=True)
    states["id"] = states["id"].astype("category")
    return states, estimate_frame(fleet.estimate_blocks if fleet is not None else [])

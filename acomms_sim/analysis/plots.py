"""The run figures: trajectories.png (the paper's Fig. 4 style), errors.png, comms.png and, for a
run with one vehicle, states.png (the paper's Fig. 3 style).

Lives here: ``plot_run`` and one function per figure, each reading a run's output folder
(``states.parquet``, ``estimates.parquet``, ``trace.jsonl``). matplotlib is imported inside the
functions (Agg backend), so ``import acomms_sim`` never loads it. Not here: the packet-level
figures (``trace_plots.py``: timeline, link graph, impact, replay), or reading and thinning
the figures' data (``plot_data.py``).

The files are read a batch at a time and every line thinned to what its figure can show (per
time bin its first and last samples and each plotted column's extremes, ``plot_data``), so
drawing a run takes memory that does not grow with its length: an hour of 24 agents (0.9 M
state rows, 20 M estimate rows) draws in about as much as ten minutes.

Every agent keeps one colour in every figure (``agent_colours``: a qualitative palette without
the target's green and the silence's red), so a line can be followed from one figure to the
next.

- **trajectories.png**: the target's path in green and each agent's in its colour, seen from
  above; dots along every path at the same times (every ``time_step(duration)`` s, labelled on
  the target's path) so that where each was at a moment can be read off; a silent stretch (a tx
  dropout window) stays in the agent's colour, dashed over a red halo, with its start and end
  marked and labelled with the time; circles mark the starts, triangles the ends.
- **errors.png**: each agent's radial error against time on a linear axis, with the lost
  threshold (0.5 x radius) labelled with its value; the estimation error of every
  observer-subject pair on a log axis with numbered ticks, coloured by the agent estimated;
  the dropout windows as bars along the top, in each silent agent's colour.
- **comms.png**: one row per receiver: the deliveries from each sender per second, one lane per
  sender (the packets binned by the time their position was generated, so a sender that
  broadcasts every period P reaches at most 1/P per second, the full lane), and the largest
  age of the receiver's newest information about each sender in each window (log axis).
- **states.png**: the vehicle's states against time: position with its set-point, the 2 %
  bands and the settling time; depth change; roll, pitch, yaw; body velocities.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from acomms_sim.analysis.plot_data import (
    BINS,
    SettlingTime,
    Thinner,
    Unwrap,
    codes,
    comms_windows,
    last_time,
    table_batches,
    table_ids,
    table_rows,
    whole_times,
)

AGENT_COLOURS = ("#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22",
                 "#7f7f7f", "#393b79", "#ad494a")
"""tab10 without its green and red (the target's and the silence's), then two darker ones;
beyond ten agents the colours repeat."""
TARGET_GREEN = "#2ca02c"
SILENT_RED = "#d62728"


def agent_colours(agents: list[str]) -> dict[str, str]:
    """Each agent's colour, by its position in the run's node list."""
    return {a: AGENT_COLOURS[k % len(AGENT_COLOURS)] for k, a in enumerate(agents)}


def time_step(duration: float) -> float:
    """The spacing of the time marks: the smallest of 1, 2, 5 x 10^k s that gives at most ten
    marks over ``duration`` (50 s for a 400 s run)."""
    if duration <= 0:
        return 1.0
    k = np.floor(np.log10(duration / 10.0))
    for m in (1.0, 2.0, 5.0, 10.0):
        step = float(m * 10.0**k)
        if duration / step <= 10.0 + 1e-9:
            return step
    return float(10.0 ** (k + 1))


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend, imported on first use (the
    one way the package's file-writing plots get matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


_plt = pyplot


def _header(run: Path) -> dict[str, Any]:
    with open(run / "trace.jsonl", encoding="utf-8") as fh:
        return dict(json.loads(fh.readline()))


def _tx_windows(header: dict[str, Any], node: str) -> list[tuple[float, float]]:
    end = float(header.get("duration", np.inf))
    return [(float(w["start"]), float(w["end"]) if w.get("end") is not None else end)
            for w in header.get("dropouts", [])
            if w.get("node") == node and (w.get("mode") or "tx") in ("tx", "both")]


def _at(s: pd.DataFrame, t: float) -> tuple[float, float]:
    """Position of a path (rows sorted by t) at time ``t``, interpolated."""
    tt = s["t"].to_numpy()
    return (float(np.interp(t, tt, s["x"].to_numpy())), float(np.interp(t, tt, s["y"].to_numpy())))


def _save(plt: Any, fig: Any, out: str | os.PathLike[str], dpi: int) -> None:
    """Write and close a figure, the layout's renderer let go first: Agg keeps one
    canvas-sized renderer (``tight_layout``'s, at the figure's dpi), and saving at another
    dpi makes a second one, both alive at once (22 and 27 MB for comms.png of 24 agents)."""
    _forget_renderer(fig)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)


_LABEL_BOX = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.7}


def _span(run: Path, header: dict[str, Any]) -> tuple[float, float]:
    """The time axis of a run's series: 0 to the last time of states.parquet (the duration
    when it has no rows)."""
    t_end = last_time(run / "states.parquet")
    return 0.0, float(t_end if t_end is not None else header.get("duration", 0.0))


def _thinned_states(path: Path, columns: list[str], *, span: tuple[float, float],
                    keep_at: Any = (), bins: int = BINS) -> dict[str, pd.DataFrame]:
    """Each id's rows of states.parquet (``t`` and ``columns``), read a batch at a time and
    thinned to what a figure shows (``plot_data.thin_indices``), in time order; the ids in
    order of first appearance."""
    names: dict[str, int] = {}
    thin = Thinner(span, bins=bins, keep_at=keep_at, columns=len(columns))
    for batch in table_batches(path, ["t", "id", *columns]):
        ids = batch["id"].to_numpy()
        for a in pd.unique(ids):
            names.setdefault(str(a), len(names))
        thin.add(batch["t"].to_numpy(), batch[columns].to_numpy(dtype=float),
                 pd.Series(ids).map(names).to_numpy(dtype=np.int64))
    series = thin.series()
    return {a: pd.DataFrame(series[k], columns=["t", *columns]) for a, k in names.items()
            if k in series}


def plot_trajectories(run: str | os.PathLike[str], out: str | os.PathLike[str]) -> Path:
    """The paths of the target and the agents, seen from above, with time marks.

    states.parquet is read a batch at a time and each path thinned to what the figure shows
    (``plot_data``), keeping the samples on either side of every time mark and of every
    silence's start and end."""
    run = Path(run)
    plt = _plt()
    header = _header(run)
    span = _span(run, header)
    t_end = span[1]
    step = time_step(float(header.get("duration", t_end)) or t_end)
    marks = np.arange(step, t_end + 1e-9, step)
    windows = [w for n in header.get("nodes", []) for w in _tx_windows(header, n)]
    paths = _thinned_states(run / "states.parquet", ["x", "y"], span=span,
                            keep_at=[*marks, *[t for w in windows for t in w]])
    fig, ax = plt.subplots(figsize=(8.5, 7.5))
    tgt = paths.get("target", pd.DataFrame(columns=["t", "x", "y"]))
    if len(tgt):
        still = float(np.ptp(tgt[["x", "y"]].to_numpy(), axis=0).max()) < 1.0
        ax.plot(tgt.x, tgt.y, color=TARGET_GREEN, lw=2.6, zorder=3,
                label="target (still)" if still else "target")
        ax.plot(tgt.x.iloc[0], tgt.y.iloc[0], "o", color=TARGET_GREEN, ms=7, zorder=4)
        pts = np.array([_at(tgt, m) for m in marks]).reshape(-1, 2)
        ax.plot(pts[:, 0], pts[:, 1], "o", color=TARGET_GREEN, mec="k", mew=0.6, ms=5,
                zorder=5)
        groups: list[list[Any]] = []  # [first mark, last mark, x, y]: where it stays put,
        for m, (px, py) in zip(marks, pts, strict=True):  # one label "150-400 s"
            if groups and np.hypot(px - groups[-1][2], py - groups[-1][3]) < 1.0:
                groups[-1][1] = m
            else:
                groups.append([m, m, px, py])
        for m0, m1, px, py in ([] if still else groups):
            text = f"{m0:g} s" if m0 == m1 else f"{m0:g}-{m1:g} s"
            ax.annotate(text, (px, py), xytext=(5, -10), textcoords="offset points",
                        fontsize=7, color="#1a5e1f", zorder=6, bbox=_LABEL_BOX)
    agents = [a for a in header.get("nodes", []) if a in paths]
    colours = agent_colours(agents)
    for a in agents:
        s = paths[a]
        colour = colours[a]
        ax.plot(s.x, s.y, color=colour, lw=1.3, label=a, zorder=2)
        ax.plot(s.x.iloc[0], s.y.iloc[0], "o", color=colour, ms=6, zorder=4)
        ax.plot(s.x.iloc[-1], s.y.iloc[-1], "^", color=colour, ms=8, mec="k", mew=0.5,
                zorder=4)
        pts = np.array([_at(s, m) for m in marks]).reshape(-1, 2)
        ax.plot(pts[:, 0], pts[:, 1], "o", color=colour, mec="white", mew=0.6, ms=4.5,
                zorder=4)
        for t0, t1 in _tx_windows(header, a):
            sel = s[(s.t >= t0) & (s.t <= t1)]
            if not len(sel):
                continue
            ax.plot(sel.x, sel.y, color=SILENT_RED, lw=6, alpha=0.18, solid_capstyle="round",
                    zorder=1)
            ax.plot(sel.x, sel.y, color="white", lw=1.3, zorder=2)
            ax.plot(sel.x, sel.y, "--", color=colour, lw=1.3, zorder=2)
            for tm, marker, word in ((t0, "X", "silent"), (t1, "P", "back")):
                if tm > float(s.t.iloc[-1]) + 1e-9 or (word == "back" and tm >= t_end - 1e-9):
                    continue
                px, py = _at(s, tm)
                ax.plot(px, py, marker, color=colour, mec=SILENT_RED, mew=1.2, ms=9, zorder=5)
                ax.annotate(f"{a} {word} {tm:g} s", (px, py), xytext=(6, 4),
                            textcoords="offset points", fontsize=7, color=colour, zorder=6,
                            bbox=_LABEL_BOX)
    from matplotlib.lines import Line2D

    handles, _ = ax.get_legend_handles_labels()
    if any(_tx_windows(header, a) for a in agents):
        handles += [
            Line2D([], [], color="k", ls="--", lw=1.3, label="silent (tx dropout): dashed"),
            Line2D([], [], color=SILENT_RED, lw=6, alpha=0.18, label="  over a red halo"),
            Line2D([], [], ls="", marker="X", color="w", mec=SILENT_RED, mew=1.2, ms=9,
                   label="silence starts"),
            Line2D([], [], ls="", marker="P", color="w", mec=SILENT_RED, mew=1.2, ms=9,
                   label="silence ends")]
    handles += [
        Line2D([], [], ls="", marker="o", color="grey", mec="white", ms=5,
               label=f"every {step:g} s"),
        Line2D([], [], ls="", marker="^", color="grey", ms=7, label="end")]
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(f"{header.get('scenario', run.name)}: paths seen from above\n"
                 f"(dots every {step:g} s, at the same times on every path)")
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    fig.tight_layout()
    _save(plt, fig, out, dpi=120)
    return Path(out)


ERROR_BINS = 500
"""Time bins of each observer-subject pair's line in errors.png (a bin of about 2 of the
estimation panel's 900 pixel columns at 120 dpi): a 24-agent run has 552 such lines, at most
2,000 points each, as many for ten minutes of 10 Hz estimates as for an hour."""
_PAIR = 1 << 20  # pair key = observer * _PAIR + subject

SETTLING_BAND = 0.02
"""The settling band: each of x and y within 2 % of its own step (``vehicle info``'s
definition, ``acomms_sim.agent.vehicle_info.settling_time``)."""


def _vehicles(run: Path, header: dict[str, Any]) -> list[str]:
    """The agents that are vehicles: those with a recorded set-point (static nodes have none),
    in the header's order (states.parquet read a batch at a time)."""
    ids, with_ref = table_ids(run / "states.parquet")
    return [a for a in header.get("nodes", []) if a in ids and a in with_ref]


def step_settling(s: pd.DataFrame) -> tuple[np.ndarray, float] | None:
    """The (x, y) set-point and settling time of a run whose set-point never moves.

    Parameters
    ----------
    s : pandas.DataFrame
        One agent's rows of ``states.parquet``, sorted by ``t``, with ``ref_x`` and ``ref_y``.

    Returns
    -------
    (ndarray, float) or None
        The set-point (2,), m, and the first sample time after which x and y stay within
        ``SETTLING_BAND`` of their steps from the start (inf if they leave it at the end);
        None if the run recorded no set-point or it moved by more than 1 mm.
    """
    from acomms_sim.agent.vehicle_info import settling_time

    if "ref_x" not in s.columns or s["ref_x"].isna().all():
        return None
    ref = s[["ref_x", "ref_y"]].to_numpy()
    if np.ptp(ref, axis=0).max() > 1e-3:
        return None
    xy = s[["x", "y"]].to_numpy()
    ts = settling_time(s["t"].to_numpy(), xy, xy[0], ref[-1], axes=(0, 1), band=SETTLING_BAND)
    return ref[-1], ts


_ANGLES = ("roll", "pitch", "yaw")


def _one_vehicle(path: Path, agent: str, *, span: tuple[float, float]) -> pd.DataFrame:
    """One agent's rows of states.parquet, read a batch at a time, its angles unwrapped
    (``numpy.unwrap`` across the batches) and every column thinned to what states.png
    shows."""
    import pyarrow.parquet as pq

    with pq.ParquetFile(path) as pf:
        names = pf.schema_arrow.names
    cols = ["x", "y", "z", *_ANGLES, "u", "v", "w", *[c for c in ("ref_x", "ref_y")
                                                      if c in names]]
    thin = Thinner(span, columns=len(cols))
    unwrap = {c: Unwrap() for c in _ANGLES}
    for batch in table_batches(path, ["t", "id", *cols]):
        mine = batch[batch["id"].to_numpy() == agent]
        for c in _ANGLES:
            mine = mine.assign(**{c: unwrap[c](mine[c].to_numpy())})
        thin.add(mine["t"].to_numpy(), mine[cols].to_numpy(dtype=float))
    rows = thin.series().get(0, np.zeros((0, 1 + len(cols))))
    return pd.DataFrame(rows, columns=["t", *cols])


def _step_settling(path: Path, agent: str, s: pd.DataFrame
                   ) -> tuple[np.ndarray, float] | None:
    """``step_settling`` of ``agent`` with its settling time from every sample of
    states.parquet (read a batch at a time); ``s``: its thinned rows (first and last rows,
    and each set-point's extremes, kept)."""
    if "ref_x" not in s.columns or s["ref_x"].isna().all() or not len(s):
        return None
    ref = s[["ref_x", "ref_y"]].to_numpy()
    if np.ptp(ref, axis=0).max() > 1e-3:
        return None
    settle = SettlingTime(s[["x", "y"]].to_numpy()[0], ref[-1], SETTLING_BAND)
    for batch in table_batches(path, ["t", "id", "x", "y"]):
        mine = batch[batch["id"].to_numpy() == agent]
        settle.add(mine["t"].to_numpy(), mine[["x", "y"]].to_numpy())
    return ref[-1], settle.value()


def plot_states(run: str | os.PathLike[str], out: str | os.PathLike[str],
                agent: str | None = None) -> Path:
    """One vehicle's states against time, as in the paper's Fig. 3 (the LQR step).

    Four panels: x and y with their set-points, the 2 % bands and the settling time (when the
    set-point never moves, see ``step_settling``); the depth change from the start, in mm, with
    its largest excursion; roll, pitch and yaw; the body velocities u, v, w. states.parquet is
    read a batch at a time and each line thinned to what the figure shows (``plot_data``).
    """
    run = Path(run)
    plt = _plt()
    header = _header(run)
    path = run / "states.parquet"
    if agent is None:
        vehicles = _vehicles(run, header)
        if not vehicles:
            raise ValueError(f"{run}: no vehicle in states.parquet")
        agent = vehicles[0]
    s = _one_vehicle(path, agent, span=_span(run, header))
    t = s["t"].to_numpy()
    step = _step_settling(path, agent, s)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    ax = axes[0, 0]
    for col, colour in (("x", "C0"), ("y", "C1")):
        ax.plot(t, s[col], color=colour, lw=1.6,
                label=f"{col} ({'east' if col == 'x' else 'north'})")
        if "ref_x" in s.columns:
            ax.plot(t, s[f"ref_{col}"], color=colour, lw=0.9, ls="--", label=f"{col} set-point")
    if step is not None:
        ref, ts = step
        x0 = s[["x", "y"]].to_numpy()[0]
        for i, colour in ((0, "C0"), (1, "C1")):
            tol = SETTLING_BAND * abs(ref[i] - x0[i])
            ax.axhspan(ref[i] - tol, ref[i] + tol, color=colour, alpha=0.15, lw=0)
        if np.isfinite(ts):
            for a in axes.flat:
                a.axvline(ts, color="k", lw=0.9, ls=":")
            ax.annotate(f"settled at {ts:.2f} s\n(x, y within 2 % of their steps)",
                        xy=(ts, 0.5 * (ref[0] + ref[1])), xytext=(8, 0),
                        textcoords="offset points", fontsize=8, va="center")
    ax.set_ylabel("position (m)")
    ax.set_title("Position (2 % bands shaded)")
    ax.legend(loc="lower right", fontsize=8)
    ax = axes[0, 1]
    dz = (s["z"].to_numpy() - s["z"].iloc[0]) * 1e3
    ax.plot(t, dz, color="C2", lw=1.4)
    ax.axhline(0.0, color="k", lw=0.6)
    k = int(np.argmax(np.abs(dz)))
    ax.plot(t[k], dz[k], "o", color="C2", ms=5)
    ax.annotate(f"{dz[k]:+.2f} mm at {t[k]:.1f} s", xy=(t[k], dz[k]), xytext=(8, 0),
                textcoords="offset points", fontsize=8, va="center")
    ax.set_ylabel("depth change z - z(0) (mm, up +)")
    ax.set_title(f"Depth (start z = {s['z'].iloc[0]:g} m): temporary change, returns")
    ax = axes[1, 0]
    for col, colour in (("roll", "C3"), ("pitch", "C4"), ("yaw", "C5")):
        ax.plot(t, np.degrees(s[col].to_numpy()), color=colour, lw=1.2, label=col)  # unwrapped
    ax.set_ylabel("angle (deg)")
    ax.set_title("Attitude")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("t (s)")
    ax = axes[1, 1]
    for col, colour in (("u", "C0"), ("v", "C1"), ("w", "C2")):
        ax.plot(t, s[col], color=colour, lw=1.2, label=col)
    ax.set_ylabel("body velocity (m/s)")
    ax.set_title("Velocities (u surge, v sway, w heave)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("t (s)")
    for a in axes.flat:
        a.grid(alpha=0.3)
    where = ""
    if step is not None:
        x0 = s[["x", "y"]].to_numpy()[0]
        where = (f": from ({x0[0]:g}, {x0[1]:g}) to the set-point "
                 f"({step[0][0]:.3g}, {step[0][1]:.3g})")
    fig.suptitle(f"{header.get('scenario', run.name)}: {agent}'s states{where}")
    fig.tight_layout()
    _save(plt, fig, out, dpi=120)
    return Path(out)


def _dropout_bars(ax: Any, header: dict[str, Any], colours: dict[str, str],
                  hearing: str | None = None) -> None:
    """Each node's dropout windows as a bar along the top of ``ax``, in the node's colour,
    labelled ``auv3 silent`` (tx), ``deaf`` (rx) or ``off`` (both), over a faint shading.
    ``hearing``: the panel is about what this node receives, so its own tx silences (which do
    not stop it hearing) are left out."""
    from matplotlib.transforms import blended_transform_factory

    end = float(header.get("duration", 0.0))
    trans = blended_transform_factory(ax.transData, ax.transAxes)
    rows: list[str] = []
    for w in header.get("dropouts", []):
        node, mode = w.get("node"), w.get("mode") or "tx"
        if node is None or (node == hearing and mode == "tx"):
            continue
        if node not in rows:
            rows.append(node)
        y = 0.975 - 0.05 * rows.index(node)
        t1 = float(w["end"]) if w.get("end") is not None else end
        colour = colours.get(node, "k")
        ax.plot([w["start"], t1], [y, y], color=colour, lw=3.5, transform=trans,
                solid_capstyle="butt", clip_on=False)
        ax.axvspan(w["start"], t1, color=colour, alpha=0.05, lw=0)
        word = {"tx": "silent", "rx": "deaf", "both": "off"}[mode]
        ax.text(w["start"], y - 0.012, f" {node} {word}", transform=trans, fontsize=6.5,
                color=colour, va="top")


def window_edges(duration: float, window_s: float) -> np.ndarray:
    """Edges of consecutive ``window_s`` windows covering ``[0, duration]``; the last one is
    cut at ``duration`` (so a rate over it is not diluted)."""
    edges = np.arange(0.0, duration + window_s - 1e-9, window_s)
    if len(edges) < 2:
        edges = np.array([0.0, max(duration, window_s)])
    edges[-1] = min(edges[-1], max(duration, edges[-2] + 1e-9))
    return edges


def delivered_per_s(t_gen: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Deliveries per second in each window, counted by the time each delivered position was
    *generated*: a window of n periods P holds exactly n generation times of a periodic
    sender, so it scores at most 1/P. Counted by arrival time, or even by time on air (a TDMA
    frame shorter than the period makes the wait for the slot vary), 11 broadcasts of a 1 s
    period can fall in a 10 s window."""
    counts, _ = np.histogram(t_gen, bins=edges)
    return np.asarray(counts / np.diff(edges), dtype=float)


def age_of_information(rx_t: np.ndarray, gen_t: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The receiver's age of information about one sender at each time of ``grid``: ``t``
    minus the newest generation time among the deliveries received by ``t`` (0 before the
    first: the start counts as fresh, as in ``trace_summary.aoi_curve``)."""
    order = np.argsort(rx_t, kind="stable")
    r, newest = np.asarray(rx_t, float)[order], np.maximum.accumulate(
        np.asarray(gen_t, float)[order]) if len(rx_t) else np.zeros(0)
    k = np.searchsorted(r, grid, side="right")
    fresh = np.where(k > 0, newest[np.maximum(k - 1, 0)] if len(newest) else 0.0, 0.0)
    return grid - fresh


def _radial_errors(path: Path, radius: float, *, span: tuple[float, float]
                   ) -> tuple[dict[str, np.ndarray], list[str], set[str]]:
    """Each agent's radial error ``|distance to the target - radius|`` at the times the
    target has a row, thinned (``plot_data``): agent -> rows (t, error); with the ids of
    states.parquet and those with a set-point. Read a batch at a time, a sample's rows
    together (``whole_times``)."""
    names: dict[str, int] = {}
    with_ref: set[str] = set()
    thin = Thinner(span)
    for batch in whole_times(table_batches(path, ["t", "id", "x", "y", "z", "ref_x"])):
        ids = batch["id"].to_numpy()
        for a in pd.unique(ids):
            names.setdefault(str(a), len(names))
        with_ref.update(str(a) for a in pd.unique(ids[batch["ref_x"].notna().to_numpy()]))
        t = batch["t"].to_numpy()
        xyz = batch[["x", "y", "z"]].to_numpy(dtype=float)
        is_tgt = ids == "target"
        tt, txyz = t[is_tgt], xyz[is_tgt]
        rest = np.flatnonzero(~is_tgt)
        k = np.minimum(np.searchsorted(tt, t[rest]), max(len(tt) - 1, 0))
        if len(tt):
            rest, k = rest[tt[k] == t[rest]], k[tt[k] == t[rest]]
        else:
            rest, k = rest[:0], k[:0]
        d = np.linalg.norm(xyz[rest] - txyz[k], axis=1)
        thin.add(t[rest], np.abs(d - radius),
                 pd.Series(ids[rest]).map(names).to_numpy(dtype=np.int64))
    series = thin.series()
    return ({a: series[k] for a, k in names.items() if k in series}, list(names),
            with_ref)


def _pair_errors(path: Path, *, span: tuple[float, float]
                 ) -> dict[tuple[str, str], np.ndarray]:
    """Each observer-subject pair's estimation error (``err_m``) from estimates.parquet, read
    a batch at a time and thinned (``plot_data``): (observer, subject) -> rows (t, err_m)."""
    if not path.is_file():
        return {}
    names: dict[str, int] = {}
    thin = Thinner(span, bins=ERROR_BINS)
    for batch in table_batches(path, ["t", "observer", "subject", "err_m"], strings=False):
        key = codes(batch["observer"], names) * _PAIR + codes(batch["subject"], names)
        thin.add(batch["t"].to_numpy(), batch["err_m"].to_numpy(dtype=float), key)
    who = {k: a for a, k in names.items()}
    return {(who[k // _PAIR], who[k % _PAIR]): rows for k, rows in thin.series().items()}


def plot_errors(run: str | os.PathLike[str], out: str | os.PathLike[str], *,
                radius: float | None = None) -> Path:
    """Radial error per agent, and estimation error per observer-subject pair, against time."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    run = Path(run)
    plt = _plt()
    header = _header(run)
    if radius is None:
        import yaml

        resolved = yaml.safe_load((run / "scenario.resolved.yaml").read_text(encoding="utf-8"))
        radius = float(resolved["formation"]["radius"])
    span = _span(run, header)
    radial, ids, with_ref = _radial_errors(run / "states.parquet", float(radius), span=span)
    pair_errors = _pair_errors(run / "estimates.parquet", span=span)
    release_memory()  # the table reader's buffers, before the figure's
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 8), sharex=True)
    agents = [a for a in header.get("nodes", []) if a in ids]
    colours = agent_colours(agents)
    for a in [a for a in agents if a in with_ref]:
        r = radial.get(a, np.zeros((0, 2)))
        ax1.plot(r[:, 0], r[:, 1], color=colours[a], lw=1.0, label=a)
    lost = 0.5 * radius
    ax1.axhline(lost, color="k", ls="--", lw=0.9)
    ax1.text(0.005, lost, f"radial lost threshold: 0.5 x radius = {lost:g} m, for 10 s in a row",
             transform=ax1.get_yaxis_transform(), fontsize=8, va="bottom", bbox=_LABEL_BOX)
    ax1.set_ylabel("radial error |distance to target - radius| (m)")
    ax1.set_ylim(0.0, max(1.25 * lost, ax1.get_ylim()[1]) * 1.12)
    ax1.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax1.grid(alpha=0.3)
    many = len(pair_errors) > 8
    seen: set[str] = set()
    rank = {a: k for k, a in enumerate(agents)}
    floor = 0.05  # m: errors below 5 cm are drawn at 5 cm
    for (obs, subj), g in sorted(pair_errors.items(), key=lambda kv: (rank.get(kv[0][1], 0),
                                                                      rank.get(kv[0][0], 0))):
        colour = colours.get(str(subj), "k")
        if many:  # one legend entry per agent estimated; its observers share its colour
            label = f"estimates of {subj}" if subj not in seen else None
            seen.add(str(subj))
            style = "-"
        else:  # few pairs: each named, the observer told apart by the line style
            label = f"{obs}'s estimate of {subj}"
            style = ("-", "--", ":", "-.")[rank.get(str(obs), 0) % 4]
        ax2.plot(g[:, 0], np.maximum(g[:, 1], floor), lw=0.8, color=colour, label=label,
                 alpha=0.85, ls=style)
    ax2.set_ylabel("estimation error (m, log scale)")
    ax2.set_yscale("log")
    ax2.set_ylim(floor, ax2.get_ylim()[1] * 12)  # a decade above the data for the bars
    ax2.yaxis.set_major_locator(LogLocator(base=10.0))
    ax2.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax2.set_xlabel("t (s)")
    ax2.grid(alpha=0.3)
    if pair_errors:
        title = "colour: agent estimated\n(a line per observer)" if many else None
        ax2.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), title=title,
                   title_fontsize=7)
    for ax in (ax1, ax2):
        _dropout_bars(ax, header, colours)
    ax1.set_title(f"{header.get('scenario', run.name)}: formation and estimation error")
    fig.tight_layout()
    _save(plt, fig, out, dpi=120)
    return Path(out)


def plot_comms(run: str | os.PathLike[str], out: str | os.PathLike[str], *,
               window_s: float = 10.0) -> Path:
    """Per receiver: the deliveries from each sender per second, in one lane per sender, and
    the largest age of its information about each sender in each window, against time.

    The trace is read a batch at a time and the windows' counts and ages accumulated as it
    goes (``plot_data.CommsWindows``). The figure has two axes per receiver (48 for 24
    agents, each with its ticks and a legend: 110-120 MB drawn whole), so its rows are made,
    measured or drawn, and let go one at a time (``_RowByRow``): the same PNG as the whole
    figure laid out with ``tight_layout`` and saved, pixel for pixel."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    from acomms_sim.trace.read import read_batches

    run = Path(run)
    plt = _plt()
    header = _header(run)
    if header.get("duration") is not None:
        duration = float(header["duration"])
    else:  # the last record's time
        duration = max((float(b["t"].max()) for b in read_batches(run, columns=("t",))
                        if len(b)), default=0.0)
    nodes = [str(n) for n in header.get("nodes", [])]
    colours = agent_colours(nodes)
    period = float(header["broadcast_period"]) if header.get("broadcast_period") else None
    ceiling = 1.0 / period if period else 1.0
    if period:  # whole periods per window, so that a periodic sender fills its lane exactly
        window_s = period * max(1, round(window_s / period))
    edges = window_edges(duration, window_s)
    heard = comms_windows(run, nodes, edges, per_window=20)  # 20 age samples per window
    release_memory()  # the trace reader's buffers, before the figure's
    receivers = heard.receivers() or nodes[:1]
    fig = plt.figure(figsize=(12, 1.9 * len(receivers) + 1.4))
    grid = fig.add_gridspec(len(receivers), 2)
    lane_h = 0.8
    full = f"one per {period:g} s broadcast" if period else "1 per s"

    def make_row(row: int) -> list[Any]:
        """Row ``row``'s two axes, as ``plt.subplots(n, 2, sharex=True)`` would have them
        once drawn (the inner rows' x tick labels hidden, the x range set on each)."""
        dst = receivers[row]
        ax1, ax2 = fig.add_subplot(grid[row, 0]), fig.add_subplot(grid[row, 1])
        for ax in (ax1, ax2):  # what sharex=True does (Axes._label_outer_xaxis)
            if row > 0:
                ax.xaxis.set_tick_params(which="both", labeltop=False)
            if row < len(receivers) - 1:
                ax.xaxis.set_tick_params(which="both", labelbottom=False)
                ax.xaxis.offsetText.set_visible(False)
        senders = [n for n in nodes if n != dst]
        for lane, src in enumerate(senders):
            rate = heard.rate(dst, src)
            base = len(senders) - 1 - lane
            ax1.fill_between(edges, base, base + lane_h * np.append(rate, rate[-1]) / ceiling,
                             step="post", color=colours[src], alpha=0.75, lw=0)
            ax1.plot([0, edges[-1]], [base + lane_h] * 2, color="k", ls=":", lw=0.6)
            if heard.any_reception(dst, src):
                peak = heard.age_peak(dst, src)
                ax2.step(edges, np.maximum(np.append(peak, peak[-1]), 0.1), where="post",
                         color=colours[src], lw=2.6 - 1.6 * lane / max(1, len(senders) - 1),
                         label=src)
        ax1.set_yticks([len(senders) - 1 - k + lane_h / 2 for k in range(len(senders))],
                       senders, fontsize=7)
        ax1.set_ylim(-0.1, len(senders))
        ax1.set_ylabel(f"received by {dst}\nfrom", fontsize=8)
        ax2.set_yscale("log")
        ax2.set_ylim(0.5, max(10.0, duration) * 12)  # a decade above the data for the bars
        ax2.yaxis.set_major_locator(LogLocator(base=10.0))
        ax2.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax2.set_ylabel(f"age of {dst}'s news\nof each sender (s)", fontsize=8)
        if heard.any_reception(dst):
            ax2.legend(fontsize=6.5, loc="center left", title="sender", title_fontsize=6.5,
                       bbox_to_anchor=(1.0, 0.5))
        else:
            ax1.text(0.5, 0.5, "no receptions", transform=ax1.transAxes, ha="center")
        ax1.grid(alpha=0.3, axis="x")
        ax2.grid(alpha=0.3)
        _dropout_bars(ax2, header, colours, hearing=dst)
        if row == len(receivers) - 1:
            ax1.set_xlabel("t (s)")
            ax2.set_xlabel("t (s)")
        for ax in (ax1, ax2):
            ax.set_xlim(0.0, edges[-1])
        if row == 0:
            ax1.set_title(f"deliveries per s, by generation time, {window_s:g} s windows\n"
                          f"(one lane per sender; a full lane, dotted, = {full})", fontsize=9)
            ax2.set_title(f"largest age of the newest position received, per {window_s:g} s"
                          "\n(log scale; grows while a sender is silent)", fontsize=9)
        return [ax1, ax2]

    fig.suptitle(f"{header.get('scenario', run.name)}: what each agent hears")
    rows = _RowByRow(fig, make_row, len(receivers))
    rows.tight_layout()
    rows.save(plt, out, dpi=110)
    return Path(out)


ROW_BY_ROW = True
"""comms.png's rows made, measured and drawn one at a time (``_RowByRow``); False makes the
whole figure at once, as before (the same PNG, byte for byte: tested)."""


class _RowByRow:
    """A figure of many rows of axes made, measured or drawn, and let go one row at a time,
    so that only one row's artists (its ticks, labels and legends) are alive at once.

    ``make_row(k)`` adds row k's axes to ``fig`` (from one ``GridSpec``) with everything on
    them; it must give the same axes each time it is called. ``tight_layout`` finds the
    subplot parameters ``fig.tight_layout()`` would with every row present: matplotlib's own
    computation (``matplotlib._tight_layout.get_tight_layout_figure``), fed each axes' tight
    box as measured with only its row present (what it measures of an axes depends on that
    axes alone). ``save`` writes the PNG with ``Figure.savefig``, the figure's drawing done
    as ``Figure.draw`` does it (its background, its axes in order, then its other artists
    by z-order), a row at a time. Without ``matplotlib._tight_layout`` (a private module),
    the figure is made whole and laid out as usual."""

    def __init__(self, fig: Any, make_row: Any, n: int) -> None:
        self.fig, self.make_row, self.n = fig, make_row, n
        import importlib

        try:
            tight: Any = importlib.import_module("matplotlib._tight_layout")
        except ImportError:  # pragma: no cover - a matplotlib without it: the whole figure
            tight = None
        self._layout: Any = (getattr(tight, "get_tight_layout_figure", None)
                             if ROW_BY_ROW else None)
        if self._layout is None:
            for k in range(n):
                make_row(k)

    def tight_layout(self) -> None:
        """``fig.tight_layout()`` as with every row present (nothing when it would not
        apply: matplotlib warns, as then)."""
        from contextlib import nullcontext

        from matplotlib import artist

        fig = self.fig
        if self._layout is None:
            fig.tight_layout()
            return
        # text is measured at the figure's dpi whatever the canvas' size: a 1-pixel canvas
        # measures what the figure-sized one would (22 MB at 100 dpi for 24 agents)
        from matplotlib.backends.backend_agg import RendererAgg

        renderer = RendererAgg(1, 1, fig.dpi)
        boxes: list[_Measured] = []
        specs = []
        with getattr(renderer, "_draw_disabled", nullcontext)():
            for k in range(self.n):
                axes = self.make_row(k)
                for ax in axes:
                    boxes.append(_Measured(artist._get_tightbbox_for_layout_only(  # type: ignore[attr-defined]
                        ax, renderer), ax.get_visible()))
                    specs.append(ax.get_subplotspec().get_topmost_subplotspec())
                for ax in axes:
                    fig.delaxes(ax)
                del axes, ax
            kwargs = self._layout(fig, boxes, specs, renderer, pad=1.08, h_pad=None,
                                  w_pad=None, rect=(0, 0, 1, 1))
        if kwargs:
            fig.subplots_adjust(**kwargs)

    def save(self, plt: Any, out: str | os.PathLike[str], dpi: int) -> None:
        """Write the PNG (``Figure.savefig`` at ``dpi``), drawing a row at a time, and close
        the figure."""
        fig = self.fig
        if self._layout is not None:
            setattr(fig, "draw", self._draw)  # noqa: B010 (the instance's own draw)
        _save(plt, fig, out, dpi)

    def _draw(self, renderer: Any) -> None:
        """``Figure.draw`` with the rows made, drawn and removed in turn."""
        import gc

        fig = self.fig
        rest = sorted((a for a in fig.get_children() if a is not fig.patch
                       and a not in fig.axes and not a.get_animated()),
                      key=lambda a: a.get_zorder())
        renderer.open_group("figure", gid=fig.get_gid())
        fig.patch.draw(renderer)
        for a in [a for a in rest if a.get_zorder() < 0]:
            a.draw(renderer)
        for k in range(self.n):
            axes = self.make_row(k)
            for ax in axes:
                ax.apply_aspect()
            for ax in axes:
                ax.draw(renderer)
            for ax in axes:
                fig.delaxes(ax)
            del axes, ax
            gc.collect(1)
        for a in [a for a in rest if a.get_zorder() >= 0]:
            a.draw(renderer)
        renderer.close_group("figure")
        fig.stale = False


class _Measured:
    """An axes as ``matplotlib._tight_layout`` reads it: its tight box, measured earlier."""

    def __init__(self, box: Any, visible: bool) -> None:
        self.box, self.visible = box, visible

    def get_visible(self) -> bool:
        return self.visible

    def get_tightbbox(self, renderer: Any = None, **_: Any) -> Any:
        return self.box


def _forget_renderer(fig: Any) -> None:
    """Let go of the canvas-sized renderer Agg keeps (the layout's, at the figure's dpi), so
    that saving at another dpi does not hold two (22 and 27 MB for comms.png of 24 agents)."""
    canvas = fig.canvas
    if getattr(canvas, "_lastKey", None) is not None and hasattr(canvas, "renderer"):
        del canvas.renderer
        canvas._lastKey = None


def plot_dropouts(windows: list[dict[str, Any]], nodes: list[str], duration: float,
                  out: str | os.PathLike[str], title: str = "") -> Path:
    """A Gantt chart of a dropout schedule: one row per node (and per directed link that has
    windows), a bar per window, hatched by mode."""
    plt = _plt()
    rows = list(nodes) + sorted({f"{w['link'][0]}->{w['link'][1]}" for w in windows
                                 if w.get("link")})
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(rows) + 1.4))
    hatch = {"tx": "///", "rx": "\\\\", "both": "xxx", None: ""}
    colour = {"tx": SILENT_RED, "rx": "#e08a1e", "both": "#8b1a1a", None: "#6b6b6b"}
    for w in windows:
        row = w["node"] if w.get("node") else f"{w['link'][0]}->{w['link'][1]}"
        end = w["end"] if w.get("end") is not None else duration
        mode = w.get("mode") if w.get("node") else None
        ax.barh(rows.index(row), end - w["start"], left=w["start"], height=0.6,
                color=colour[mode], alpha=0.7, hatch=hatch[mode], edgecolor="k", lw=0.5)
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=colour[m], hatch=hatch[m], alpha=0.7, edgecolor="k",
                     label="link down" if m is None else f"node {m}")
               for m in ("tx", "rx", "both", None)]
    ax.set_yticks(range(len(rows)), rows)
    ax.invert_yaxis()
    ax.set_xlim(0, duration)
    ax.set_xlabel("t (s)")
    ax.set_title(title or "dropout schedule")
    ax.grid(axis="x", alpha=0.3)
    ax.legend(handles=handles, fontsize=7, ncol=4, loc="upper center",
              bbox_to_anchor=(0.5, -0.25))
    fig.tight_layout()
    _save(plt, fig, out, dpi=120)
    return Path(out)


def plot_run(run: str | os.PathLike[str], out_dir: str | os.PathLike[str] | None = None
             ) -> list[Path]:
    """Every figure a run supports, into ``out_dir`` (default: the run folder).

    The tables and the trace are read a batch at a time and each series thinned to what a
    figure shows (``plot_data``), so memory does not grow with the run's length."""
    run = Path(run)
    dest = Path(out_dir) if out_dir is not None else run
    dest.mkdir(parents=True, exist_ok=True)
    release_memory()
    made = [plot_trajectories(run, dest / "trajectories.png")]
    release_memory()
    if len(_vehicles(run, _header(run))) == 1:
        made.append(plot_states(run, dest / "states.png"))
        release_memory()
    est = run / "estimates.parquet"
    if est.is_file() and table_rows(est):
        made.append(plot_errors(run, dest / "errors.png"))
        release_memory()
    made.append(plot_comms(run, dest / "comms.png"))
    release_memory()
    return made


def release_memory() -> None:
    """Collect garbage and hand the free pages of arrow's memory pool and of the C heap back to
    the system (glibc's ``malloc_trim``, where there is one), so that one figure's peak does
    not stack on the freed but still resident memory of the one before (or of the run)."""
    import ctypes
    import gc

    import pyarrow as pa

    gc.collect()
    pa.default_memory_pool().release_unused()  # arrow's own pool (the tables' writers')
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (AttributeError, OSError):  # not glibc
        pass

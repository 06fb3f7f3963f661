"""Pictures of a packet trace: the timeline, the link graph, the impact plot, the replay.

Lives here: :func:`timeline`, :func:`graph_plot`, :func:`impact_plot` and :func:`animate`,
each writing one file, and the small pure helpers that prepare their data. This is the only
module of the trace tools that uses matplotlib, and it imports it inside the functions (with
the Agg backend), so importing this module stays cheap. Not here: the figures themselves
(:mod:`acomms_sim.analysis.trace_summary`, :mod:`acomms_sim.analysis.impact`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from acomms_sim.analysis.trace_summary import (
    graph_connectivity,
    link_graph,
    node_ids,
    run_duration,
)
from acomms_sim.trace.read import concat, read_batches, read_header, run_dir, trace_path

if TYPE_CHECKING:
    import networkx as nx

FATES: dict[str, tuple[str, tuple[str, ...]]] = {
    "delivered": ("#2ca02c", ("delivered",)),
    "collision": ("#d62728", ("collision",)),
    "half-duplex": ("#ff7f0e", ("half_duplex",)),
    "dropout / link down": ("#9467bd", ("rx_dropout", "tx_dropout", "link_down")),
    "random / burst loss": ("#8c564b", ("random_loss", "burst_loss")),
    "range / SNR": ("#17becf", ("range", "snr")),
    "other": ("#7f7f7f", ()),
}
"""Reception categories of the timeline: label -> (colour, causes)."""

TX_COLOUR = "#1f3b73"
_MODE_HATCH = {"tx": "///", "rx": "\\\\\\", "both": "xxx", None: "..."}


def fate(outcome: Any, cause: Any) -> str:
    """The :data:`FATES` label of a reception."""
    if outcome == "delivered":
        return "delivered"
    for label, (_, causes) in FATES.items():
        if cause in causes:
            return label
    return "other"


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _ensure_parent(out: str | os.PathLike[str]) -> Path:
    path = Path(out)
    if path.parent and not path.parent.exists():
        raise FileNotFoundError(f"{path.parent}: no such folder for the output file")
    return path


def load_window(run_or_path: str | os.PathLike[str], t0: float | None, t1: float | None,
                columns: Sequence[str] | None = None, margin_s: float = 0.0) -> pd.DataFrame:
    """The records relevant to ``[t0, t1]``, read in batches (memory stays bounded).

    Keeps records with ``t0 - margin_s <= t <= t1 + margin_s``; a tx bar or reception that
    overlaps the window ends within the margin if the margin covers the longest airtime plus
    delay, which callers choose.
    """
    lo = -math.inf if t0 is None else t0 - margin_s
    hi = math.inf if t1 is None else t1 + margin_s
    parts = []
    for batch in read_batches(run_or_path, columns=columns):
        t = batch["t"].to_numpy()
        if t.size and (t[-1] < lo or t[0] > hi):
            if t[0] > hi:
                break
            continue
        parts.append(batch[(t >= lo) & (t <= hi)])
    if not parts:
        from acomms_sim.trace.read import read

        return read(run_or_path, columns=columns).iloc[0:0]
    return concat(parts)


def _window_of(header: Mapping[str, Any], records: pd.DataFrame, t0: float | None,
               t1: float | None) -> tuple[float, float]:
    lo = 0.0 if t0 is None else float(t0)
    hi = float(t1) if t1 is not None else max(run_duration(header, records),
                                              float(records["t"].max()) if len(records) else 0.0)
    return lo, hi if hi > lo else lo + 1.0


def timeline(run_or_path: str | os.PathLike[str], out: str | os.PathLike[str], *,
             t0: float | None = None, t1: float | None = None, dpi: int = 130) -> Path:
    """Draw the per-node timeline of a trace (``acomms-sim trace timeline``).

    One row per node: its transmissions as bars of their airtime (upper half), each reception
    at that node as a bar from first to last bit coloured by its fate (lower half: delivered,
    collision, half-duplex, dropout, random/burst loss, range/SNR), drops as crosses and the
    dropout windows of the header hatched (tx ``///``, rx ``\\\\\\``, both ``xxx``, a link's
    ``...`` on its receiver's row). With a long window, where bars would be under a few
    pixels, receptions become ticks.

    Parameters
    ----------
    run_or_path : str or Path
        A run folder or a trace.
    out : str or Path
        The image (its suffix picks the format).
    t0, t1 : float, optional
        s, the window; default the whole run.

    Returns
    -------
    Path
        ``out``.
    """
    plt = _pyplot()
    from matplotlib.patches import Patch

    path = trace_path(run_or_path)
    out_path = _ensure_parent(out)
    header = read_header(path)
    margin = 30.0
    records = load_window(path, t0, t1, margin_s=margin)
    lo, hi = _window_of(header, records, t0, t1)
    nodes = node_ids(records, header)
    row = {n: i for i, n in enumerate(nodes)}
    fig_w = 12.0
    fig, ax = plt.subplots(figsize=(fig_w, 2.0 + 0.55 * max(len(nodes), 1)))
    px_per_s = fig_w * 0.8 * dpi / (hi - lo)

    # Dropout windows first, under everything.
    used_modes = set()
    for d in header.get("dropouts") or []:
        start = float(d.get("start", 0.0))
        end = hi if d.get("end") is None else float(d["end"])
        if end < lo or start > hi:
            continue
        if d.get("node") is not None and d["node"] in row:
            y, h, mode = row[d["node"]] - 0.45, 0.9, d.get("mode") or "tx"
        elif d.get("link") is not None and d["link"][1] in row:
            y, h, mode = row[d["link"][1]] + 0.02, 0.43, None
            ax.text(max(start, lo), y + h, f" link {d['link'][0]}->{d['link'][1]} down",
                    fontsize=7, va="bottom", color="#555555", clip_on=True)
        else:
            y, h, mode = -0.5, len(nodes), d.get("mode") or "tx"
        used_modes.add(mode)
        ax.add_patch(plt.Rectangle((start, y), end - start, h, facecolor="#dddddd",
                                   edgecolor="#999999", hatch=_MODE_HATCH.get(mode, "..."),
                                   linewidth=0.0, alpha=0.6, zorder=0))

    tx = records[records["ev"] == "tx"]
    tx = tx[(tx["t_end"] >= lo) & (tx["t"] <= hi)]
    for name, g in tx.groupby(tx["src"].astype(object), sort=False):
        spans = list(zip(g["t"], g["t_end"] - g["t"], strict=True))
        ax.broken_barh(spans, (row[name] - 0.4, 0.36), facecolors=TX_COLOUR, zorder=2)
        if len(spans) and np.median([w for _, w in spans]) * px_per_s < 2:
            ax.plot(g["t"], np.full(len(g), row[name] - 0.22), "|", color=TX_COLOUR,
                    markersize=9, zorder=2)

    rx = records[records["ev"] == "rx"]
    rx = rx[(rx["t"] >= lo) & (rx["t_start"] <= hi)]
    fates = [fate(o, c) for o, c in zip(rx["outcome"].astype(object), rx["cause"].astype(object),
                                        strict=True)]
    rx = rx.assign(fate=fates)
    present = []
    for label, (colour, _) in FATES.items():
        g = rx[rx["fate"] == label]
        if not len(g):
            continue
        present.append(label)
        ys = g["dst"].astype(object).map(row).to_numpy(dtype=float)
        widths = (g["t"] - g["t_start"]).to_numpy()
        thin = np.median(widths) * px_per_s < 2
        if thin:
            ax.plot(g["t"], ys + 0.22, "|", color=colour, markersize=9, zorder=3)
        else:
            for y in np.unique(ys):
                sel = ys == y
                ax.broken_barh(list(zip(g["t_start"].to_numpy()[sel], widths[sel],
                                        strict=True)), (y + 0.06, 0.32), facecolors=colour,
                               edgecolor="white", linewidth=0.4, alpha=0.85, zorder=3)

    drops = records[(records["ev"] == "drop") & (records["t"] >= lo) & (records["t"] <= hi)]
    if len(drops):
        ys = drops["src"].astype(object).map(row).to_numpy(dtype=float)
        ax.plot(drops["t"], ys - 0.22, "x", color="black", markersize=6, zorder=4)

    ax.set_yticks(range(len(nodes)), nodes)
    ax.set_ylim(len(nodes) - 0.5, -0.5)
    ax.set_xlim(lo, hi)
    ax.set_xlabel("time (s)")
    ax.grid(axis="x", color="#eeeeee", zorder=-1)
    ax.set_axisbelow(True)
    title = f"{header.get('scenario', 'trace')} (seed {header.get('seed')}): packets, " \
            f"{lo:g} to {hi:g} s"
    ax.set_title(title, loc="left", fontsize=10)
    handles = [Patch(facecolor=TX_COLOUR, label="transmission (airtime)")]
    handles += [Patch(facecolor=FATES[k][0], label=f"received: {k}" if k == "delivered"
                      else f"lost: {k}") for k in present]
    if len(drops):
        handles.append(plt.Line2D([], [], marker="x", color="black", linestyle="",
                                  label="dropped before air"))
    names = {"tx": "tx dropout", "rx": "rx dropout", "both": "tx+rx dropout", None: "link down"}
    handles += [Patch(facecolor="#dddddd", edgecolor="#999999", hatch=_MODE_HATCH[m],
                      label=names[m]) for m in ("tx", "rx", "both", None) if m in used_modes]
    fig_h = fig.get_size_inches()[1]
    rows = math.ceil(len(handles) / 5)
    legend_h = (0.08 + 0.2 * rows) / fig_h
    fig.legend(handles=handles, loc="lower center", ncol=min(5, len(handles)), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0.0, legend_h, 1.0, 1.0))
    fig.savefig(out_path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out_path


def _mean_positions(folder: Path, nodes: Sequence[str], t0: float,
                    t1: float) -> dict[str, tuple[float, float]] | None:
    """Mean (x, y) of each node (and the target) over ``[t0, t1]`` from states.parquet, read
    a batch at a time (sums and counts per id; a node without a sample in the window sits at
    its sample nearest the window's middle)."""
    from acomms_sim.analysis.plot_data import table_batches

    path = folder / "states.parquet"
    if not path.is_file():
        return None
    sums: dict[str, list[float]] = {}  # id -> [sum x, sum y, count]
    nearest: dict[str, tuple[float, float, float]] = {}  # id -> (|t - mid|, x, y)
    mid = (t0 + t1) / 2
    for batch in table_batches(path, ["t", "id", "x", "y"]):
        ids = batch["id"].to_numpy()
        t = batch["t"].to_numpy(dtype=float)
        x, y = batch["x"].to_numpy(dtype=float), batch["y"].to_numpy(dtype=float)
        inside = (t >= t0) & (t <= t1)
        gap = np.abs(t - mid)
        for name in pd.unique(ids):
            mine = ids == name
            acc = sums.setdefault(str(name), [0.0, 0.0, 0.0])
            w = mine & inside
            acc[0] += float(x[w].sum())
            acc[1] += float(y[w].sum())
            acc[2] += float(w.sum())
            k = int(np.flatnonzero(mine)[np.argmin(gap[mine])])
            if str(name) not in nearest or gap[k] < nearest[str(name)][0]:
                nearest[str(name)] = (float(gap[k]), float(x[k]), float(y[k]))
    out = {name: ((sx / n, sy / n) if n else nearest[name][1:])
           for name, (sx, sy, n) in sums.items()}
    if not all(n in out for n in nodes):
        return None
    return out


def graph_window(header: Mapping[str, Any], *, at: float | None = None,
                 window: tuple[float, float] | None = None,
                 k_periods: float = 3.0) -> tuple[float, float]:
    """The ``[t0, t1]`` of ``trace graph``: ``window``, or the k periods up to ``at``, or all."""
    if window is not None:
        return float(window[0]), float(window[1])
    if at is not None:
        span = k_periods * float(header.get("broadcast_period") or 1.0)
        return max(0.0, float(at) - span), float(at)
    return 0.0, float(header.get("duration") or math.inf)


def graph_plot(run_or_path: str | os.PathLike[str], out: str | os.PathLike[str], *,
               at: float | None = None, window: tuple[float, float] | None = None,
               k_periods: float = 3.0, labels: bool | None = None, layout: str = "auto",
               dpi: int = 130) -> tuple[Path, nx.DiGraph]:
    """Draw the link graph over a window, edges weighted and coloured by PDR.

    Nodes sit at their mean position over the window when the run folder has
    states.parquet (the target as a star), else on a circle. Each directed link with
    receptions in the window is an arrow whose width and colour give its PDR, labelled
    ``PDR (delivered/receptions)``; nodes that sent nothing in the window are grey.

    Parameters
    ----------
    at : float, optional
        s: the window is the ``k_periods`` broadcast periods up to ``at``.
    window : (float, float), optional
        s: the window ``[A, B]``. Default (neither): the whole run.
    labels : bool, optional
        Label edges with their PDR; default only up to 30 edges (6 nodes).
    layout : {"auto", "positions", "circle"}
        Where nodes go: their mean positions (needs states.parquet), on a circle, or (auto)
        positions unless two nodes would sit closer than a fifth of the formation's extent.

    Returns
    -------
    (Path, networkx.DiGraph)
        ``out`` and the graph (:func:`acomms_sim.analysis.trace_summary.link_graph`).
    """
    import networkx as nx

    plt = _pyplot()
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    path = trace_path(run_or_path)
    out_path = _ensure_parent(out)
    header = read_header(path)
    t0, t1 = graph_window(header, at=at, window=window, k_periods=k_periods)
    records = load_window(path, t0, t1,
                          columns=("t", "ev", "pkt", "src", "dst", "outcome", "cause"))
    if not math.isfinite(t1):
        t1 = run_duration(header, records)
    g = link_graph(records, header, t0=t0, t1=t1)
    nodes = node_ids(records, header)
    if layout not in ("auto", "positions", "circle"):
        raise ValueError(f"layout: {layout!r} is not one of auto, positions, circle")
    pos_xy = None if layout == "circle" else _mean_positions(run_dir(path), nodes, t0, t1)
    if pos_xy is not None and layout == "auto" and len(nodes) > 1:
        pts = np.array([pos_xy[n] for n in nodes])
        gaps = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
        extent = float(gaps.max())
        gaps[np.diag_indices(len(nodes))] = np.inf
        if extent > 0 and float(gaps.min()) < 0.2 * extent:
            pos_xy = None
    fig, ax = plt.subplots(figsize=(8.0, 7.0))
    if pos_xy is not None:
        pos = {n: pos_xy[n] for n in g.nodes}
        pts = np.array(list(pos_xy.values()))
        span = max(float(np.ptp(pts[:, 0])), float(np.ptp(pts[:, 1])), 10.0)
        mid = (pts.max(axis=0) + pts.min(axis=0)) / 2
        ax.set_xlim(mid[0] - 0.65 * span, mid[0] + 0.65 * span)
        ax.set_ylim(mid[1] - 0.65 * span, mid[1] + 0.65 * span)
        if "target" in pos_xy:
            ax.plot(*pos_xy["target"], marker="*", color="#444444", markersize=14,
                    linestyle="", label="target")
            ax.legend(loc="lower right", fontsize=8, frameon=False)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x east (m)")
        ax.set_ylabel("y north (m)")
    else:
        pos = nx.circular_layout(sorted(g.nodes, key=nodes.index))
        ax.set_axis_off()
    cmap = colormaps["RdYlGn"]
    norm = Normalize(0.0, 1.0)
    silent = [n for n, d in g.nodes(data=True) if d.get("tx", 0) == 0]
    nx.draw_networkx_nodes(g, pos, ax=ax, node_size=700,
                           node_color=["#bbbbbb" if n in silent else "#c6dbef" for n in g.nodes],
                           edgecolors="#333333")
    nx.draw_networkx_labels(g, pos, ax=ax, font_size=9)
    edges = list(g.edges(data=True))
    if edges:
        style = "arc3,rad=0.15"
        many = len(edges) > 30  # beyond 6 nodes, labels would hide the graph
        nx.draw_networkx_edges(
            g, pos, ax=ax, edgelist=[(s, d) for s, d, _ in edges],
            width=[(0.6 + 2.4 * e["pdr"]) if many else (1.0 + 5.0 * e["pdr"])
                   for _, _, e in edges],
            edge_color=[cmap(norm(e["pdr"])) for _, _, e in edges],
            style=["dashed" if e["delivered"] == 0 else "solid" for _, _, e in edges],
            alpha=0.75 if many else 1.0, arrows=True, arrowstyle="-|>",
            arrowsize=10 if many else 16, node_size=700, connectionstyle=style)
        if not many if labels is None else labels:
            nx.draw_networkx_edge_labels(
                g, pos, ax=ax, connectionstyle=style, font_size=7, label_pos=0.25,
                edge_labels={(s, d): f"{e['pdr']:.2f} ({e['delivered']}/{e['receptions']})"
                             for s, d, e in edges},
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                      "alpha": 0.8})
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=norm)
    fig.colorbar(sm, ax=ax, shrink=0.7, label="PDR")
    conn, strong = graph_connectivity(g)
    verdict = f"connected: {'yes' if conn else 'no'}, strongly: {'yes' if strong else 'no'}"
    ax.set_title(f"{header.get('scenario', 'trace')}: links over [{t0:g}, {t1:g}] s "
                 f"({verdict})", fontsize=10, loc="left")
    fig.tight_layout()
    fig.savefig(out_path, dpi=dpi)
    plt.close(fig)
    return out_path, g


def impact_plot(run: str | os.PathLike[str], out: str | os.PathLike[str], *,
                dpi: int = 130) -> Path:
    """Plot estimation error against age of information (``acomms-sim trace impact -o``).

    Three panels: every estimate sample's error against its AoI, with the mean per AoI bin;
    the error just before against just after each delivered packet (below the diagonal: the
    packet helped); and, for the pair with the oldest information, error and AoI over time.
    """
    from acomms_sim.analysis.impact import (
        error_vs_aoi,
        estimation_errors,
        impact_summary,
        load_run_tables,
        update_effects,
    )
    from acomms_sim.trace.read import read

    plt = _pyplot()
    path = trace_path(run)
    out_path = _ensure_parent(out)
    header = read_header(path)
    states, estimates = load_run_tables(path.parent)
    records = read(path, columns=("t", "ev", "pkt", "src", "dst", "t_gen", "outcome"))
    errors = estimation_errors(states, estimates)
    samples = error_vs_aoi(records, errors)
    effects = update_effects(records, errors)
    s = impact_summary(run)

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    if len(samples) > 20000:
        ax.hexbin(samples["aoi_s"], samples["error_m"], gridsize=60, bins="log", cmap="Blues")
    else:
        ax.scatter(samples["aoi_s"], samples["error_m"], s=4, alpha=0.3, color="#1f77b4",
                   label="estimate samples")
    if s["by_aoi"]:
        mid = [(b["aoi_lo_s"] + b["aoi_hi_s"]) / 2 for b in s["by_aoi"]]
        ax.plot(mid, [b["error_mean_m"] for b in s["by_aoi"]], "o-", color="#d62728",
                label="mean per AoI bin")
    ax.set_xlabel("age of information (s)")
    ax.set_ylabel("estimation error (m)")
    r = s["pearson_r"]
    ax.set_title(f"error vs AoI: Pearson r = {r:.2f}" if r is not None else "error vs AoI",
                 fontsize=10, loc="left")
    ax.legend(fontsize=8, frameon=False)

    ax = axes[1]
    ok = effects.dropna(subset=["error_before_m", "error_after_m"])
    if len(ok):
        ax.scatter(ok["error_before_m"], ok["error_after_m"], s=6, alpha=0.4, color="#2ca02c")
        top = float(np.nanmax(ok[["error_before_m", "error_after_m"]].to_numpy()))
        low = max(float(np.nanmin(ok[["error_before_m", "error_after_m"]].to_numpy())), 1e-3)
        ax.plot([low, top], [low, top], color="#777777", linewidth=1, linestyle="--",
                label="no change")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.legend(fontsize=8, frameon=False, loc="upper left")
    ax.set_xlabel("error just before the packet (m)")
    ax.set_ylabel("error just after (m)")
    red = s["error_reduction_mean_m"]
    ax.set_title(f"{len(ok)} delivered packets: mean reduction "
                 f"{red:.2f} m" if red is not None else "delivered packets", fontsize=10,
                 loc="left")

    ax = axes[2]
    if len(samples):
        worst: Any = samples.groupby(["observer", "subject"])["aoi_s"].max().idxmax()
        pair = samples[(samples["observer"] == worst[0]) & (samples["subject"] == worst[1])]
        ax.plot(pair["t"], pair["error_m"], color="#1f77b4", label="error (m)")
        ax.set_ylabel("estimation error (m)", color="#1f77b4")
        ax2 = ax.twinx()
        ax2.plot(pair["t"], pair["aoi_s"], color="#ff7f0e", linewidth=0.9, label="AoI (s)")
        ax2.set_ylabel("age of information (s)", color="#ff7f0e")
        ax.set_title(f"{worst[0]} about {worst[1]} (the oldest information)", fontsize=10,
                     loc="left")
    ax.set_xlabel("time (s)")
    fig.suptitle(f"{header.get('scenario', 'run')}: what the comms cost the estimates",
                 fontsize=11, x=0.01, ha="left")
    fig.tight_layout()
    fig.savefig(out_path, dpi=dpi)
    plt.close(fig)
    return out_path


def replay_events(records: pd.DataFrame) -> pd.DataFrame:
    """The receptions of a trace for the replay: ``t, src, dst, delivered`` (rx end times)."""
    rx = records[records["ev"] == "rx"]
    return pd.DataFrame({"t": rx["t"].to_numpy(dtype=float),
                         "src": rx["src"].astype(str).to_numpy(),
                         "dst": rx["dst"].astype(str).to_numpy(),
                         "delivered": (rx["outcome"] == "delivered").to_numpy()})


def silent_at(header: Mapping[str, Any], records: pd.DataFrame, nodes: Sequence[str],
              t: float, quiet_s: float) -> dict[str, str]:
    """Nodes that are silent at t: under a tx dropout window, or no tx for ``quiet_s``.

    Returns
    -------
    dict
        node -> why (``"tx dropout"``, ``"rx dropout"``, ``"quiet"``) for the silent or deaf ones.
    """
    out: dict[str, str] = {}
    for d in header.get("dropouts") or []:
        node = d.get("node")
        end = math.inf if d.get("end") is None else float(d["end"])
        if node in nodes and float(d["start"]) <= t < end:
            mode = d.get("mode") or "tx"
            out[node] = "tx dropout" if mode in ("tx", "both") else \
                out.get(node, "rx dropout")
    tx = records[(records["ev"] == "tx") & (records["t"] <= t) & (records["t"] > t - quiet_s)]
    active = set(tx["src"].astype(str))
    for n in nodes:
        if n not in active and n not in out and t >= quiet_s:
            out[n] = "quiet"
    return out


def animate(run: str | os.PathLike[str], out: str | os.PathLike[str], *, speed: float = 10.0,
            fps: int = 10, t0: float | None = None, t1: float | None = None,
            trail_s: float = 30.0, flash_s: float | None = None, dpi: int = 90) -> Path:
    """Replay the formation from states.parquet with its packets (``acomms-sim animate``).

    Agents move over their trails (the target as a star); each reception flashes a line from
    sender to receiver, green if delivered and red (dashed) if lost, fading over ``flash_s``
    of simulated time; silent agents (tx dropout, or no transmission for 3 broadcast periods)
    are drawn hollow and grey with the reason beside them, deaf ones (rx dropout) ringed.

    Parameters
    ----------
    run : str or Path
        A run folder with ``trace.jsonl`` and ``states.parquet``.
    out : str or Path
        ``.gif`` (Pillow) or ``.mp4`` (needs ffmpeg on PATH).
    speed : float
        Simulated seconds per second of video.
    fps : int
        Frames per second of video.
    t0, t1 : float, optional
        s, the part of the run to replay; default all of it.
    trail_s : float
        s of past track drawn behind each vehicle.
    flash_s : float, optional
        s of simulated time a link flash lasts; default two frames (at least 0.5 s).

    Returns
    -------
    Path
        ``out``.
    """
    import shutil

    from acomms_sim.trace.read import read

    out_path = _ensure_parent(out)
    suffix = out_path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"{out_path}: unsupported format {suffix or '(none)'} (expected .gif "
                         "or .mp4)")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise FileNotFoundError("ffmpeg: not found on PATH (needed for .mp4; write a .gif)")
    if speed <= 0 or fps <= 0:
        raise ValueError(f"speed {speed:g} and fps {fps} must be positive")
    path = trace_path(run)
    header = read_header(path)
    states_path = path.parent / "states.parquet"
    if not states_path.is_file():
        raise FileNotFoundError(f"{states_path}: no such file (animate needs states.parquet "
                                "beside trace.jsonl)")
    states = pd.read_parquet(states_path, columns=["t", "id", "x", "y"])
    states = states.assign(id=states["id"].astype(str))
    records = read(path, columns=("t", "ev", "pkt", "src", "dst", "outcome"))
    nodes = node_ids(records, header)
    events = replay_events(records)
    duration = run_duration(header, records)
    lo = 0.0 if t0 is None else float(t0)
    hi = min(duration, float(states["t"].max())) if t1 is None else float(t1)
    if hi <= lo:
        raise ValueError(f"nothing to replay in [{lo:g}, {hi:g}] s")
    step = speed / fps
    times = np.arange(lo, hi + 1e-9, step)
    flash = flash_s if flash_s is not None else max(2 * step, 0.5)
    quiet = 3.0 * float(header.get("broadcast_period") or 1.0)

    tracks: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for name, g in states.groupby("id", sort=False):
        g = g.sort_values("t")
        tracks[str(name)] = (g["t"].to_numpy(float), g["x"].to_numpy(float),
                             g["y"].to_numpy(float))

    def where(name: str, t: float | np.ndarray) -> tuple[Any, Any]:
        tt, xx, yy = tracks[name]
        return np.interp(t, tt, xx), np.interp(t, tt, yy)

    plt = _pyplot()
    from matplotlib import animation
    from matplotlib.collections import LineCollection

    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    inside = states[(states["t"] >= lo - trail_s) & (states["t"] <= hi)]
    inside = inside if len(inside) else states
    xs, ys = inside["x"].to_numpy(float), inside["y"].to_numpy(float)
    pad = 0.08 * max(np.ptp(xs), np.ptp(ys), 10.0)
    ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_ylim(ys.min() - pad, ys.max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    agents = [n for n in nodes if n in tracks]
    colours = plt.get_cmap("tab10")
    trails = {n: ax.plot([], [], color=colours(i % 10), linewidth=1, alpha=0.5)[0]
              for i, n in enumerate(agents)}
    dots = {n: ax.plot([], [], "o", color=colours(i % 10), markersize=9,
                       markeredgecolor="black")[0] for i, n in enumerate(agents)}
    labels = {n: ax.text(0, 0, n, fontsize=8, ha="left", va="bottom") for n in agents}
    target = ax.plot([], [], "*", color="#444444", markersize=14)[0] if "target" in tracks \
        else None
    links = LineCollection([], linewidths=2.0)
    ax.add_collection(links)
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
    ax.set_title(f"{header.get('scenario', 'run')}: replay at {speed:g}x "
                 "(green: delivered, red: lost)", fontsize=10, loc="left")
    ev_t = events["t"].to_numpy()
    t_first = float(states["t"].min())
    ev_src, ev_dst = events["src"].to_numpy(), events["dst"].to_numpy()
    ev_ok = events["delivered"].to_numpy()

    def draw(k: int) -> list[Any]:
        t = float(times[k])
        quiet_now = silent_at(header, records, agents, t, quiet)
        for i, n in enumerate(agents):
            tt = np.linspace(max(t_first, t - trail_s), t, 30)
            trails[n].set_data(*where(n, tt))
            x, y = where(n, t)
            dots[n].set_data([x], [y])
            why = quiet_now.get(n)
            if why in ("tx dropout", "quiet"):
                dots[n].set_markerfacecolor("none")
                dots[n].set_markeredgecolor("#888888")
            else:
                dots[n].set_markerfacecolor(colours(i % 10))
                dots[n].set_markeredgecolor("red" if why == "rx dropout" else "black")
            labels[n].set_position((x, y))
            labels[n].set_text(f" {n}" + (f" ({why})" if why else ""))
        if target is not None:
            x, y = where("target", t)
            target.set_data([x], [y])
        a, b = np.searchsorted(ev_t, [t - flash, t], side="right")
        segs: list[Any] = []
        cols: list[Any] = []
        styles: list[Any] = []
        for te, src, dst, ok in zip(ev_t[a:b].tolist(), ev_src[a:b].tolist(),
                                    ev_dst[a:b].tolist(), ev_ok[a:b].tolist(), strict=True):
            if src not in tracks or dst not in tracks:
                continue
            segs.append([where(src, te), where(dst, te)])
            alpha = max(0.15, 1.0 - (t - te) / flash)
            cols.append((0.17, 0.63, 0.17, alpha) if ok else (0.84, 0.15, 0.16, alpha))
            styles.append("solid" if ok else (0, (3, 2)))
        links.set_segments(segs)
        links.set_color(cols)
        links.set_linestyle(styles or ["solid"])
        clock.set_text(f"t = {t:7.1f} s")
        return [*trails.values(), *dots.values(), links, clock]

    fig.tight_layout()
    anim = animation.FuncAnimation(fig, draw, frames=len(times), blit=False)
    writer = animation.PillowWriter(fps=fps) if suffix == ".gif" else \
        animation.FFMpegWriter(fps=fps)
    anim.save(out_path, writer=writer, dpi=dpi)
    plt.close(fig)
    return out_path


def replay_frame(run: str | os.PathLike[str], out: str | os.PathLike[str], t: float, *,
                 speed: float = 10.0, fps: int = 10, dpi: int = 110) -> Path:
    """One still of :func:`animate` at time t (a PNG), e.g. for documentation."""
    tmp = Path(out).with_suffix(".frame.gif")
    step = speed / fps
    animate(run, tmp, speed=speed, fps=fps, t0=t, t1=t + step / 2, dpi=dpi)
    from PIL import Image

    with Image.open(tmp) as im:
        im.seek(0)
        im.convert("RGB").save(out)
    tmp.unlink()
    return Path(out)

"""What happened to the packets: per-link and per-node figures from a packet trace.

Lives here: pure functions of trace frames (see :mod:`acomms_sim.trace.read`): receptions
joined with their packets, latency, age of information (exact integral of the sawtooth),
connectivity over time (networkx), the per-link / per-node / totals summary of
``acomms-sim trace summary`` and the link graph of ``trace graph``. :func:`summary` is the one
function here that reads a file (in bounded batches, only the columns it needs). Not here:
plots (:mod:`acomms_sim.analysis.trace_plots`) or the effect on estimation
(:mod:`acomms_sim.analysis.impact`).

Definitions (docs/trace-format.md has them with examples):

- latency of a delivered reception = its ``t`` (last bit in) minus its packet's ``t_gen``;
- age of information (AoI) of ``dst`` about ``src`` at time t = t - g(t), g(t) the largest
  ``t_gen`` among src's packets delivered to dst by t, and g = 0 before the first (agents start
  knowing each other's initial state); mean and max over ``[0, duration]``, deliveries after the
  end of the run are not counted;
- utilisation of a node = its airtime / duration; channel utilisation = total airtime / duration;
- pdr = delivered / receptions, 0.0 when there were no receptions;
- a node is disconnected at t when no packet of its own was delivered and none was delivered to
  it during ``(t - W, t]``, W = k broadcast periods (k = 3 by default); the network is
  connected at t when the graph of links with a delivery in ``(t - W, t]`` is connected (each
  link counts as having just delivered at t = 0).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from acomms_sim.trace.read import (
    CAUSES,
    EVENTS,
    OUTCOMES,
    concat,
    read_batches,
    read_header,
    trace_path,
)

if TYPE_CHECKING:
    import networkx as nx

SUMMARY_COLUMNS = ("t", "ev", "pkt", "src", "dst", "bytes", "t_end", "msg", "t_gen", "outcome",
                   "cause", "attempt")
"""The trace columns :func:`summarize` needs."""

SUMMARY_SCHEMA = "acomms-sim.trace-summary/1"
ALL_PAIRS_MAX_NODES = 64
"""Up to this many nodes (the agent cap of a run) ``links`` lists every ordered pair; a larger
trace (a field log) lists the pairs with at least one reception."""
DEFAULT_K_PERIODS = 3.0


def _num(x: float | None) -> float | None:
    """A plain float for JSON, None for a missing value."""
    if x is None:
        return None
    x = float(x)
    return None if math.isnan(x) else x


def node_ids(records: pd.DataFrame, header: Mapping[str, Any]) -> list[str]:
    """The header's nodes in agent order, then any other id seen in ``src``/``dst`` (sorted)."""
    nodes = [str(n) for n in header.get("nodes", [])]
    seen: set[str] = set()
    for name in ("src", "dst"):
        if name in records.columns:
            col = records[name]
            if isinstance(col.dtype, pd.CategoricalDtype):
                codes = col.cat.codes.to_numpy()
                used = np.bincount(codes[codes >= 0], minlength=len(col.cat.categories)) > 0
                seen.update(str(v) for v in col.cat.categories[used])
            else:
                seen.update(str(v) for v in col.dropna().unique())
    return nodes + sorted(seen - set(nodes))


def run_duration(header: Mapping[str, Any], records: pd.DataFrame | None = None) -> float:
    """The run's duration (s): the header's ``duration``, else the last record's time."""
    d = header.get("duration")
    if d is not None:
        return float(d)
    if records is not None and len(records):
        return float(records["t"].max())
    return 0.0


def _codes(col: pd.Series, categories: Sequence[str]) -> np.ndarray:
    """Integer codes (int32) of ``col`` in ``categories`` (-1 for missing or other values)."""
    if isinstance(col.dtype, pd.CategoricalDtype):
        cats = [str(c) for c in col.cat.categories]
        codes = col.cat.codes.to_numpy()
        if cats == list(categories):
            return codes.astype(np.int32)
        lookup = {name: i for i, name in enumerate(categories)}
        remap = np.array([lookup.get(c, -1) for c in cats] + [-1], dtype=np.int32)
        return remap[codes]  # code -1 (missing) picks the trailing -1
    return pd.Categorical(col.astype(object), categories=list(categories)).codes.astype(np.int32)


def receptions(records: pd.DataFrame) -> pd.DataFrame:
    """The ``rx`` records joined with their packet's ``tx``: adds ``t_tx, t_gen, msg, latency_s``.

    Parameters
    ----------
    records : pandas.DataFrame
        A trace frame (:func:`acomms_sim.trace.read`).

    Returns
    -------
    pandas.DataFrame
        One row per reception, in file order, with the rx columns and ``t_tx`` (when the packet
        went on air), ``t_gen``, ``msg`` and ``latency_s`` (``t - t_gen`` for delivered
        receptions, NaN for lost ones). ``t_gen`` falls back to ``t_tx`` when the trace has none.
    """
    rx = records[records["ev"] == "rx"]
    tx = records[records["ev"] == "tx"].drop_duplicates("pkt")
    cols = [c for c in ("t", "t_gen", "msg") if c in tx.columns]
    packets = tx[["pkt", *cols]].rename(columns={"t": "t_tx"}).set_index("pkt")
    out = rx.drop(columns=[c for c in ("bytes", "t_end", "msg", "t_gen") if c in rx.columns])
    out = out.join(packets, on="pkt")
    if "t_gen" in out.columns:
        out["t_gen"] = out["t_gen"].fillna(out["t_tx"])
    else:
        out["t_gen"] = out["t_tx"]
    delivered = (out["outcome"] == "delivered").to_numpy()
    out["latency_s"] = np.where(delivered, out["t"] - out["t_gen"], np.nan)
    return out


def aoi_stats(r: np.ndarray, g: np.ndarray, duration: float) -> tuple[float | None, float | None]:
    """Mean and maximum age of information over ``[0, duration]`` (exact, not sampled).

    Parameters
    ----------
    r : numpy.ndarray
        s, delivery times (rx ``t``) on one directed link, any order.
    g : numpy.ndarray
        s, the generation time (``t_gen``) of each delivered packet.
    duration : float
        s, the end of the run; deliveries after it are ignored.

    Returns
    -------
    (float, float) or (None, None)
        The time average of ``t - g(t)`` and its maximum (just before an update, or at the end).
        None when ``duration <= 0``.
    """
    if duration <= 0:
        return None, None
    r, g = np.asarray(r, dtype=float), np.asarray(g, dtype=float)
    keep = (r <= duration) & ~np.isnan(g) & ~np.isnan(r)
    r, g = r[keep], g[keep]
    order = np.argsort(r, kind="stable")
    r, g = r[order], g[order]
    fresh = np.maximum.accumulate(np.concatenate([[0.0], g]))
    bounds = np.concatenate([[0.0], np.clip(r, 0.0, None), [duration]])
    a, b = bounds[:-1], bounds[1:]
    # Between updates AoI = t - fresh rises with slope 1: integral of (t - G) over [a, b].
    integral = float(np.sum((b * b - a * a) / 2.0 - fresh * (b - a)))
    return integral / duration, float(np.max(b - fresh))


def aoi_at(times: np.ndarray, r: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Age of information at sample times, given one link's deliveries ``r`` (sorted) and ``g``."""
    times = np.asarray(times, dtype=float)
    if len(r) == 0:
        return times.copy()
    fresh = np.maximum.accumulate(np.asarray(g, dtype=float))
    idx = np.searchsorted(np.asarray(r, dtype=float), times, side="right") - 1
    latest = np.where(idx >= 0, fresh[np.maximum(idx, 0)], 0.0)
    return times - np.maximum(latest, 0.0)


def aoi_curve(r: np.ndarray, g: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(t, age)`` of the AoI sawtooth over ``[0, duration]``, for plotting."""
    r, g = np.asarray(r, dtype=float), np.asarray(g, dtype=float)
    keep = r <= duration
    r, g = r[keep], g[keep]
    ts, ages, fresh = [0.0], [0.0], 0.0
    for ri, gi in zip(r, g, strict=True):
        ts.append(ri)
        ages.append(ri - fresh)
        fresh = max(fresh, gi)
        ts.append(ri)
        ages.append(ri - fresh)
    ts.append(duration)
    ages.append(duration - fresh)
    return np.array(ts), np.array(ages)


def disconnected_time(times: np.ndarray, window_s: float, duration: float) -> float:
    """s during ``[0, duration]`` at which the newest of ``times`` (or 0) is > window_s old."""
    t = np.sort(np.asarray(times, dtype=float))
    t = t[(t >= 0) & (t <= duration)]
    gaps = np.diff(np.concatenate([[0.0], t, [duration]]))
    return float(np.sum(np.clip(gaps - window_s, 0.0, None)))


_CHUNK_BYTES = 32 << 20
"""Memory for the edge-set masks of one chunk of change times (connectivity)."""

_DENSE_NODES = 128
"""Up to this many nodes, reachability is checked for many edge sets at once by boolean matrix
squaring; above, one edge set at a time with scipy's connected components."""


def _edge_intervals(edge: np.ndarray, t: np.ndarray, window_s: float,
                    duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merged up-intervals ``[start, end)`` of every edge that has deliveries, all at once.

    Each edge counts as having delivered at t = 0 as well. Returns ``(edge, start, end)``.
    """
    if edge.size == 0:
        return edge.astype(np.int64), np.zeros(0), np.zeros(0)
    order = np.lexsort((t, edge))
    e = np.concatenate([np.unique(edge), edge[order]])
    s = np.concatenate([np.zeros(np.unique(edge).size), t[order]])
    order = np.lexsort((s, e))  # each edge's 0 first, then its delivery times
    e, s = e[order], s[order]
    end = np.minimum(s + window_s, duration)
    # An interval starts where the edge changes or where the previous up-time has run out.
    run_max = end.copy()
    first = np.ones(e.size, dtype=bool)
    first[1:] = e[1:] != e[:-1]
    # within an edge, ends are non-decreasing because starts are sorted and W is fixed
    breaks = first.copy()
    breaks[1:] |= s[1:] > run_max[:-1]
    starts = np.flatnonzero(breaks)
    stops = np.append(starts[1:], e.size) - 1
    return e[starts], s[starts], end[stops]


def _reachable_all(adj: np.ndarray, directed: bool) -> np.ndarray:
    """For a stack of adjacency matrices (k, n, n): is each graph (strongly) connected?"""
    k, n, _ = adj.shape
    if n <= _DENSE_NODES:
        if not directed:
            adj = adj | adj.transpose(0, 2, 1)
        reach = adj.astype(np.uint8) | np.eye(n, dtype=np.uint8)
        for _ in range(max(1, math.ceil(math.log2(n)))):
            reach = (np.matmul(reach, reach) > 0).astype(np.uint8)
        return np.asarray(reach.all(axis=(1, 2)), dtype=bool)
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    out = np.empty(k, dtype=bool)
    for i in range(k):
        count, _ = connected_components(csr_matrix(adj[i]), directed=directed,
                                        connection="strong")
        out[i] = count == 1
    return out


def _connected_share(edge: np.ndarray, t: np.ndarray, n: int, duration: float,
                     window_s: float, directed: bool) -> float | None:
    """Share of ``[0, duration]`` during which the graph of up edges is (strongly) connected.

    Parameters
    ----------
    edge : numpy.ndarray
        The edge of each delivery, as ``i * n + j`` (undirected: ``i < j``).
    t : numpy.ndarray
        s, the delivery times.

    Every edge is up during ``[0, W)``; an edge with deliveries is also up for W after each.
    The edge set changes only where an interval starts or ends. The sets after each change time
    are a running XOR of bit masks (one bit per ordered pair, 64 per word), built a chunk of
    change times at a time, so memory stays bounded whatever the number of nodes: the edges
    without deliveries (most of them in a large sparse trace) all go down together at W and
    cost one row, not one per edge. Each distinct edge set of a chunk is checked once
    (reachability by boolean matrix squaring, or scipy's connected components for many nodes).
    A test checks this against networkx.
    """
    if n == 0 or duration <= 0:
        return None
    if n == 1:
        return 1.0
    n_words = (n * n + 63) // 64
    e, a, b = _edge_intervals(edge, t, window_s, duration)
    # Change events: every interval's end, and every start but the first of each edge (up at
    # t = 0 already, as every edge is).
    first = np.ones(e.size, dtype=bool)
    first[1:] = e[1:] != e[:-1]
    ev_t = np.concatenate([b, a[~first]])
    ev_e = np.concatenate([e, e[~first]])
    keep = ev_t < duration
    ev_t, ev_e = ev_t[keep], ev_e[keep]
    all_edges = np.ones((n, n), dtype=bool) if directed else np.triu(np.ones((n, n), bool), 1)
    np.fill_diagonal(all_edges, False)
    silent = all_edges.ravel().copy()
    silent[np.unique(edge)] = False  # the edges without deliveries go down together at W
    w_end = min(window_s, duration)
    times = np.unique(np.append(ev_t, w_end if w_end < duration and silent.any() else [])
                      if silent.any() else ev_t)
    state = np.packbits(all_edges.ravel(), bitorder="little")
    state = np.concatenate([state, np.zeros(n_words * 8 - state.size, np.uint8)]).view(np.uint64)
    silent_words = np.packbits(silent, bitorder="little")
    silent_words = np.concatenate([silent_words, np.zeros(n_words * 8 - silent_words.size,
                                                          np.uint8)]).view(np.uint64)
    # Segment 0: [0, first change) with every edge up: complete graph, connected.
    first_change = times[0] if times.size else duration
    connected_time = float(first_change)
    seg_end = np.append(times[1:], duration)
    rows_per_chunk = max(1, _CHUNK_BYTES // (n_words * 8))
    row_of = np.searchsorted(times, ev_t)
    order = np.argsort(row_of, kind="stable")
    row_sorted, e_sorted = row_of[order], ev_e[order]
    bounds = np.searchsorted(row_sorted, np.arange(0, times.size + rows_per_chunk,
                                                   rows_per_chunk))
    w_row = np.searchsorted(times, w_end) if silent.any() and w_end < duration else -1
    for c, lo in enumerate(range(0, times.size, rows_per_chunk)):
        hi = min(lo + rows_per_chunk, times.size)
        delta = np.zeros((hi - lo, n_words), dtype=np.uint64)
        sel = slice(bounds[c], bounds[min(c + 1, bounds.size - 1)])
        r, ee = row_sorted[sel] - lo, e_sorted[sel]
        bits = np.left_shift(np.uint64(1), (ee % 64).astype(np.uint64))
        np.bitwise_xor.at(delta, (r, ee // 64), bits)
        if lo <= w_row < hi:
            delta[w_row - lo] ^= silent_words
        masks = np.bitwise_xor.accumulate(delta, axis=0) ^ state
        state = masks[-1].copy()
        uniq, inverse = np.unique(masks, axis=0, return_inverse=True)
        ok = np.empty(uniq.shape[0], dtype=bool)
        step = max(1, _CHUNK_BYTES // (n * n))
        for u0 in range(0, uniq.shape[0], step):
            part = uniq[u0:u0 + step]
            adj = np.unpackbits(part.view(np.uint8), axis=1, bitorder="little",
                                count=n * n).reshape(-1, n, n).astype(bool)
            ok[u0:u0 + step] = _reachable_all(adj, directed)
        lengths = seg_end[lo:hi] - times[lo:hi]
        connected_time += float(np.sum(lengths[ok[inverse.ravel()]]))
    return connected_time / duration


def _disconnected_all(src: np.ndarray, dst: np.ndarray, t: np.ndarray, n: int,
                      window_s: float, duration: float) -> np.ndarray:
    """:func:`disconnected_time` of every node at once (deliveries in or out)."""
    node = np.concatenate([src, dst])
    tt = np.concatenate([t, t])
    order = np.lexsort((tt, node))
    node, tt = node[order], tt[order]
    bounds = np.searchsorted(node, np.arange(n + 1))
    return np.array([disconnected_time(tt[bounds[i]:bounds[i + 1]], window_s, duration)
                     for i in range(n)])


def _connectivity(src: np.ndarray, dst: np.ndarray, t: np.ndarray, nodes: Sequence[str],
                  duration: float, window_s: float | None) -> dict[str, Any]:
    n = len(nodes)
    if window_s is None or window_s <= 0 or duration <= 0:
        return {"window_s": window_s, "connected_share": None,
                "strongly_connected_share": None,
                "disconnected_s": {name: None for name in nodes}}
    keep = (t >= 0) & (t <= duration) & (src >= 0) & (dst >= 0) & (src != dst)
    src, dst, t = src[keep].astype(np.int64), dst[keep].astype(np.int64), t[keep]
    disc = _disconnected_all(src, dst, t, n, window_s, duration)
    lo, hi = np.minimum(src, dst), np.maximum(src, dst)
    return {
        "window_s": window_s,
        "connected_share": _connected_share(lo * n + hi, t, n, duration, window_s,
                                            directed=False),
        "strongly_connected_share": _connected_share(src * n + dst, t, n, duration, window_s,
                                                     directed=True),
        "disconnected_s": {name: float(disc[i]) for i, name in enumerate(nodes)},
    }


def connectivity(records: pd.DataFrame, header: Mapping[str, Any], *,
                 k_periods: float = DEFAULT_K_PERIODS) -> dict[str, Any]:
    """Connectivity over time: disconnected time per node, share of time connected.

    Parameters
    ----------
    records : pandas.DataFrame
        A trace frame.
    header : dict
        The trace header (``nodes``, ``duration``, ``broadcast_period``).
    k_periods : float
        The window W is ``k_periods`` broadcast periods.

    Returns
    -------
    dict
        ``k_periods``, ``window_s`` (W, s), ``connected_share`` (share of ``[0, duration]``
        during which the undirected graph of links with a delivery in the last W is connected),
        ``strongly_connected_share`` (the same for the directed graph) and ``disconnected_s``
        (node id -> s without any delivery in or out for more than W). Values are None when the
        header has no ``broadcast_period``.
    """
    nodes = node_ids(records, header)
    duration = run_duration(header, records)
    period = header.get("broadcast_period")
    window = float(k_periods) * float(period) if period else None
    rx = records[(records["ev"] == "rx") & (records["outcome"] == "delivered")]
    out = _connectivity(_codes(rx["src"], nodes), _codes(rx["dst"], nodes),
                        rx["t"].to_numpy(dtype=float), nodes, duration, window)
    return {"k_periods": float(k_periods), **out}


def kind_rows(records: pd.DataFrame, header: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The figures of each message kind (``msg``): the ``kinds`` of the summary.

    Per kind: ``tx`` (packets on air, ARQ attempts included), ``retransmissions`` (attempts
    after the first), ``receptions``, ``delivered``, ``pdr``, ``messages_delivered`` (each
    message counted once per node it was for: every other node for a broadcast, its ``dst``
    for a unicast), their latency (``latency_mean_s``, ``latency_p95_s``: the first such
    delivery's ``t`` minus the message's ``t_gen``, retries included), ``goodput_bps`` (their
    payload bits, ``bytes - header_bytes``, per second of the run) and ``drops`` (cause ->
    count; a drop record without ``msg`` is the own-position broadcast's). The same
    definitions as metrics.json's ``comms.by_kind``.
    """
    if "msg" not in records.columns or not len(records):
        return []
    ev = records["ev"].astype(object).to_numpy()
    tx = records[ev == "tx"]
    first = ~tx["pkt"].duplicated().to_numpy()
    pkts = tx["pkt"].to_numpy()[first]
    msg_tx = tx["msg"].astype(object).to_numpy()
    index = pd.Index(pkts)
    kind_of = msg_tx[first]
    gen = tx["t_gen"].to_numpy(dtype=float) if "t_gen" in tx.columns else tx["t"].to_numpy()
    gen_of = np.where(np.isnan(gen), tx["t"].to_numpy(dtype=float), gen)[first]
    dst_of = (tx["dst"].astype(object).to_numpy()[first] if "dst" in tx.columns
              else np.full(len(pkts), None, dtype=object))
    header_bytes = int(header.get("header_bytes") or 0)
    payload_of = (tx["bytes"].to_numpy(dtype=float, na_value=np.nan)[first] - header_bytes
                  if "bytes" in tx.columns else np.zeros(len(pkts)))
    rx = records[ev == "rx"]
    at = index.get_indexer(rx["pkt"].to_numpy())
    known = at >= 0
    rx, at = rx[known], at[known]
    ok = (rx["outcome"].astype(object) == "delivered").to_numpy()
    rx_dst = rx["dst"].astype(object).to_numpy()
    drops = records[ev == "drop"]
    drop_msg = (drops["msg"].astype(object).fillna("position").to_numpy() if len(drops)
                else np.array([], dtype=object))
    duration = run_duration(header, records)
    attempts = (tx["attempt"].to_numpy(dtype=float, na_value=np.nan)
                if "attempt" in tx.columns else np.full(len(tx), np.nan))
    rows = []
    for kind in sorted({str(k) for k in msg_tx} | {str(k) for k in drop_msg}):
        mine_tx = msg_tx == kind
        mine_rx = kind_of[at] == kind
        n_rx, n_ok = int(mine_rx.sum()), int((mine_rx & ok).sum())
        # first deliveries to the node(s) each message was for
        sel = mine_rx & ok
        d_at, d_dst, d_t = at[sel], rx_dst[sel], rx["t"].to_numpy(dtype=float)[sel]
        meant = np.array([dst_of[i] is None or (isinstance(dst_of[i], float)
                                                 and np.isnan(dst_of[i])) or dst_of[i] == d
                          for i, d in zip(d_at, d_dst, strict=True)], dtype=bool)
        pairs = pd.DataFrame({"at": d_at[meant], "dst": d_dst[meant], "t": d_t[meant]})
        pairs = pairs.sort_values("t", kind="stable").drop_duplicates(["at", "dst"])
        lat = pairs["t"].to_numpy() - gen_of[pairs["at"].to_numpy(dtype=int)]
        payload = float(np.nansum(payload_of[pairs["at"].to_numpy(dtype=int)]))
        causes = drops["cause"].astype(object).to_numpy()[drop_msg == kind]
        counts: dict[str, int] = {}
        for c in causes:
            counts[str(c)] = counts.get(str(c), 0) + 1
        rows.append({
            "msg": kind, "tx": int(mine_tx.sum()),
            "retransmissions": int(np.sum(attempts[mine_tx] > 1)),
            "receptions": n_rx, "delivered": n_ok, "pdr": n_ok / n_rx if n_rx else 0.0,
            "messages_delivered": int(len(pairs)),
            "latency_mean_s": float(lat.mean()) if lat.size else None,
            "latency_p95_s": float(np.percentile(lat, 95)) if lat.size else None,
            "goodput_bps": 8.0 * payload / duration if duration > 0 else 0.0,
            "drops": dict(sorted(counts.items())),
        })
    return rows


def _lost_dict(counts: np.ndarray, causes: Sequence[str]) -> dict[str, int]:
    return {c: int(k) for c, k in zip(causes, counts, strict=True) if k}


def summarize(records: pd.DataFrame, header: Mapping[str, Any], *,
              k_periods: float = DEFAULT_K_PERIODS) -> dict[str, Any]:
    """The summary of a trace: per directed link, per node, totals and connectivity.

    Parameters
    ----------
    records : pandas.DataFrame
        A trace frame with at least the columns of :data:`SUMMARY_COLUMNS`.
    header : dict
        The trace header.
    k_periods : float
        Broadcast periods without a delivery after which a node counts as disconnected.

    Returns
    -------
    dict
        The JSON of ``acomms-sim trace summary --json`` (CONTRACT.md), with keys ``links``
        (every ordered pair of nodes, or with more than :data:`ALL_PAIRS_MAX_NODES` nodes the
        pairs with a reception: ``src, dst, sent, receptions, delivered, lost`` (cause ->
        count, zeros left out), ``pdr, latency_mean_s, latency_p95_s, aoi_mean_s, aoi_max_s``),
        ``nodes`` (``id, tx, airtime_s, utilization, drops`` (cause -> count), and also
        ``disconnected_s, receptions, delivered``), ``totals`` (``tx, receptions, delivered,
        lost, pdr``, and also ``drops, airtime_s, channel_utilization, latency_mean_s,
        latency_p95_s, aoi_mean_s, aoi_max_s``), and also ``schema, scenario, seed,
        duration_s, connectivity``. Latencies are None on a link that delivered nothing;
        p95 is numpy's linear-interpolation percentile.
    """
    nodes = node_ids(records, header)
    n = len(nodes)
    duration = run_duration(header, records)
    # Column arrays and masks rather than sub-frames: a million records stay within memory.
    ev = _codes(records["ev"], EVENTS)
    is_tx, is_rx, is_drop = ev == 0, ev == 1, ev == 2
    src_all = _codes(records["src"], nodes)
    t_all = records["t"].to_numpy(dtype=float)
    pkt_all = records["pkt"].to_numpy()

    cause_col = records["cause"]
    cause_names = [str(c) for c in cause_col.cat.categories] if \
        isinstance(cause_col.dtype, pd.CategoricalDtype) else list(CAUSES)
    extra = sorted({str(c) for c in cause_col.dropna().unique()} - set(cause_names))
    cause_names = [*cause_names, *extra, "unknown"]
    nc = len(cause_names)
    cause_all = _codes(cause_col, cause_names)
    cause_all[cause_all < 0] = nc - 1

    # Packets on air.
    tx_src = src_all[is_tx]
    tx_t = t_all[is_tx]
    airtime = records["t_end"].to_numpy(dtype=float)[is_tx] - tx_t
    tx_gen = records["t_gen"].to_numpy(dtype=float)[is_tx] if "t_gen" in records.columns \
        else tx_t.copy()
    tx_gen = np.where(np.isnan(tx_gen), tx_t, tx_gen)
    sent = np.bincount(tx_src[tx_src >= 0], minlength=n)
    air = np.bincount(tx_src[tx_src >= 0], weights=np.nan_to_num(airtime[tx_src >= 0]),
                      minlength=n)

    # Receptions.
    r_src = src_all[is_rx]
    r_dst = _codes(records["dst"], nodes)[is_rx]
    ok = (r_src >= 0) & (r_dst >= 0)
    r_src, r_dst = r_src[ok], r_dst[ok]
    r_t = t_all[is_rx][ok]
    r_pkt = pkt_all[is_rx][ok]
    delivered = (_codes(records["outcome"], OUTCOMES)[is_rx] == 0)[ok]
    r_cause = cause_all[is_rx][ok]
    # Per link, over the links present only: a sparse trace of many nodes has few of the n^2.
    link = r_src.astype(np.int64) * n + r_dst
    present, inv = np.unique(link, return_inverse=True)
    n_links = present.size
    n_rx = np.bincount(inv, minlength=n_links)
    n_del = np.bincount(inv[delivered], minlength=n_links)
    lost = np.bincount(inv[~delivered] * nc + r_cause[~delivered],
                       minlength=n_links * nc).reshape(n_links, nc)

    pkt_index = pd.Index(pkt_all[is_tx])
    gen_of = tx_gen
    if not pkt_index.is_unique:
        first = ~pkt_index.duplicated()
        pkt_index, gen_of = pkt_index[first], tx_gen[first]
    idx = pkt_index.get_indexer(r_pkt[delivered])
    d_gen = np.where(idx >= 0, gen_of[np.maximum(idx, 0)], np.nan)
    d_t, d_inv = r_t[delivered], inv[delivered]
    latency = d_t - d_gen

    order = np.argsort(d_inv, kind="stable")
    bounds = np.searchsorted(d_inv[order], np.arange(n_links + 1))
    # Listed: every ordered pair while there are at most ALL_PAIRS_MAX_NODES nodes (every run
    # of the simulator), else the pairs with a reception. AoI totals cover every pair either
    # way: a pair that never delivered has the sawtooth t, mean duration / 2, max duration.
    pairs = ([i * n + j for i in range(n) for j in range(n) if i != j]
             if n <= ALL_PAIRS_MAX_NODES else present.tolist())
    slot = np.searchsorted(present, pairs)
    links = []
    aoi_sum, aoi_max_all, aoi_pairs = 0.0, -math.inf, 0
    for li, k in zip(pairs, slot.tolist(), strict=True):
        i, j = divmod(int(li), n)
        here = k < n_links and present[k] == li
        sel = order[bounds[k]:bounds[k + 1]] if here else order[:0]
        lat = latency[sel]
        lat = lat[~np.isnan(lat)]
        aoi_mean, aoi_max = aoi_stats(d_t[sel], d_gen[sel], duration)
        if aoi_mean is not None and aoi_max is not None:
            aoi_sum += aoi_mean
            aoi_max_all = max(aoi_max_all, aoi_max)
            aoi_pairs += 1
        links.append({
            "src": nodes[i], "dst": nodes[j], "sent": int(sent[i]),
            "receptions": int(n_rx[k]) if here else 0,
            "delivered": int(n_del[k]) if here else 0,
            "lost": _lost_dict(lost[k], cause_names) if here else {},
            "pdr": float(n_del[k] / n_rx[k]) if here and n_rx[k] else 0.0,
            "latency_mean_s": float(lat.mean()) if lat.size else None,
            "latency_p95_s": float(np.percentile(lat, 95)) if lat.size else None,
            "aoi_mean_s": _num(aoi_mean), "aoi_max_s": _num(aoi_max),
        })
    unlisted = n * (n - 1) - len(pairs)
    if unlisted and duration > 0:
        aoi_sum += unlisted * duration / 2.0
        aoi_max_all = max(aoi_max_all, duration)
        aoi_pairs += unlisted

    # Nodes.
    period = header.get("broadcast_period")
    window = float(k_periods) * float(period) if period else None
    conn = _connectivity(r_src[delivered], r_dst[delivered], d_t, nodes, duration, window)
    drop_src = src_all[is_drop]
    drop_cause = cause_all[is_drop]
    keep = drop_src >= 0
    drop_counts = np.bincount(drop_src[keep] * nc + drop_cause[keep],
                              minlength=n * nc).reshape(n, nc)
    rx_at = np.bincount(r_dst, minlength=n)
    del_at = np.bincount(r_dst[delivered], minlength=n)
    node_rows = [{
        "id": name, "tx": int(sent[i]), "airtime_s": float(air[i]),
        "utilization": float(air[i] / duration) if duration > 0 else 0.0,
        "drops": _lost_dict(drop_counts[i], cause_names),
        "disconnected_s": conn["disconnected_s"][name],
        "receptions": int(rx_at[i]), "delivered": int(del_at[i]),
    } for i, name in enumerate(nodes)]

    all_lat = latency[~np.isnan(latency)]
    total_rx = int(n_rx.sum())
    total_del = int(n_del.sum())
    totals = {
        "tx": int(sent.sum()), "receptions": total_rx, "delivered": total_del,
        "lost": _lost_dict(lost.sum(axis=0), cause_names),
        "pdr": total_del / total_rx if total_rx else 0.0,
        "drops": _lost_dict(drop_counts.sum(axis=0), cause_names),
        "airtime_s": float(air.sum()),
        "channel_utilization": float(air.sum() / duration) if duration > 0 else 0.0,
        "latency_mean_s": float(all_lat.mean()) if all_lat.size else None,
        "latency_p95_s": float(np.percentile(all_lat, 95)) if all_lat.size else None,
        "aoi_mean_s": aoi_sum / aoi_pairs if aoi_pairs else None,
        "aoi_max_s": float(aoi_max_all) if aoi_pairs else None,
    }
    return {
        "schema": SUMMARY_SCHEMA,
        "scenario": header.get("scenario"),
        "seed": header.get("seed"),
        "duration_s": duration,
        "links": links,
        "nodes": node_rows,
        "totals": totals,
        "kinds": kind_rows(records, header),
        "connectivity": {"k_periods": float(k_periods), "window_s": conn["window_s"],
                         "connected_share": conn["connected_share"],
                         "strongly_connected_share": conn["strongly_connected_share"]},
    }


def summary(run_or_path: str | os.PathLike[str], *, k_periods: float = DEFAULT_K_PERIODS,
            batch_bytes: int = 2 << 20) -> dict[str, Any]:
    """Read a run's trace (streaming, only the needed columns) and :func:`summarize` it.

    Parameters
    ----------
    run_or_path : str or Path
        A run folder or a ``trace.jsonl``.
    k_periods : float
        See :func:`summarize`.
    batch_bytes : int
        Parser block size (memory in flight).

    Returns
    -------
    dict
        As :func:`summarize`.
    """
    path = trace_path(run_or_path)
    header = read_header(path)
    frames = list(read_batches(path, columns=SUMMARY_COLUMNS, batch_bytes=batch_bytes))
    if frames:
        records = concat(frames)
    else:
        from acomms_sim.trace.read import read

        records = read(path, columns=SUMMARY_COLUMNS)
    return summarize(records, header, k_periods=k_periods)


def window_records(records: pd.DataFrame, t0: float | None, t1: float | None) -> pd.DataFrame:
    """Records with ``t0 <= t <= t1`` (either bound may be None)."""
    t = records["t"]
    keep = np.ones(len(records), dtype=bool)
    if t0 is not None:
        keep &= (t >= t0).to_numpy()
    if t1 is not None:
        keep &= (t <= t1).to_numpy()
    return records[keep]


def link_graph(records: pd.DataFrame, header: Mapping[str, Any], *, t0: float | None = None,
               t1: float | None = None) -> nx.DiGraph:
    """The directed link graph of the receptions in ``[t0, t1]`` (rx ``t``), weighted by PDR.

    Returns
    -------
    networkx.DiGraph
        Every node (attribute ``tx``: packets it put on air in the window); an edge for each
        link with at least one reception, with ``receptions``, ``delivered``, ``pdr`` and
        ``lost`` (cause -> count). Graph attributes ``t0``, ``t1``.
    """
    import networkx as nx

    nodes = node_ids(records, header)
    dur = run_duration(header, records)
    lo = 0.0 if t0 is None else float(t0)
    hi = dur if t1 is None else float(t1)
    win = window_records(records, lo, hi)
    g = nx.DiGraph(t0=lo, t1=hi)
    tx = win[win["ev"] == "tx"]
    counts = tx["src"].astype(object).value_counts()
    for name in nodes:
        g.add_node(name, tx=int(counts.get(name, 0)))
    rx = win[win["ev"] == "rx"]
    if len(rx):
        frame = pd.DataFrame({"src": rx["src"].astype(object), "dst": rx["dst"].astype(object),
                              "ok": (rx["outcome"] == "delivered").to_numpy(),
                              "cause": rx["cause"].astype(object)})
        for (s, d), part in frame.groupby(["src", "dst"], sort=False):
            n_rx, n_ok = len(part), int(part["ok"].sum())
            lost = part.loc[~part["ok"], "cause"].fillna("unknown").value_counts()
            g.add_edge(s, d, receptions=n_rx, delivered=n_ok, pdr=n_ok / n_rx,
                       lost={str(k): int(v) for k, v in lost.items()})
    return g


def graph_connectivity(g: nx.DiGraph) -> tuple[bool, bool]:
    """(connected, strongly connected) of a :func:`link_graph`, counting only links that
    delivered at least one packet (a link that only lost packets connects nothing)."""
    import networkx as nx

    if len(g) == 0:
        return False, False
    up = nx.DiGraph()
    up.add_nodes_from(g.nodes)
    up.add_edges_from((s, d) for s, d, e in g.edges(data=True) if e.get("delivered", 0) > 0)
    return nx.is_connected(up.to_undirected()), nx.is_strongly_connected(up)

"""The run figures' data, read a batch at a time and thinned to what a figure can show.

Lives here: reading states.parquet and estimates.parquet batch by batch
(:func:`table_batches`, re-cut by :func:`whole_times` so that the rows of one time stay
together), the thinning of time series (:func:`thin_indices` and its streamed form
:class:`Thinner`), the scans the figures need (:func:`table_ids`, :func:`last_time`,
:func:`table_rows`), the comms figure's per-window aggregates of a trace (:class:`CommsWindows`),
a settling time computed batch by batch (:class:`SettlingTime`) and a series unwrapped across
batches (:class:`Unwrap`). Not here: the drawing (``plots.py``, ``trace_plots.py``,
``dropout_plots.py``) or what the tables hold (``trace/tables.py``).

Why: a run's tables grow with its length (24 agents at 10 Hz: 0.9 M state rows and 20 M
estimate rows an hour) while a PNG a thousand or two pixels wide cannot show more than a few
thousand samples per line. Each series is cut into ``bins`` equal time bins, and of each bin
the first and last rows and the rows at each plotted column's minimum and maximum are kept:
the M4 aggregation (Jugel, Jerzak, Hackenbroich and Markl, "M4: A Visualization-Oriented Time
Series Data Aggregation", Proc. VLDB Endowment 7(10), 2014), which draws the same line as the
whole series when a bin is no wider than a pixel column. Rows bracketing a few given times
(the figures' time marks, a silence's start and end) are kept too, so that a position read
off by interpolation at such a time is the one the whole series gives. Thinning what was
already thinned keeps the same rows, so a table can be thinned batch after batch: memory
holds a batch and the rows kept, however long the run.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

__all__ = ["BATCH_ROWS", "BINS", "CommsWindows", "SettlingTime", "Thinner", "Unwrap",
           "codes", "comms_windows", "last_time", "table_batches", "table_ids", "table_rows",
           "thin_indices", "whole_times"]

BATCH_ROWS = 1 << 16
"""Rows read at a time from a table (the row group size the run writes)."""
BINS = 2000
"""Time bins per series: more than the pixel columns of any run figure's axes (the widest,
states.png's, is some 600 px at 120 dpi; trajectories.png's about 800)."""


# -- reading ---------------------------------------------------------------------------------
def table_batches(path: str | os.PathLike[str], columns: Sequence[str] | None = None, *,
                  batch_rows: int = BATCH_ROWS, strings: bool = True
                  ) -> Iterator[pd.DataFrame]:
    """A Parquet table ``batch_rows`` rows at a time (``pyarrow.parquet.ParquetFile
    .iter_batches``), with its categorical columns (``id``, ``observer``, ``subject``) as
    plain strings (``strings``; else categorical, each batch's categories its own).

    Parameters
    ----------
    path : path
        states.parquet or estimates.parquet.
    columns : sequence of str, optional
        The columns to read (default all).
    batch_rows : int
        Rows per batch at most.
    strings : bool
        Categorical columns as strings (default) or as read.

    Yields
    ------
    pandas.DataFrame
        The rows in file order.
    """
    import pyarrow.parquet as pq

    from acomms_sim.trace.tables import system_memory_pool

    # The system allocator, one thread, no whole-row-group prefetch: arrow's default pool
    # (mimalloc) keeps the freed blocks of every reader thread, some 50-70 MB more resident
    # memory over a table of 20 M rows (the trace reader does the same, trace/read.py).
    with system_memory_pool(), pq.ParquetFile(path, pre_buffer=False) as pf:
        for batch in pf.iter_batches(batch_size=batch_rows, use_threads=False,
                                     columns=list(columns) if columns is not None else None):
            frame = batch.to_pandas()
            for name in frame.columns if strings else ():
                if isinstance(frame[name].dtype, pd.CategoricalDtype):
                    frame[name] = frame[name].astype(str)
            yield frame


def whole_times(batches: Iterable[pd.DataFrame]) -> Iterator[pd.DataFrame]:
    """The batches of a table sorted by ``t`` re-cut so that no time's rows are split between
    two (a sample's rows, the target's with the agents', come together): the rows at a
    batch's last time wait for the next batch."""
    carry: pd.DataFrame | None = None
    for batch in batches:
        if carry is not None:
            batch = pd.concat([carry, batch], ignore_index=True)
            carry = None
        if not len(batch):
            continue
        t = batch["t"].to_numpy()
        cut = int(np.searchsorted(t, t[-1], side="left"))
        if cut == 0:  # one time only so far
            carry = batch
            continue
        carry = batch.iloc[cut:].reset_index(drop=True)
        yield batch.iloc[:cut].reset_index(drop=True)
    if carry is not None and len(carry):
        yield carry


def codes(column: pd.Series, names: dict[str, int]) -> NDArray[np.int64]:
    """Each value's number in ``names`` (name -> number; a name not yet there is added with
    the next number), from a categorical or a string column."""
    cat = column.astype("category") if not isinstance(column.dtype, pd.CategoricalDtype) \
        else column
    for name in cat.cat.categories:
        names.setdefault(str(name), len(names))
    table = np.array([names[str(c)] for c in cat.cat.categories] + [-1], dtype=np.int64)
    return np.asarray(table[cat.cat.codes.to_numpy()], dtype=np.int64)  # -1 (missing) -> -1


def table_rows(path: str | os.PathLike[str]) -> int:
    """The rows of a Parquet table (from its footer)."""
    import pyarrow.parquet as pq

    with pq.ParquetFile(path) as pf:
        return int(pf.metadata.num_rows)


def last_time(path: str | os.PathLike[str]) -> float | None:
    """The last ``t`` of a table sorted by time (its last row group's last row), or None for
    a table without rows."""
    import pyarrow.parquet as pq

    with pq.ParquetFile(path) as pf:
        for k in range(pf.metadata.num_row_groups - 1, -1, -1):
            t = pf.read_row_group(k, columns=["t"]).column("t").to_numpy()
            if len(t):
                return float(t[-1])
    return None


def table_ids(path: str | os.PathLike[str], *, batch_rows: int = BATCH_ROWS
              ) -> tuple[list[str], set[str]]:
    """The ids of states.parquet in order of first appearance, and those with a recorded
    set-point (``ref_x`` not NaN somewhere: the vehicles; static nodes and the target have
    none)."""
    import pyarrow.parquet as pq

    with pq.ParquetFile(path) as pf:
        has_ref = "ref_x" in pf.schema_arrow.names
    ids: dict[str, None] = {}
    with_ref: set[str] = set()
    for batch in table_batches(path, ["id", "ref_x"] if has_ref else ["id"],
                               batch_rows=batch_rows):
        name = batch["id"].to_numpy()
        ids.update(dict.fromkeys(pd.unique(name).tolist()))
        if has_ref:
            with_ref.update(pd.unique(name[batch["ref_x"].notna().to_numpy()]).tolist())
        else:
            with_ref.update(pd.unique(name).tolist())
    return [str(a) for a in ids], {str(a) for a in with_ref}


# -- thinning --------------------------------------------------------------------------------
def _cells(t: NDArray[np.float64], span: tuple[float, float], bins: int,
           keep_at: NDArray[np.float64], keys: NDArray[np.int64] | None) -> NDArray[np.int64]:
    """Each row's cell: its key, its time bin of ``span`` and its place among ``keep_at``."""
    t0, t1 = float(span[0]), float(span[1])
    width = (t1 - t0) / bins if t1 > t0 else 1.0
    b = np.clip(np.floor((t - t0) / width), 0, bins - 1).astype(np.int64)
    cell = b * (len(keep_at) + 1) + np.searchsorted(keep_at, t, side="right")
    if keys is not None:
        cell = cell + np.asarray(keys, dtype=np.int64) * (bins * (len(keep_at) + 1))
    return np.asarray(cell, dtype=np.int64)


def thin_indices(t: Any, values: Any, *, span: tuple[float, float], bins: int = BINS,
                 keep_at: Sequence[float] = (), keys: Any = None) -> NDArray[np.int64]:
    """The rows of a series that a figure needs, as sorted indices.

    The span is cut into ``bins`` equal time bins (the last closed; times outside go to the
    end bins), and each bin once more at every time of ``keep_at``; of each of these cells
    the first and the last row are kept, and for each column of ``values`` the row at its
    minimum and the row at its maximum (the first one when tied; NaN never chosen unless
    the cell holds nothing else). Rows with different ``keys`` (one series per key) are
    never in one cell.

    Parameters
    ----------
    t : array_like, shape (k,)
        s, non-decreasing within each key.
    values : array_like, shape (k,) or (k, m)
        The columns drawn.
    span : (float, float)
        s, the time range the bins cover (the figure's time axis).
    bins : int
        Time bins over ``span``.
    keep_at : sequence of float
        s: times whose bracketing rows (the last row before and the first at or after)
        are kept.
    keys : array_like of int, shape (k,), optional
        Which series each row belongs to.

    Returns
    -------
    ndarray of int
        Indices into the rows, ascending.
    """
    ta = np.asarray(t, dtype=float)
    v = np.asarray(values, dtype=float).reshape(len(ta), -1)
    if not len(ta):
        return np.zeros(0, dtype=np.int64)
    at = np.unique(np.asarray(keep_at, dtype=float))
    cell = _cells(ta, span, int(bins), at, None if keys is None else np.asarray(keys))
    order = np.argsort(cell, kind="stable")
    sc = cell[order]
    starts = np.flatnonzero(np.r_[True, sc[1:] != sc[:-1]])
    ends = np.r_[starts[1:], len(sc)] - 1
    kept = [order[starts], order[ends]]
    for j in range(v.shape[1]):
        col = v[:, j]
        nan = np.isnan(col)
        low = np.where(nan, np.inf, col)
        high = np.where(nan, np.inf, -col)
        kept.append(np.lexsort((low, cell))[starts])  # lexsort is stable: the first of ties
        kept.append(np.lexsort((high, cell))[starts])
    return np.unique(np.concatenate(kept)).astype(np.int64)


class Thinner:
    """:func:`thin_indices` over a series that arrives batch after batch, in time order.

    Each batch is thinned together with the rows kept of the cells it may continue: the rule
    picks, in every cell, a row defined by an order on the rows (first, last, smallest,
    largest, last before a time, first after it), and that row is among those kept of the
    part it came from, so the rows kept are the ones the whole series at once would give.
    While the batches come in time order (each starting no earlier than the one before
    ended), the cells of the bins before a batch's last time are complete and set aside;
    otherwise every row kept stays among those thinned again.

    Parameters
    ----------
    span, bins, keep_at
        As :func:`thin_indices`.
    columns : int
        How many of the columns handed to :meth:`add` (after ``t``) are thinned on; the
        others are carried along.
    """

    def __init__(self, span: tuple[float, float], *, bins: int = BINS,
                 keep_at: Sequence[float] = (), columns: int = 1) -> None:
        self.span = (float(span[0]), float(span[1]))
        self.bins = int(bins)
        self.keep_at = tuple(float(x) for x in keep_at)
        self.columns = int(columns)
        self._done_keys: list[NDArray[np.int64]] = []  # complete cells' rows
        self._done_rows: list[NDArray[np.float64]] = []
        self._keys = np.zeros(0, dtype=np.int64)  # rows of cells that may continue
        self._rows = np.zeros((0, 1 + self.columns))
        self._last_t = -np.inf
        self._ordered = True

    def _thin(self, keys: NDArray[np.int64], rows: NDArray[np.float64]
              ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        keep = thin_indices(rows[:, 0], rows[:, 1:1 + self.columns], span=self.span,
                            bins=self.bins, keep_at=self.keep_at, keys=keys)
        return keys[keep], rows[keep]

    def _bin(self, t: Any) -> NDArray[np.int64]:
        t0, t1 = self.span
        width = (t1 - t0) / self.bins if t1 > t0 else 1.0
        return np.clip(np.floor((np.asarray(t, dtype=float) - t0) / width), 0,
                       self.bins - 1).astype(np.int64)

    def add(self, t: Any, values: Any, keys: Any = None) -> None:
        """Rows of the series: ``t`` (k,), ``values`` (k, m) (the first ``columns`` thinned
        on, the others carried), ``keys`` (k,) int (default all 0)."""
        ta = np.asarray(t, dtype=float)
        if not len(ta):
            return
        rows = np.column_stack([ta, np.asarray(values, dtype=float).reshape(len(ta), -1)])
        k = (np.zeros(len(ta), dtype=np.int64) if keys is None
             else np.asarray(keys, dtype=np.int64))
        if float(np.nanmin(ta)) < self._last_t:
            self._ordered = False
        self._last_t = max(self._last_t, float(np.nanmax(ta)))
        if len(self._keys):
            k, rows = np.concatenate([self._keys, k]), np.concatenate([self._rows, rows])
        self._keys, self._rows = self._thin(k, rows)
        if self._ordered:  # the bins before the last one seen are complete
            done = self._bin(self._rows[:, 0]) < self._bin(self._last_t)
            if done.any():
                self._done_keys.append(self._keys[done])
                self._done_rows.append(self._rows[done])
                self._keys, self._rows = self._keys[~done], self._rows[~done]

    def result(self) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The rows kept: keys (n,) and rows (n, 1 + m) (``t`` first), in the order added."""
        if not self._done_keys and not len(self._keys):
            return self._keys, self._rows
        keys = np.concatenate([*self._done_keys, self._keys])
        rows = np.concatenate([*self._done_rows, self._rows]) if len(self._keys) \
            else np.concatenate(self._done_rows)
        return keys, rows

    def series(self) -> dict[int, NDArray[np.float64]]:
        """The rows kept, per key: key -> rows (n, 1 + m), in time order."""
        keys, rows = self.result()
        if not len(keys):
            return {}
        order = np.argsort(keys, kind="stable")
        keys, rows = keys[order], rows[order]
        cut = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1], True])
        return {int(keys[a]): rows[a:b] for a, b in zip(cut[:-1], cut[1:], strict=True)}


class Unwrap:
    """``numpy.unwrap`` of a series (an angle, rad) that arrives batch after batch: each
    batch is unwrapped after the last value of the one before, so the pieces join as the
    whole series unwrapped at once."""

    def __init__(self) -> None:
        self._raw: float | None = None
        self._unwrapped = 0.0

    def __call__(self, x: Any) -> NDArray[np.float64]:
        xa = np.asarray(x, dtype=float)
        if not len(xa):
            return xa
        if self._raw is None:
            out = np.unwrap(xa)
        else:
            out = np.unwrap(np.r_[self._raw, xa])[1:] + (self._unwrapped - self._raw)
        self._raw, self._unwrapped = float(xa[-1]), float(out[-1])
        return np.asarray(out, dtype=float)


class SettlingTime:
    """``agent.vehicle_info.settling_time`` over samples that arrive batch after batch: the
    first sample time after which every axis stays within ``band`` of its step (``inf`` if
    one is outside it at the last sample).

    Parameters
    ----------
    x0, x_ref : array_like, shape (a,)
        The start and the set-point of the axes checked.
    band : float
        Fraction of each axis's step |x_ref - x0|.
    """

    def __init__(self, x0: Any, x_ref: Any, band: float) -> None:
        self.ref = np.asarray(x_ref, dtype=float)
        self.tol = band * np.abs(self.ref - np.asarray(x0, dtype=float))
        self._value: float | None = None  # the answer so far
        self._after_outside = False  # the last sample seen was outside: the next one decides

    def add(self, t: Any, x: Any) -> None:
        """Samples: ``t`` (k,), ``x`` (k, a)."""
        ta = np.asarray(t, dtype=float)
        if not len(ta):
            return
        outside = np.any(np.abs(np.asarray(x, dtype=float).reshape(len(ta), -1) - self.ref)
                         > self.tol, axis=1)
        if self._value is None:
            self._value = float(ta[0])
        if outside.any():
            last = int(np.flatnonzero(outside)[-1])
            self._after_outside = last == len(ta) - 1
            if not self._after_outside:
                self._value = float(ta[last + 1])
        elif self._after_outside:
            self._value, self._after_outside = float(ta[0]), False

    def value(self) -> float:
        """s: the settling time (``inf`` when the last sample is outside; NaN with none)."""
        if self._value is None:
            return float("nan")
        return float("inf") if self._after_outside else self._value


# -- the comms figure ------------------------------------------------------------------------
class _Packets:
    """Each packet's first ``tx``: its generation time and whether it is an own-position
    broadcast, looked up by ``pkt`` (17 bytes a packet)."""

    def __init__(self) -> None:
        self._pkt: list[NDArray[np.int64]] = []
        self._gen: list[NDArray[np.float64]] = []
        self._pos: list[NDArray[np.bool_]] = []
        self._table: tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.bool_]] | None \
            = None

    def add(self, pkt: NDArray[np.int64], gen: NDArray[np.float64],
            position: NDArray[np.bool_]) -> None:
        if len(pkt):
            self._pkt.append(pkt)
            self._gen.append(gen)
            self._pos.append(position)
            self._table = None

    def lookup(self, pkt: NDArray[np.int64]
               ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Generation times (NaN for a packet never sent) and position flags of ``pkt``."""
        if self._table is None:
            p, g, s = (np.concatenate(self._pkt) if self._pkt else np.zeros(0, np.int64),
                       np.concatenate(self._gen) if self._gen else np.zeros(0),
                       np.concatenate(self._pos) if self._pos else np.zeros(0, bool))
            order = np.argsort(p, kind="stable")  # the first tx of a pkt first
            p, g, s = p[order], g[order], s[order]
            first = np.r_[True, p[1:] != p[:-1]] if len(p) else np.zeros(0, bool)
            self._table = (p[first], g[first], s[first])
            self._pkt, self._gen, self._pos = [self._table[0]], [self._table[1]], \
                [self._table[2]]
        p, g, s = self._table
        k = np.clip(np.searchsorted(p, pkt), 0, max(len(p) - 1, 0))
        found = (np.asarray(p[k] == pkt) if len(p) else np.zeros(len(pkt), bool))
        gen = np.where(found, g[k] if len(p) else np.nan, np.nan)
        pos = np.where(found, s[k] if len(p) else True, True)
        return np.asarray(gen, dtype=float), np.asarray(pos, dtype=bool)


class CommsWindows:
    """What comms.png draws, from a trace read batch after batch: for each receiver and
    sender (own-position broadcasts only, as ``trace_summary.receptions`` joins them), the
    deliveries per window counted by generation time (``plots.delivered_per_s``) and the
    largest age of information at 20 times per window (``plots.age_of_information``), with
    which pairs had any reception.

    Parameters
    ----------
    nodes : sequence of str
        The header's nodes (rows and lanes).
    edges : ndarray
        s, the windows' edges (``plots.window_edges``).
    per_window : int
        Age samples per window (the grid ``linspace(0, edges[-1], per_window * W + 1)``).
    """

    def __init__(self, nodes: Sequence[str], edges: Any, per_window: int = 20) -> None:
        self.nodes = [str(n) for n in nodes]
        self.index = {n: k for k, n in enumerate(self.nodes)}
        self.edges = np.asarray(edges, dtype=float)
        n, w = len(self.nodes), len(self.edges) - 1
        self.per_window = int(per_window)
        self.grid = np.linspace(0.0, self.edges[-1], self.per_window * w + 1)
        self.counts = np.zeros((n, n, w), dtype=np.int64)  # [dst, src, window]
        self.peak = np.full((n, n, w), -np.inf)
        self.heard = np.zeros((n, n), dtype=bool)  # any position reception at all
        self.fresh = np.zeros((n, n))  # the newest generation time delivered so far
        self.t_max = -np.inf
        self._done = 0  # grid points (after the first) evaluated
        self._packets = _Packets()

    def _age_until(self, t: float, pairs: dict[tuple[int, int], tuple[Any, Any]]) -> None:
        """Evaluate the grid points up to ``t`` (all records at or before ``t`` seen):
        ``pairs`` holds, for the pairs with deliveries since the last call, their rx and
        generation times."""
        hi = int(np.searchsorted(self.grid, t, side="right")) - 1  # last grid index <= t
        lo = self._done + 1
        if hi >= lo:
            g = self.grid[lo:hi + 1]
            win = (np.arange(lo, hi + 1) - 1) // self.per_window
            quiet = np.ones(self.fresh.shape, dtype=bool)  # no delivery since the last call
            for d, s in pairs:
                quiet[d, s] = False
            for w in np.unique(win):
                last = g[win == w][-1]
                # freshness constant: the age peaks at the window's last point evaluated
                self.peak[:, :, w] = np.where(quiet, np.maximum(self.peak[:, :, w],
                                                                last - self.fresh),
                                              self.peak[:, :, w])
            for (d, s), (rx_t, gen) in pairs.items():
                order = np.argsort(rx_t, kind="stable")
                newest = np.maximum(self.fresh[d, s],
                                    np.maximum.accumulate(np.asarray(gen)[order]))
                k = np.searchsorted(np.asarray(rx_t)[order], g, side="right")
                fresh = np.where(k > 0, newest[np.maximum(k - 1, 0)], self.fresh[d, s])
                age = g - fresh
                for w in np.unique(win):
                    m = win == w
                    self.peak[d, s, w] = max(self.peak[d, s, w], float(age[m].max()))
            self._done = hi
        for (d, s), (_, gen) in pairs.items():
            self.fresh[d, s] = float(np.maximum(self.fresh[d, s], np.max(gen)))

    def add(self, records: pd.DataFrame) -> None:
        """A batch of trace records (in file order; no time split with the next batch:
        :func:`whole_times`)."""
        if not len(records):
            return
        t = records["t"].to_numpy(dtype=float)
        self.t_max = max(self.t_max, float(np.nanmax(t)))
        ev = records["ev"].astype(str).to_numpy()
        tx = ev == "tx"
        if tx.any():
            gen = (records["t_gen"].to_numpy(dtype=float)[tx] if "t_gen" in records.columns
                   else np.full(int(tx.sum()), np.nan))
            gen = np.where(np.isnan(gen), t[tx], gen)
            if "msg" in records.columns:
                msg = records["msg"].astype(object).to_numpy()[tx]
                pos = np.array([m is None or m != m or m == "position" for m in msg], bool)
            else:
                pos = np.ones(int(tx.sum()), bool)
            self._packets.add(records["pkt"].to_numpy(dtype=np.int64)[tx], gen, pos)
        rx = ev == "rx"
        pairs: dict[tuple[int, int], tuple[Any, Any]] = {}
        if rx.any():
            gen, pos = self._packets.lookup(records["pkt"].to_numpy(dtype=np.int64)[rx])
            dst = records["dst"].astype(str).map(self.index).to_numpy()[rx]
            src = records["src"].astype(str).map(self.index).to_numpy()[rx]
            ok = pos & ~pd.isna(dst) & ~pd.isna(src)
            d, s = dst[ok].astype(np.int64), src[ok].astype(np.int64)
            self.heard[d, s] = True
            delivered = (records["outcome"].astype(str).to_numpy()[rx] == "delivered")[ok]
            d, s = d[delivered], s[delivered]
            rt, g = t[rx][ok][delivered], gen[ok][delivered]
            # counted as numpy.histogram does: half-open windows, the last one closed
            w = np.searchsorted(self.edges, g, side="right") - 1
            w[g == self.edges[-1]] = len(self.edges) - 2
            inside = (w >= 0) & (w < len(self.edges) - 1)
            np.add.at(self.counts, (d[inside], s[inside], w[inside]), 1)
            key = d * len(self.nodes) + s
            for k in np.unique(key):
                m = key == k
                pairs[(int(k) // len(self.nodes), int(k) % len(self.nodes))] = (rt[m], g[m])
        self._age_until(float(t[-1]), pairs)

    def finish(self) -> None:
        """Evaluate the grid points after the last record."""
        self._age_until(float(self.grid[-1]), {})

    def any_reception(self, dst: str, src: str | None = None) -> bool:
        """Whether ``dst`` received a position broadcast (delivered or lost) from ``src``
        (default: from anyone)."""
        if dst not in self.index or (src is not None and src not in self.index):
            return False
        row = self.heard[self.index[dst]]
        return bool(row.any() if src is None else row[self.index[src]])

    def receivers(self) -> list[str]:
        """The nodes that received a position broadcast, in node order."""
        return [n for k, n in enumerate(self.nodes) if self.heard[k].any()]

    def rate(self, dst: str, src: str) -> NDArray[np.float64]:
        """Deliveries from ``src`` at ``dst`` per second, per window."""
        return np.asarray(self.counts[self.index[dst], self.index[src]]
                          / np.diff(self.edges), dtype=float)

    def age_peak(self, dst: str, src: str) -> NDArray[np.float64]:
        """The largest age of ``dst``'s news of ``src`` in each window, s."""
        return np.asarray(self.peak[self.index[dst], self.index[src]], dtype=float)


def comms_windows(path: str | os.PathLike[str] | Path, nodes: Sequence[str], edges: Any,
                  per_window: int = 20, *, batch_bytes: int | None = None) -> CommsWindows:
    """:class:`CommsWindows` of a run's trace, read in batches (of ``batch_bytes`` of JSON,
    default ``trace.read``'s)."""
    from acomms_sim.trace.read import DEFAULT_BATCH_BYTES, read_batches

    acc = CommsWindows(nodes, edges, per_window)
    for batch in whole_times(read_batches(
            path, columns=("t", "ev", "pkt", "src", "dst", "t_gen", "msg", "outcome"),
            batch_bytes=batch_bytes or DEFAULT_BATCH_BYTES)):
        acc.add(batch)
    acc.finish()
    return acc

"""states.parquet and estimates.parquet, streamed to disk in row groups while a run goes.

Lives here: ``STATE_COLUMNS`` and ``ESTIMATE_COLUMNS`` (the two tables' columns),
``estimate_frame`` (estimate rows from the fleet's per-observer blocks, with the error's norm
and its NEES) and ``TableSink``, the sink of the fleet's recorder on the I/O side: it receives
each ``agent.recorder.Sample``, gathers the rows, and every ``group_rows`` rows writes them as
one row group (``pyarrow.parquet.ParquetWriter``) and hands them to the metric accumulators,
so a run's memory does not grow with its length. Not here: what the fleet samples
(``agent/recorder.py``) or the metrics' definitions (``analysis/metrics.py``).

The tables are the ones a run once built whole at the end: the same columns, dtypes and row
order (states sorted by ``t``, then ``id``; estimates in the order sampled: time, observer,
subject), ``id``, ``observer`` and ``subject`` categorical. Each file is written under a
hidden temporary name (see :mod:`acomms_sim.outdir`) and renamed when closed: a run stopped by
a signal closes it too (its footer written), so the folder holds valid tables of what was
simulated; a row group is written whole or not begun (``world.interrupts_deferred``).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from acomms_sim.outdir import PART_MARK
from acomms_sim.world import end_deferred, run_loop

if TYPE_CHECKING:
    import pyarrow.parquet as pq

    from acomms_sim.agent.recorder import EstimateBlock, Sample

__all__ = ["ESTIMATE_COLUMNS", "STATE_COLUMNS", "TableSink", "estimate_frame", "stacked_frame",
           "system_memory_pool"]

STATE_COLUMNS = ["t", "id", "x", "y", "z", "roll", "pitch", "yaw", "u", "v", "w", "p", "q", "r",
                 "ref_x", "ref_y", "ref_z", "ref_yaw"]
"""states.parquet: the 12 states, then the set-point each agent's autopilot tracks at ``t``
(position and yaw; NaN for the target and static nodes)."""
ESTIMATE_COLUMNS = ["t", "observer", "subject", "x", "y", "z", "var_x", "var_y", "var_z",
                    "cov_xy", "cov_xz", "cov_yz", "err_m", "nees"]
"""estimates.parquet: each observer's estimate of each subject's position, the upper triangle
of its covariance, the error's norm against the truth and its NEES."""
GROUP_ROWS = 1 << 16
"""Rows per row group of each table (a group of states for 24 agents is some 4 minutes of a
run at 10 Hz; of estimates, 12 s): what a run holds of its tables at any time."""

_COV = {(0, 0): "var_x", (1, 1): "var_y", (2, 2): "var_z", (0, 1): "cov_xy", (0, 2): "cov_xz",
        (1, 2): "cov_yz"}


def _categories(values: Sequence[str]) -> pd.CategoricalDtype:
    """The dtype ``astype("category")`` gives a column holding ``values``: sorted categories."""
    dtype = pd.Series(list(values), dtype=object).astype(str).astype("category").dtype
    assert isinstance(dtype, pd.CategoricalDtype)
    return dtype


def estimate_frame(blocks: list[tuple[Any, ...]],
                   dtype: pd.CategoricalDtype | None = None) -> pd.DataFrame:
    """estimates.parquet rows from the fleet's blocks ``(t, observer, subjects, estimates (m,
    3), covariances (m, 6: xx yy zz xy xz yz), truths (m, 3))``: adds the error's norm and its
    NEES ``e' P^-1 e`` (computed for all rows at once).

    ``observer`` and ``subject`` take the categorical ``dtype`` (default: the sorted names
    present). With ``dtype`` given, their codes are looked up name by name (a name outside it
    is missing, as ``astype`` makes it) instead of converting an array of strings, and the
    table is made in one go: at 24 agents the strings were most of a row group's cost.
    """
    if dtype is None or not blocks:
        return _estimate_frame_of_strings(blocks, dtype)
    m = [len(b[2]) for b in blocks]
    code = {c: k for k, c in enumerate(dtype.categories)}
    subject_codes: dict[tuple[str, ...], NDArray[np.int64]] = {}
    subjects = []
    for b in blocks:
        key = tuple(b[2])
        codes = subject_codes.get(key)
        if codes is None:
            codes = subject_codes[key] = _codes(code, key)
        subjects.append(codes)
    return _coded_frame(
        np.repeat([b[0] for b in blocks], m).astype(float),
        np.repeat(_codes(code, [b[1] for b in blocks]), m), np.concatenate(subjects),
        np.concatenate([b[3] for b in blocks]), np.concatenate([b[4] for b in blocks]),
        np.concatenate([b[5] for b in blocks]), dtype)


def stacked_frame(entries: list[tuple[Any, ...]], dtype: pd.CategoricalDtype) -> pd.DataFrame:
    """``estimate_frame`` of samples whose estimates came stacked ``(t, layout, positions (M,
    3), covariances (M, 6), truths (M, 3))``, one layout (``agent.recorder.EstimateLayout``)
    for all: the same rows, observer by observer within each sample, with the names' codes
    tiled from the layout's instead of gathered block by block."""
    layout = entries[0][1]
    code = {c: k for k, c in enumerate(dtype.categories)}
    k, M = len(entries), layout.rows
    return _coded_frame(
        np.repeat(np.array([e[0] for e in entries], dtype=float), M),
        np.tile(_codes(code, layout.observers), k), np.tile(_codes(code, layout.subjects), k),
        np.concatenate([e[2] for e in entries]), np.concatenate([e[3] for e in entries]),
        np.concatenate([e[4] for e in entries]), dtype)


def _codes(code: dict[str, int], names: Sequence[Any]) -> NDArray[np.int64]:
    """The categories' codes of ``names`` (-1, missing, for a name outside them)."""
    return np.array([code.get(str(n), -1) for n in names], dtype=np.int64)


def _coded_frame(t: NDArray[np.float64], observers: NDArray[np.int64],
                 subjects: NDArray[np.int64], est: NDArray[np.float64],
                 cov: NDArray[np.float64], truth: NDArray[np.float64],
                 dtype: pd.CategoricalDtype) -> pd.DataFrame:
    """The estimates table from its columns, the names as codes of ``dtype``: made in one go,
    the columns in their order (no insertion, no reordering copy)."""
    e = est - truth
    return pd.DataFrame({
        "t": t,
        "observer": pd.Categorical.from_codes(observers, dtype=dtype),
        "subject": pd.Categorical.from_codes(subjects, dtype=dtype), **_values(est, cov),
        "err_m": np.linalg.norm(e, axis=1), "nees": _nees(e, cov)}, columns=ESTIMATE_COLUMNS)


def _values(est: NDArray[np.float64], cov: NDArray[np.float64]) -> dict[str, Any]:
    """The estimates table's value columns, ``x`` to ``cov_yz``, from the positions (k, 3) and
    the covariances' upper triangles (k, 6)."""
    return {"x": est[:, 0], "y": est[:, 1], "z": est[:, 2],
            "var_x": cov[:, 0], "var_y": cov[:, 1], "var_z": cov[:, 2],
            "cov_xy": cov[:, 3], "cov_xz": cov[:, 4], "cov_yz": cov[:, 5]}


def _nees(e: NDArray[np.float64], cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """``e' P^-1 e`` per row, P the symmetric 3 x 3 of ``cov``'s xx yy zz xy xz yz
    (``_nees_rows``, compiled)."""
    out = np.empty(len(e))
    if len(e):
        _nees_rows(np.ascontiguousarray(e, dtype=np.float64),
                   np.ascontiguousarray(cov, dtype=np.float64), out)
    return out


def _nees_numpy(e: NDArray[np.float64], cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """``_nees`` in numpy: ``np.linalg.solve`` (LAPACK's ``dgesv``) and ``np.einsum``, the
    readable form the compiled one is checked against."""
    if not len(e):
        return np.zeros(0)
    P = np.empty((len(e), 3, 3))
    for k, (i, j) in enumerate(_COV):
        P[:, i, j] = P[:, j, i] = cov[:, k]
    return np.einsum("ki,ki->k", e, np.linalg.solve(P, e[..., None])[..., 0])


@numba.njit(cache=True, error_model="numpy")
def _nees_rows(e: NDArray[np.float64], cov: NDArray[np.float64],
               out: NDArray[np.float64]) -> None:  # pragma: no cover (compiled)
    """``_nees_numpy`` row by row, in the order of operations that numpy's wheel (OpenBLAS's
    ``dgesv``: ``getf2``'s left-looking LU with partial pivoting, the pivot's reciprocal
    scaling the column, then ``trsv`` forward and back, dividing by the diagonal) and its
    ``einsum`` (``(e0 x0 + e2 x2) + e1 x1``) take on this project's x86-64 machines: the same
    bits there (a million random covariances compared, docs/performance.md, twelfth pass;
    ``tests/trace`` checks them to rounding, as elsewhere they agree). 0.03 against 0.31 us a
    row (Golub & Van Loan, *Matrix Computations*, 4th ed., sec. 3.4, Gaussian elimination
    with partial pivoting)."""
    A = np.empty((3, 3))
    b = np.empty(3)
    piv = np.empty(3, dtype=np.int64)
    for r in range(e.shape[0]):
        c = cov[r]
        A[0, 0], A[1, 1], A[2, 2] = c[0], c[1], c[2]
        A[0, 1] = A[1, 0] = c[3]
        A[0, 2] = A[2, 0] = c[4]
        A[1, 2] = A[2, 1] = c[5]
        for j in range(3):  # getf2: column j, left-looking
            for i in range(j):  # the earlier rows' swaps
                q = piv[i]
                if q != i:
                    A[i, j], A[q, j] = A[q, j], A[i, j]
            for i in range(1, j):  # with L's unit lower triangle
                acc = 0.0
                for k in range(i):
                    acc += A[i, k] * A[k, j]
                A[i, j] -= acc
            for i in range(j, 3):  # the rest of the column (gemv)
                acc = 0.0
                for k in range(j):
                    acc += A[i, k] * A[k, j]
                A[i, j] -= acc
            q = j
            best = abs(A[j, j])
            for i in range(j + 1, 3):  # the first of the largest
                if abs(A[i, j]) > best:
                    best = abs(A[i, j])
                    q = i
            piv[j] = q
            if q != j:
                for k in range(j + 1):
                    A[j, k], A[q, k] = A[q, k], A[j, k]
            inv = 1.0 / A[j, j]
            for i in range(j + 1, 3):
                A[i, j] *= inv
        b[0], b[1], b[2] = e[r, 0], e[r, 1], e[r, 2]
        for j in range(3):
            q = piv[j]
            if q != j:
                b[j], b[q] = b[q], b[j]
        for j in range(3):  # L y = b
            for i in range(j + 1, 3):
                b[i] -= b[j] * A[i, j]
        for j in range(2, -1, -1):  # U x = y
            b[j] = b[j] / A[j, j]
            for i in range(j):
                b[i] -= b[j] * A[i, j]
        out[r] = (e[r, 0] * b[0] + e[r, 2] * b[2]) + e[r, 1] * b[1]


def _estimate_frame_of_strings(blocks: list[tuple[Any, ...]],
                               dtype: pd.CategoricalDtype | None) -> pd.DataFrame:
    """``estimate_frame`` with the names converted from strings (no ``dtype``, or no rows:
    the dtype of an empty table's names is what converting gives)."""
    m = [len(b[2]) for b in blocks]
    est = np.concatenate([b[3] for b in blocks]) if blocks else np.zeros((0, 3))
    cov = np.concatenate([b[4] for b in blocks]) if blocks else np.zeros((0, 6))
    truth = np.concatenate([b[5] for b in blocks]) if blocks else np.zeros((0, 3))
    raw = pd.DataFrame({
        "t": np.repeat([b[0] for b in blocks], m).astype(float),
        "observer": np.repeat([b[1] for b in blocks], m).astype(str),
        "subject": np.concatenate([b[2] for b in blocks]).astype(str) if blocks else [],
        **_values(est, cov)})
    e = est - truth
    raw["err_m"] = np.linalg.norm(e, axis=1)
    raw["nees"] = _nees(e, cov)
    raw = raw[ESTIMATE_COLUMNS]
    for col in ("observer", "subject"):
        raw[col] = raw[col].astype(dtype if dtype is not None else "category")
    return raw


@contextmanager
def system_memory_pool() -> Iterator[None]:
    """Arrow's allocations in this block from the system allocator (``malloc``), one thread:
    arrow's default pool (mimalloc) keeps what it frees for reuse, some 30 MB more resident
    memory over a 24-agent run's writes, and 50-70 MB over reading its 20 M estimate rows
    (``analysis.plot_data``). The previous default pool is restored after."""
    import pyarrow as pa

    previous = pa.default_memory_pool()
    pa.set_memory_pool(pa.system_memory_pool())
    try:
        yield
    finally:
        pa.set_memory_pool(previous)


class _Table:
    """One output table: row groups to a Parquet file (under a temporary name until closed),
    or kept in memory when there is no file.

    ``dictionary``: the columns Parquet dictionary-encodes (the time and the names, which
    repeat). Not the other floats: they hardly repeat, and Parquet's default (every column)
    built a dictionary for each until it overflowed and fell back to plain pages, five times
    the writing time of a 24-agent run's row group, and some 20 % larger files, for the same
    data (docs/performance.md).
    """

    def __init__(self, path: Path | None, dictionary: Sequence[str] = ()) -> None:
        self.path = path
        self.dictionary = list(dictionary)
        self.tmp = (path.with_name(f".{path.name}{PART_MARK}{os.getpid()}")
                    if path is not None else None)
        self.frames: list[pd.DataFrame] = []
        self._writer: pq.ParquetWriter | None = None
        self.rows = 0

    def write(self, frame: pd.DataFrame) -> None:
        self.rows += len(frame)
        if self.tmp is None:
            self.frames.append(frame)
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        if self._writer is None:
            table = pa.Table.from_pandas(frame, preserve_index=False, nthreads=1)
            self._writer = pq.ParquetWriter(self.tmp, table.schema,
                                            use_dictionary=self.dictionary)
        else:
            table = pa.Table.from_pandas(frame, schema=self._writer.schema,
                                         preserve_index=False, nthreads=1)
        self._writer.write_table(table)

    def close(self) -> None:
        """Write the footer and rename the file into place (idempotent)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            assert self.tmp is not None and self.path is not None
            os.replace(self.tmp, self.path)

    def frame(self) -> pd.DataFrame:
        """The rows kept in memory, as one table."""
        return pd.concat(self.frames, ignore_index=True)


class TableSink:
    """The sink of the fleet's recorder (``agent.recorder.RecordSink``) that streams
    states.parquet and estimates.parquet to ``out`` in row groups, or keeps them in memory when
    ``out`` is None.

    Parameters
    ----------
    vehicles : sequence of str
        The fleet's vehicles in agent order (empty when the run has none).
    statics : dict
        Node -> position (m) of every node that does not move: a states row each at the start
        and at the end of what was simulated.
    out : Path, optional
        The output folder; None keeps the tables (``tables()``).
    formation, estimation : optional
        Accumulators fed each row group: ``formation.add(t (k,), positions (k, n, 3), target
        (k, 3))`` and ``formation.formation(t, agreed)``; ``estimation.add(err_m, nees)``
        (``analysis.metrics.FormationAccumulator``, ``EstimationAccumulator``).
    group_rows : int, optional
        Rows per row group of each table (at most, but for one sample's rows); default
        :data:`GROUP_ROWS`.
    """

    takes_stacked = True
    """A sample's estimates may come stacked (``agent.recorder.Sample.stacked``)."""

    def __init__(self, vehicles: Sequence[str], statics: dict[str, tuple[float, float, float]],
                 out: Path | None = None, *, formation: Any = None, estimation: Any = None,
                 group_rows: int | None = None) -> None:
        self.vehicles = list(vehicles)
        self.statics = dict(statics)
        order = [*self.vehicles, "target"] if self.vehicles else []
        self._id_dtype = _categories([*order, *self.statics])
        self._est_dtype = _categories(self.vehicles)
        codes = {c: k for k, c in enumerate(self._id_dtype.categories)}
        # a sample's rows (the vehicles, then the target) sorted by id
        self._perm = np.array(sorted(range(len(order)), key=lambda k: order[k]), dtype=int)
        self._sample_len = len(self._perm)  # rows a sample adds to states.parquet
        self._sample_codes = np.array([codes[order[k]] for k in self._perm], dtype=np.int64)
        self._static_codes = np.array([codes[a] for a in self.statics], dtype=np.int64)
        self._static_rows = np.array([[*p, *[0.0] * 9, *[np.nan] * 4]
                                      for p in self.statics.values()]).reshape(-1, 16)
        self._start_pending = True  # the static rows at t = 0 are still to be written
        self.formation_acc = formation
        self.estimation_acc = estimation
        self.group_rows = int(group_rows if group_rows is not None else GROUP_ROWS)
        self.states = _Table(out / "states.parquet" if out is not None else None,
                             ("t", "id"))
        self.estimates = _Table(out / "estimates.parquet" if out is not None else None,
                                ("t", "observer", "subject"))
        self._samples: list[tuple[float, NDArray[np.float64]]] = []  # (t, state rows)
        self._blocks: list[tuple[Any, ...]] = []
        self._stacked: list[tuple[Any, ...]] = []  # (t, layout, positions, cov6, truths)
        self._block_rows = 0
        self.closed = False
        _nees(np.zeros((1, 3)), np.array([[1.0, 1.0, 1.0, 0.0, 0.0, 0.0]]))  # (loaded now)

    # -- what the fleet calls --------------------------------------------------------------
    def sample(self, s: Sample) -> None:
        # the state rows only (not the sample, which holds the estimates too); a recorder's
        # sample has them as one array of its own
        rows = s.rows
        if rows is None:
            n = len(s.ids)
            rows = np.empty((n + 1, 16))
            rows[:n, :12] = s.x
            rows[:n, 12:] = s.ref
            rows[n, :12] = s.target
            rows[n, 12:] = np.nan
        self.sample_parts(s.t, rows, s.stacked, s.estimates)

    def sample_parts(self, t: float, rows: NDArray[np.float64],
                     stacked: tuple[Any, ...] | None,
                     estimates: Sequence[EstimateBlock] = ()) -> None:
        """``sample`` of a sample given as its parts: ``rows`` (``Sample.rows``), ``stacked``
        and ``estimates`` (what ``agent.recorder.Recorder.record_stacked`` calls, without
        making the ``Sample``)."""
        # interrupts deferred (``world.interrupts_deferred``) inline: the context manager's
        # three calls were 2 % of paper-fig6's run (docs/performance.md, eleventh pass)
        loop = run_loop
        loop.deferred += 1
        try:
            samples = self._samples
            # the newest sample stays gathered: the static rows at the end may sort among it
            if (len(samples) + 1) * self._sample_len > self.group_rows:
                with system_memory_pool():
                    self._write_states(samples)
                self._samples = samples = []
            samples.append((t, rows))
            if stacked is not None:
                k = stacked[0].rows
                if k:
                    self._stacked.append((t, *stacked))
                    self._block_rows += k
            for block in estimates:
                if len(block[1]):
                    self._blocks.append((t, *block))
                    self._block_rows += len(block[1])
            if self._block_rows >= self.group_rows:
                with system_memory_pool():
                    self._write_estimates()
        finally:
            loop.deferred -= 1
            if loop.pending:
                end_deferred()

    def formation(self, t: float, agreed: bool) -> None:
        if self.formation_acc is not None:
            self.formation_acc.formation(t, agreed)

    # -- row groups ------------------------------------------------------------------------
    def _write_states(self, samples: list[tuple[float, NDArray[np.float64]]],
                      end: float | None = None) -> None:
        n = len(self.vehicles)
        k = len(samples)
        parts_t, parts_codes, parts_rows = [], [], []
        if k:
            t = np.array([s[0] for s in samples], dtype=float)
            rows = np.stack([s[1] for s in samples])  # (k, n + 1, 16): vehicles, then target
            parts_t.append(np.repeat(t, n + 1))
            parts_codes.append(np.tile(self._sample_codes, k))
            parts_rows.append(rows[:, self._perm].reshape(k * (n + 1), 16))
            if self.formation_acc is not None:
                self.formation_acc.add(t, rows[:, :n, :3], rows[:, n, :3])
        times = ([0.0] if self._start_pending else []) + ([] if end is None else [end])
        for when in sorted(set(times)):
            parts_t.append(np.full(len(self.statics), float(when)))
            parts_codes.append(self._static_codes)
            parts_rows.append(self._static_rows)
        self._start_pending = False
        t_all = np.concatenate(parts_t) if parts_t else np.zeros(0)
        codes = np.concatenate(parts_codes) if parts_codes else np.zeros(0, dtype=np.int64)
        rows = np.concatenate(parts_rows) if parts_rows else np.zeros((0, 16))
        if times and len(self.statics):  # static rows merged in: sort by time, then id
            order = np.lexsort((codes, t_all))
            t_all, codes, rows = t_all[order], codes[order], rows[order]
        frame = pd.DataFrame({"t": t_all,
                              "id": pd.Categorical.from_codes(codes, dtype=self._id_dtype),
                              **{c: rows[:, i] for i, c in enumerate(STATE_COLUMNS[2:])}})
        self.states.write(frame)

    def _write_estimates(self) -> None:
        blocks, self._blocks, self._block_rows = self._blocks, [], 0
        stacked, self._stacked = self._stacked, []
        if stacked and not blocks and all(e[1] is stacked[0][1] for e in stacked):
            frame = stacked_frame(stacked, self._est_dtype)  # (a run's samples all alike)
        else:
            if stacked:  # (samples of both kinds: in time order, observer by observer)
                blocks = sorted(blocks + [(e[0], *b) for e in stacked
                                          for b in e[1].split(*e[2:])],
                                key=lambda b: b[0])
            if not blocks:
                return
            frame = estimate_frame(blocks, self._est_dtype)
        if len(frame) == 0:
            return
        if self.estimation_acc is not None:
            self.estimation_acc.add(frame["err_m"].to_numpy(), frame["nees"].to_numpy())
        self.estimates.write(frame)

    # -- the end ---------------------------------------------------------------------------
    def close(self, end: float) -> None:
        """Write what is gathered, with the static nodes' rows at ``end`` (s, the last time
        simulated), and close both files (their footers written, renamed into place)."""
        if self.closed:
            return
        self.closed = True
        with system_memory_pool():
            try:
                self._write_states(self._samples, end=float(end))
                self._samples = []
                self._write_estimates()
                if self.estimates.rows == 0:  # a table with its columns and no rows
                    self.estimates.write(estimate_frame([]))
            finally:
                self.states.close()
                self.estimates.close()

    def tables(self) -> tuple[pd.DataFrame, pd.DataFrame]:
        """states and estimates, when kept in memory (``out`` None)."""
        return self.states.frame(), self.estimates.frame()

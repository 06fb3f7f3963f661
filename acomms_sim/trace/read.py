"""Reading packet traces (``trace.jsonl``) back: whole, in bounded batches, or as they grow.

Lives here: finding a run's trace, checking its header, the block parser (pyarrow's JSON reader,
multithreaded), typed pandas frames (categorical ids, events, outcomes and causes), tolerance of a
truncated last line, following a trace that a run is still writing, and export to Parquet / CSV.
Not here: statistics (:mod:`acomms_sim.analysis.trace_summary`), plots
(:mod:`acomms_sim.analysis.trace_plots`) or writing traces (``sinks.py``).

The record fields are those of CONTRACT.md and docs/trace-format.md. Every frame this module
returns has the columns of :data:`COLUMNS` in that order, whatever the record type (fields a
record does not carry are missing values), and ``frame.attrs["header"]`` holds the header line.
"""

from __future__ import annotations

import io
import json
import os
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.json as pj

from acomms_sim.trace.records import CAUSES as LOSS_CAUSES
from acomms_sim.trace.records import DROP_CAUSES

SCHEMA = "acomms-sim.trace/1"
"""The ``schema`` value of a trace header this reader understands."""

EVENTS: tuple[str, ...] = ("tx", "rx", "drop")
OUTCOMES: tuple[str, ...] = ("delivered", "lost")
CAUSES: tuple[str, ...] = tuple(dict.fromkeys(LOSS_CAUSES + DROP_CAUSES))
"""Every cause a record may carry: the reception losses, then ``queue_full``."""

COLUMNS: dict[str, str] = {
    "t": "float64",
    "ev": "category",
    "pkt": "int64",
    "src": "category",
    "dst": "category",
    "bytes": "Int64",
    "t_end": "float64",
    "msg": "category",
    "t_gen": "float64",
    "t_start": "float64",
    "dist_m": "float64",
    "delay_s": "float64",
    "outcome": "category",
    "cause": "category",
    "snr_db": "float64",
    "frames": "Int64",
    "frames_ok": "Int64",
    "range_m": "float64",
    "attempt": "Int64",
}
"""Frame columns, in order, with their pandas dtypes."""

CATEGORICAL = ("ev", "src", "dst", "msg", "outcome", "cause")
REQUIRED = ("t", "ev", "pkt", "src")
FIELDS_BY_EVENT: dict[str, tuple[str, ...]] = {
    "tx": ("t", "ev", "pkt", "src", "bytes", "t_end", "msg", "t_gen", "dst", "attempt"),
    "rx": ("t", "ev", "pkt", "src", "dst", "t_start", "dist_m", "delay_s", "outcome", "cause",
           "snr_db", "frames", "frames_ok", "range_m"),
    "drop": ("t", "ev", "pkt", "src", "cause", "bytes", "msg"),
}
"""The fields each record type carries, in the order the writer puts them."""

OPTIONAL_FIELDS: frozenset[str] = frozenset({"frames", "frames_ok", "range_m", "attempt"})
OPTIONAL_BY_EVENT: dict[str, frozenset[str]] = {
    "tx": OPTIONAL_FIELDS | {"dst", "attempt"}, "drop": OPTIONAL_FIELDS | {"msg"}}
"""Per record type, the fields the writer leaves out where they do not apply: a ``tx``'s
``dst`` (unicast packets only) and ``attempt`` (ARQ only), a ``drop``'s ``msg`` (left out for
the own-position broadcast)."""
"""Fields the writer puts only where they apply (frame errors in force, ranging on): a record
rebuilt from a frame leaves them out where they are missing, as the writer did."""

DEFAULT_BATCH_BYTES = 2 << 20

# The parser's buffers come from the system allocator: mimalloc (pyarrow's default) keeps
# freed blocks of every reader thread, which doubled the resident memory of a large read.
_POOL = pa.system_memory_pool()


class TraceError(ValueError):
    """A file that is not a readable trace; ``str()`` is one line ``PATH[:LINE]: what``."""


class TruncatedTraceWarning(UserWarning):
    """The last line of a trace was cut short (a run killed mid-write); it was ignored."""


class TraceIntegrityWarning(UserWarning):
    """Records a well-formed trace does not have: out of time order, a node id the header does
    not list, an unknown ``ev``, a reception without an outcome. One warning per kind per read,
    naming the line of the first and the count; ``strict=True`` makes the first an error
    (``acomms-sim trace ... --strict``: exit 2)."""


class _Integrity:
    """The checks of :class:`TraceIntegrityWarning`, batch after batch of one read."""

    def __init__(self, path: Path, header: dict[str, Any], strict: bool) -> None:
        self.path, self.strict = path, strict
        self.n_nodes = len(header.get("nodes", []) or [])
        self.has_nodes = bool(header.get("nodes"))
        self.row0 = 0
        self.last_t = -np.inf
        self.found: dict[str, list[Any]] = {}  # kind -> [count, first line, detail]

    def _note(self, kind: str, bad: np.ndarray, detail: Callable[[int], str]) -> None:
        hits = np.flatnonzero(bad)
        if not hits.size:
            return
        line = 2 + self.row0 + int(hits[0])
        if self.strict:
            raise TraceError(f"{self.path}:{line}: {kind}: {detail(int(hits[0]))}")
        entry = self.found.setdefault(kind, [0, line, detail(int(hits[0]))])
        entry[0] += int(hits.size)

    def check(self, frame: pd.DataFrame) -> None:
        t = frame["t"].to_numpy(dtype=float)
        prev = np.concatenate([[self.last_t], t[:-1]])
        self._note("out of time order", t < prev,
                   lambda i: f"t = {float(t[i])!r} comes after t = {float(prev[i])!r} "
                             "(expected records in non-decreasing t)")
        if len(t):
            self.last_t = max(self.last_t, float(np.nanmax(t))) if not np.isnan(t).all() \
                else self.last_t
        ev = frame["ev"]
        ev_codes = ev.cat.codes.to_numpy()
        self._note("unknown ev", ev_codes >= len(EVENTS),
                   lambda i: f"{ev.iloc[i]!r} (expected one of {', '.join(EVENTS)})")
        if self.has_nodes:
            for name in ("src", "dst"):
                if name not in frame.columns:
                    continue
                col = frame[name]
                codes = col.cat.codes.to_numpy()

                def unknown(i: int, col: pd.Series = col, name: str = name) -> str:
                    return (f"{name} {col.iloc[i]!r} is not a node of the header (expected "
                            "one of its nodes)")

                self._note("unknown node id", codes >= self.n_nodes, unknown)
        if "outcome" in frame.columns:
            out_codes = frame["outcome"].cat.codes.to_numpy()
            self._note("reception without an outcome", (ev_codes == 1) & (out_codes < 0),
                       lambda i: f"pkt {int(frame['pkt'].iloc[i])}: an rx record has no "
                                 "outcome (expected delivered or lost)")
        self.row0 += len(frame)

    def report(self) -> None:
        for kind, (count, line, detail) in self.found.items():
            more = f" (and {count - 1} more)" if count > 1 else ""
            warnings.warn(f"{self.path}:{line}: {kind}: {detail}{more}", TraceIntegrityWarning,
                          stacklevel=4)


def trace_path(run_or_path: str | os.PathLike[str]) -> Path:
    """The trace file of a run: ``RUN/trace.jsonl`` for a folder, else the path itself.

    Raises
    ------
    FileNotFoundError
        When the folder has no ``trace.jsonl`` or the file does not exist.
    """
    p = Path(run_or_path)
    if p.is_dir():
        p = p / "trace.jsonl"
        if not p.is_file():
            raise FileNotFoundError(f"{run_or_path}: no trace.jsonl in this folder")
    elif not p.exists():
        raise FileNotFoundError(f"{p}: no such file or directory")
    if not p.is_file():  # a FIFO or /dev/zero would block or never end
        raise FileNotFoundError(f"{p}: not a regular file (expected a run's folder or its "
                                "trace.jsonl)")
    return p


def run_dir(run_or_path: str | os.PathLike[str]) -> Path:
    """The run folder of ``run_or_path`` (the folder itself, or the trace's parent)."""
    p = Path(run_or_path)
    return p if p.is_dir() else p.parent


def _parse_header(path: Path, line: bytes) -> dict[str, Any]:
    try:
        header = json.loads(line)
    except ValueError:
        header = None
    if not isinstance(header, dict) or "schema" not in header:
        raise TraceError(f"{path}:1: not an acomms-sim trace (expected a first line "
                         f'{{"schema": "{SCHEMA}", ...}})')
    if header["schema"] != SCHEMA:
        raise TraceError(f"{path}:1: schema: unsupported trace schema {header['schema']!r} "
                         f"(expected {SCHEMA!r})")
    if not isinstance(header.get("nodes", []), list):
        raise TraceError(f"{path}:1: nodes: not a list (expected the node ids in agent order)")
    return header


def read_header(run_or_path: str | os.PathLike[str]) -> dict[str, Any]:
    """The header (line 1) of a trace, as a dict.

    Raises
    ------
    FileNotFoundError, TraceError
    """
    path = trace_path(run_or_path)
    with open(path, "rb") as fh:
        line = fh.readline()
    if not line:
        raise TraceError(f"{path}: empty file (expected an acomms-sim trace)")
    if not line.endswith(b"\n"):
        raise TraceError(f"{path}:1: the header line is incomplete (a run that is just starting?)")
    return _parse_header(path, line)


def _body_span(path: Path, fh: io.BufferedReader, *, warn: bool = True) -> tuple[int, int]:
    """Byte offsets ``[start, end)`` of the complete record lines after the header."""
    fh.seek(0)
    header_line = fh.readline()
    start = len(header_line)
    size = os.fstat(fh.fileno()).st_size
    if size <= start:
        return start, start
    fh.seek(size - 1)
    if fh.read(1) == b"\n":
        return start, size
    # The last line has no newline: find where it begins, reading backwards in chunks.
    pos, tail = size, b""
    while pos > start:
        step = min(1 << 16, pos - start)
        pos -= step
        fh.seek(pos)
        tail = fh.read(step) + tail
        cut = tail.rfind(b"\n")
        if cut >= 0:
            pos += cut + 1
            tail = tail[cut + 1:]
            break
    try:
        complete = isinstance(json.loads(tail), dict)
    except ValueError:
        complete = False
    if complete:  # only the final newline is missing
        return start, size
    if warn:
        warnings.warn(f"{path}: the last line is incomplete ({len(tail)} bytes) and was ignored; "
                      "the run was probably stopped while writing", TruncatedTraceWarning,
                      stacklevel=3)
    return start, pos


class _Window(io.RawIOBase):
    """A read-only view of bytes ``[start, end)`` of an open file."""

    def __init__(self, fh: io.BufferedReader, start: int, end: int) -> None:
        self._fh, self._pos, self._end = fh, start, end

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        n = min(len(buffer), self._end - self._pos)
        if n <= 0:
            return 0
        self._fh.seek(self._pos)
        data = self._fh.read(n)
        buffer[: len(data)] = data
        self._pos += len(data)
        return len(data)


def _arrow_schema(columns: Sequence[str]) -> pa.Schema:
    # Integers are parsed as float64 (exact below 2**53) so that ``"bytes": 32.0`` is accepted;
    # _to_frame checks they are whole.
    return pa.schema([(c, pa.string() if COLUMNS[c] == "category" else pa.float64())
                      for c in columns])


def _check_columns(columns: Iterable[str] | None) -> list[str]:
    if columns is None:
        return list(COLUMNS)
    wanted = set(columns) | set(REQUIRED)
    unknown = wanted - set(COLUMNS)
    if unknown:
        raise ValueError(f"unknown trace columns {sorted(unknown)} (expected some of "
                         f"{list(COLUMNS)})")
    return [c for c in COLUMNS if c in wanted]


def _locate_error(path: Path, fh: io.BufferedIOBase, start: int, end: int, err: Exception,
                  first_line: int) -> TraceError:
    """Re-read ``[start, end)`` line by line to name the line a parse error is on."""
    fh.seek(start)
    lineno = first_line
    while fh.tell() < end:
        raw = fh.readline()
        if raw.strip():
            try:
                rec = json.loads(raw)
            except json.JSONDecodeError as e:
                return TraceError(f"{path}:{lineno}: not valid JSON ({e.msg})")
            if not isinstance(rec, dict):
                return TraceError(f"{path}:{lineno}: not a JSON object (expected a record)")
            for name in REQUIRED:
                if rec.get(name) is None:
                    return TraceError(f"{path}:{lineno}: {name}: missing (every record has "
                                      f"{', '.join(REQUIRED)})")
            for name, value in rec.items():
                kind = COLUMNS.get(name)
                if kind is None or value is None:
                    continue
                text = kind == "category"
                ok = (isinstance(value, str) if text
                      else isinstance(value, int | float) and not isinstance(value, bool))
                if kind in ("int64", "Int64") and isinstance(value, float) \
                        and not value.is_integer():
                    ok = False
                if not ok:
                    want = "a string" if text else ("an integer" if "nt" in kind else "a number")
                    return TraceError(f"{path}:{lineno}: {name}: {value!r} has the wrong type "
                                      f"(expected {want})")
        lineno += 1
    return TraceError(f"{path}: cannot parse the trace ({err})")


class _Categories:
    """Running category lists, so every batch of one read shares (growing) categories."""

    def __init__(self, header: dict[str, Any]) -> None:
        nodes = [str(n) for n in header.get("nodes", [])]
        ids = list(nodes)  # one list for src and dst, so ids compare across the columns
        self.lists: dict[str, list[str]] = {
            "ev": list(EVENTS), "src": ids, "dst": ids, "msg": [],
            "outcome": list(OUTCOMES), "cause": list(CAUSES),
        }
        self._cache: dict[str, tuple[int, pa.Array, pd.CategoricalDtype]] = {}

    def _lookup(self, name: str) -> tuple[pa.Array, pd.CategoricalDtype]:
        cats = self.lists[name]
        hit = self._cache.get(name)
        if hit is None or hit[0] != len(cats):  # lists only grow
            hit = (len(cats), pa.array(cats, pa.string()),
                   pd.CategoricalDtype(pd.Index(cats, dtype=object)))
            self._cache[name] = hit
        return hit[1], hit[2]

    def encode(self, name: str, arr: pa.Array | pa.ChunkedArray) -> pd.Categorical:
        value_set, dtype = self._lookup(name)
        codes = pc.index_in(arr, value_set=value_set)
        if codes.null_count > arr.null_count:  # values not seen before: extend the list
            unknown = pc.and_(pc.is_null(codes), pc.is_valid(arr))
            extra = sorted(set(pc.unique(pc.filter(arr, unknown)).to_pylist()))
            self.lists[name].extend(extra)
            value_set, dtype = self._lookup(name)
            codes = pc.index_in(arr, value_set=value_set)
        np_codes = pc.fill_null(codes, -1).to_numpy(zero_copy_only=False).astype(np.int32)
        return pd.Categorical.from_codes(np_codes, dtype=dtype, validate=False)


def _to_frame(table: pa.Table | pa.RecordBatch, cats: _Categories, header: dict[str, Any],
              path: Path) -> pd.DataFrame:
    data: dict[str, Any] = {}
    for name in table.schema.names:
        col = table.column(name)
        if name in REQUIRED and col.null_count:
            raise TraceError(f"{path}: {name}: missing in {col.null_count} record(s) (every "
                             f"record has {', '.join(REQUIRED)})")
        if name in CATEGORICAL:
            data[name] = cats.encode(name, col)
        elif COLUMNS.get(name) in ("int64", "Int64"):
            values = col.to_numpy(zero_copy_only=False)
            whole = np.isnan(values) | (values == np.floor(values))
            if not whole.all():
                bad = float(values[~whole][0])
                raise TraceError(f"{path}: {name}: {bad!r} is not an integer")
            data[name] = values.astype(np.int64) if name == "pkt" else \
                pd.array(values, dtype="Int64")
        else:
            data[name] = col.to_numpy(zero_copy_only=False).astype(np.float64)
    frame = pd.DataFrame(data)
    frame.attrs["header"] = header
    return frame


def _empty_frame(columns: Sequence[str], cats: _Categories, header: dict[str, Any],
                 path: Path) -> pd.DataFrame:
    schema = _arrow_schema(columns)
    empty = pa.table({f.name: pa.array([], f.type) for f in schema})
    return _to_frame(empty, cats, header, path)


WINDOW_BLOCKS = 4
"""A read's parser is given ``WINDOW_BLOCKS`` blocks of the file at a time (a new parser for
each such window, cut at a line's end): arrow's JSON reader reads up to 32 blocks ahead of
what has been taken from it, 64 MB of an hour's trace of 24 agents held as it was read."""


def _arrow_batches(path: Path, fh: io.BufferedReader, start: int, end: int,
                   columns: Sequence[str], batch_bytes: int) -> Iterator[pa.RecordBatch]:
    opts = pj.ParseOptions(explicit_schema=_arrow_schema(columns),
                           unexpected_field_behavior="ignore")
    ropts = pj.ReadOptions(block_size=batch_bytes, use_threads=False)
    pos = start
    while pos < end:
        stop = min(end, pos + max(1, batch_bytes) * WINDOW_BLOCKS)
        if stop < end:  # to the end of the line the window's last byte is on
            fh.seek(stop - 1)
            fh.readline()
            stop = min(end, fh.tell())
        window = io.BufferedReader(_Window(fh, pos, stop), buffer_size=1 << 20)
        try:
            reader = pj.open_json(window, read_options=ropts, parse_options=opts,
                                  memory_pool=_POOL)
            yield from reader
        except (pa.ArrowInvalid, pa.ArrowTypeError) as err:
            raise _locate_error(path, fh, start, end, err, first_line=2) from None
        pos = stop


def read_batches(run_or_path: str | os.PathLike[str], *, columns: Iterable[str] | None = None,
                 batch_bytes: int = DEFAULT_BATCH_BYTES,
                 strict: bool = False) -> Iterator[pd.DataFrame]:
    """Stream a trace as frames of bounded size (for traces larger than memory).

    Parameters
    ----------
    run_or_path : str or Path
        A run folder (its ``trace.jsonl`` is read) or a trace file.
    columns : iterable of str, optional
        Read only these columns (and ``t, ev, pkt, src``, always); default all of
        :data:`COLUMNS`. Fewer columns parse faster and take less memory.
    batch_bytes : int
        Approximate bytes of JSON per batch (about 6,000 records per MiB).

    Yields
    ------
    pandas.DataFrame
        Records in file order. Categorical columns share one set of categories across the
        batches of a read, which can only grow (an id not in the header is appended when first
        seen): use :func:`concat` to join batches.

    strict : bool
        Raise TraceError at the first record that :class:`TraceIntegrityWarning` is about,
        instead of warning once the read is complete.

    Warns
    -----
    TruncatedTraceWarning
        When the last line is incomplete; it is skipped.
    TraceIntegrityWarning
        Records out of time order, node ids not in the header, unknown ``ev`` values, rx
        records without an outcome (checked among the columns read); after the last batch.

    Raises
    ------
    FileNotFoundError, TraceError
    """
    path = trace_path(run_or_path)
    header = read_header(path)
    cols = _check_columns(columns)
    cats = _Categories(header)
    integrity = _Integrity(path, header, strict)
    with open(path, "rb") as fh:
        start, end = _body_span(path, fh)
        for batch in _arrow_batches(path, fh, start, end, cols, batch_bytes):
            if batch.num_rows:
                frame = _to_frame(batch, cats, header, path)
                integrity.check(frame)
                yield frame
    integrity.report()


def concat(frames: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """Join frames of one trace, aligning their categories (later batches may have more)."""
    frames = list(frames)
    if not frames:
        raise ValueError("no frames to concatenate")
    if len(frames) == 1:
        return frames[0]
    last = frames[-1]
    columns = list(last.columns)
    data: dict[str, Any] = {}
    for name in columns:
        cols = [f[name] for f in frames]
        if isinstance(cols[-1].dtype, pd.CategoricalDtype):
            final = list(cols[-1].cat.categories)
            if all(list(c.cat.categories) == final[:len(c.cat.categories)] for c in cols):
                # Categories only grow by appending, so earlier codes stay valid.
                codes = np.concatenate([c.cat.codes.to_numpy() for c in cols])
                data[name] = pd.Categorical.from_codes(codes, dtype=cols[-1].dtype,
                                                       validate=False)
            else:
                data[name] = pd.concat([c.cat.set_categories(final) for c in cols],
                                       ignore_index=True)
        else:
            data[name] = pd.concat(cols, ignore_index=True) if cols[-1].dtype == "Int64" \
                else np.concatenate([c.to_numpy() for c in cols])
    out = pd.DataFrame(data)
    out.attrs["header"] = frames[0].attrs.get("header", {})
    return out


def read(run_or_path: str | os.PathLike[str], *, columns: Iterable[str] | None = None,
         batch_bytes: int = DEFAULT_BATCH_BYTES, strict: bool = False) -> pd.DataFrame:
    """Read a whole trace into one typed frame.

    Parameters
    ----------
    run_or_path : str or Path
        A run folder or a ``trace.jsonl``.
    columns : iterable of str, optional
        Only these columns (``t, ev, pkt, src`` are always read).
    batch_bytes : int
        Parser block size; see :func:`read_batches`.
    strict : bool
        See :func:`read_batches`.

    Returns
    -------
    pandas.DataFrame
        One row per record, in file order, with the columns of :data:`COLUMNS`: times and
        distances float64 (NaN where a record type lacks the field), ``pkt`` int64, ``bytes``
        nullable Int64, and ``ev, src, dst, msg, outcome, cause`` categorical (``src`` and
        ``dst`` share the header's node order as categories; causes are in :data:`CAUSES`
        order). ``frame.attrs["header"]`` is the header line.

    Examples
    --------
    >>> import acomms_sim.trace as trace
    >>> df = trace.read("runs/paper-fig5")                                  # doctest: +SKIP
    >>> df[(df.ev == "rx") & (df.cause == "collision")].groupby("dst").size()  # doctest: +SKIP
    """
    path = trace_path(run_or_path)
    header = read_header(path)
    frames = list(read_batches(path, columns=columns, batch_bytes=batch_bytes, strict=strict))
    if not frames:
        return _empty_frame(_check_columns(columns), _Categories(header), header, path)
    return concat(frames)


def parse_records(lines: bytes, header: dict[str, Any], *,
                  columns: Iterable[str] | None = None,
                  categories: _Categories | None = None,
                  path: str | os.PathLike[str] = "<records>") -> pd.DataFrame:
    """Parse complete JSON record lines (bytes, no header) into a typed frame.

    Parameters
    ----------
    lines : bytes
        Record lines, each ending in a newline.
    header : dict
        The trace header (for the node categories).
    columns : iterable of str, optional
    categories : optional
        Shared running categories (used by :func:`follow`).
    path : str
        A name for error messages.
    """
    cols = _check_columns(columns)
    cats = categories or _Categories(header)
    p = Path(path)
    if not lines.strip():
        return _empty_frame(cols, cats, header, p)
    opts = pj.ParseOptions(explicit_schema=_arrow_schema(cols), unexpected_field_behavior="ignore")
    try:
        table = pj.read_json(io.BytesIO(lines), parse_options=opts)
    except (pa.ArrowInvalid, pa.ArrowTypeError) as err:
        raise _locate_error(p, io.BytesIO(lines), 0, len(lines), err, first_line=1) from None
    return _to_frame(table, cats, header, p)


def follow(run_or_path: str | os.PathLike[str], *, columns: Iterable[str] | None = None,
           poll_s: float = 0.5, stop: Callable[[], bool] | None = None,
           from_start: bool = True) -> Iterator[pd.DataFrame]:
    """Follow a trace that a run is still writing, yielding new records as they appear.

    Only complete lines are read: a line the writer has half written waits for the next poll.

    Parameters
    ----------
    run_or_path : str or Path
        A run folder or a trace file; waits for the file and its header to appear.
    columns : iterable of str, optional
    poll_s : float
        s of wall time between looks at the file.
    stop : callable, optional
        Called when no new data is there; following ends (after a last read) when it returns
        True. Default: the run folder holds ``metrics.json``, which ``run`` writes when done.
    from_start : bool
        Yield the records already in the file first (else only those written from now on).

    Yields
    ------
    pandas.DataFrame
        The new records since the last yield (never empty).
    """
    p = Path(run_or_path)
    folder = run_dir(p)
    path = p / "trace.jsonl" if p.is_dir() else p

    def _done() -> bool:
        return stop() if stop is not None else (folder / "metrics.json").exists()

    header: dict[str, Any] | None = None
    while header is None:
        try:
            header = read_header(path)
        except (FileNotFoundError, TraceError) as err:
            if isinstance(err, TraceError) and "incomplete" not in str(err) \
                    and "empty file" not in str(err):
                raise
            if _done():
                raise
            time.sleep(poll_s)
    cats = _Categories(header)
    with open(path, "rb") as fh:
        offset = len(fh.readline())
        if not from_start:
            offset = os.fstat(fh.fileno()).st_size
            fh.seek(offset)
            offset += len(fh.readline()) if offset else 0
        pending = b""
        while True:
            size = os.fstat(fh.fileno()).st_size
            if size < offset:
                raise TraceError(f"{path}: the file shrank while being followed (rewritten by a "
                                 "new run?)")
            if size > offset:
                fh.seek(offset)
                chunk = pending + fh.read(size - offset)
                offset = size
                cut = chunk.rfind(b"\n") + 1
                pending, chunk = chunk[cut:], chunk[:cut]
                if chunk:
                    frame = parse_records(chunk, header, columns=columns, categories=cats,
                                          path=path)
                    if len(frame):
                        yield frame
                continue
            if _done():
                # The writer has finished: read what it wrote since the last look, then stop.
                if os.fstat(fh.fileno()).st_size > offset:
                    continue
                if pending.strip():
                    warnings.warn(f"{path}: the last line is incomplete ({len(pending)} bytes) "
                                  "and was ignored", TruncatedTraceWarning, stacklevel=2)
                return
            time.sleep(poll_s)


def select(records: pd.DataFrame, *, src: Iterable[str] | None = None,
           dst: Iterable[str] | None = None, outcome: str | None = None,
           cause: Iterable[str] | None = None, t0: float | None = None, t1: float | None = None,
           msg: Iterable[str] | None = None, ev: Iterable[str] | None = None,
           pkt: Iterable[int] | None = None,
           msg_of: dict[int, str] | None = None) -> pd.DataFrame:
    """The records matching every given filter (the filters of ``acomms-sim trace list``).

    Parameters
    ----------
    records : pandas.DataFrame
        A trace frame.
    src, dst : iterable of str, optional
        Sender ids; receiver ids (only ``rx`` records have a ``dst``, so ``dst`` keeps only
        receptions).
    outcome : {"delivered", "lost"}, optional
        Keeps only receptions with this outcome.
    cause : iterable of str, optional
        Receptions lost to, or drops for, one of these causes.
    t0, t1 : float, optional
        s, keep ``t0 <= t <= t1``.
    msg : iterable of str, optional
        Message kinds: ``tx`` records of that kind, and the ``rx`` / ``drop`` records of their
        packets (looked up in ``msg_of``, else in the frame's own ``tx`` records).
    ev : iterable of str, optional
        Record types (``tx``, ``rx``, ``drop``).
    pkt : iterable of int, optional
        Packet numbers.
    msg_of : dict, optional
        pkt -> message kind, for a frame that is one batch of a longer trace.

    Returns
    -------
    pandas.DataFrame
        The matching rows, in file order, index kept.
    """
    keep = np.ones(len(records), dtype=bool)

    def among(name: str, values: Iterable[Any]) -> np.ndarray:
        return records[name].isin(list(values)).to_numpy()

    if src is not None:
        keep &= among("src", src)
    if dst is not None:
        keep &= among("dst", dst)
    if outcome is not None:
        keep &= (records["outcome"] == outcome).to_numpy()
    if cause is not None:
        keep &= among("cause", cause)
    if ev is not None:
        keep &= among("ev", ev)
    if pkt is not None:
        keep &= among("pkt", [int(p) for p in pkt])
    if t0 is not None:
        keep &= (records["t"] >= t0).to_numpy()
    if t1 is not None:
        keep &= (records["t"] <= t1).to_numpy()
    if msg is not None:
        kinds = {str(m) for m in msg}
        if msg_of is None:
            msg_of = packet_kinds(records)
        wanted = [p for p, kind in msg_of.items() if kind in kinds]
        keep &= among("pkt", wanted)
    return records[keep]


def packet_kinds(records: pd.DataFrame, into: dict[int, str] | None = None) -> dict[int, str]:
    """pkt -> message kind (``msg``) of the ``tx`` and ``drop`` records in ``records`` (added
    to ``into``); a ``drop`` without ``msg`` (of a packet never on air) is the own-position
    broadcast's."""
    out = {} if into is None else into
    if "msg" not in records.columns:
        return out
    ev = records["ev"]
    drops = records[(ev == "drop").to_numpy()]
    if len(drops):
        kinds = drops["msg"].astype(object).fillna("position").tolist()
        for pkt, kind in zip(drops["pkt"].tolist(), kinds, strict=True):
            out.setdefault(pkt, kind)
    tx = records[(ev == "tx").to_numpy()]
    if len(tx):
        out.update(zip(tx["pkt"].tolist(), tx["msg"].astype(object).tolist(), strict=True))
    return out


def to_records(frame: pd.DataFrame) -> Iterator[dict[str, Any]]:
    """The frame's rows as trace records (dicts with each record type's fields, in order).

    Missing values become ``None``; this is the inverse of parsing, up to integer-valued floats.
    """
    cols = list(frame.columns)
    for row in frame.itertuples(index=False, name=None):
        values = dict(zip(cols, row, strict=True))
        ev = str(values["ev"])
        fields = FIELDS_BY_EVENT.get(ev, tuple(cols))
        optional = OPTIONAL_BY_EVENT.get(ev, OPTIONAL_FIELDS)
        rec: dict[str, Any] = {}
        for name in fields:
            if name not in values:
                continue
            v = values[name]
            if v is None or v is pd.NA or (isinstance(v, float) and np.isnan(v)):
                if name in optional:
                    continue
                v = None
            elif isinstance(v, np.integer):
                v = int(v)
            elif isinstance(v, np.floating):
                v = float(v)
            rec[name] = v
        yield rec


def export(run_or_path: str | os.PathLike[str], out: str | os.PathLike[str] | None = None, *,
           fmt: str | None = None, overwrite: bool = False,
           batch_bytes: int = DEFAULT_BATCH_BYTES) -> Path:
    """Write a trace as Parquet or CSV, one row per record, streaming in batches.

    Parameters
    ----------
    run_or_path : str or Path
        A run folder or a ``trace.jsonl``.
    out : str or Path, optional
        The output file; default ``trace.parquet`` / ``trace.csv`` beside the trace.
    fmt : {"parquet", "csv"}, optional
        Default from ``out``'s suffix, else parquet.
    overwrite : bool
        Replace an existing ``out`` (else FileExistsError).

    Returns
    -------
    Path
        The file written. Parquet keeps the column types (categoricals as dictionaries) and
        stores the header as JSON in the schema metadata key ``acomms_sim.trace.header``.
    """
    path = trace_path(run_or_path)
    if fmt is None:
        fmt = Path(out).suffix.lstrip(".").lower() if out is not None else "parquet"
        fmt = fmt if fmt in ("parquet", "csv") else "parquet"
    if fmt not in ("parquet", "csv"):
        raise ValueError(f"format: {fmt!r} is not supported (expected parquet or csv)")
    target = Path(out) if out is not None else path.with_suffix("." + fmt)
    if target.exists() and not overwrite:
        raise FileExistsError(f"{target}: already exists (use --force to replace it)")
    header = read_header(path)
    tmp = target.with_name(target.name + ".part")
    batches = read_batches(path, batch_bytes=batch_bytes)
    if fmt == "csv":
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            first = True
            for frame in batches:
                frame.to_csv(fh, index=False, header=first)
                first = False
            if first:
                fh.write(",".join(COLUMNS) + "\n")
    else:
        import pyarrow.parquet as pq

        arrow = {"float64": pa.float64(), "int64": pa.int64(), "Int64": pa.int64(),
                 "category": pa.dictionary(pa.int32(), pa.string())}
        fields = [pa.field(c, arrow[kind]) for c, kind in COLUMNS.items()]
        schema = pa.schema(fields, metadata={"acomms_sim.trace.header": json.dumps(header)})
        with pq.ParquetWriter(tmp, schema) as writer:
            for frame in batches:
                writer.write_table(pa.Table.from_pandas(frame, schema=schema,
                                                        preserve_index=False))
    tmp.replace(target)
    return target

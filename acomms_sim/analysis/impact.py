"""What the comms cost the mission: estimation error joined with packet fate and AoI.

Lives here: pure functions joining a trace with ``states.parquet`` (the truth) and
``estimates.parquet`` (what each agent believes about each other agent): the estimation error of
every estimate sample with the age of information behind it, the error just before and just
after each delivered packet, how the error grew through each gap between deliveries, and
:func:`impact_summary`, the figures of ``acomms-sim trace impact`` (and of the run summary).
Not here: plots (:func:`acomms_sim.analysis.trace_plots.impact_plot`).

Definitions:

- estimation error of ``observer`` about ``subject`` at t = the 3-D distance between the
  observer's estimate (x, y, z) and the subject's true position, linearly interpolated in
  states.parquet at t;
- AoI of the observer about the subject at t: as in
  :mod:`acomms_sim.analysis.trace_summary` (deliveries on the link subject -> observer);
- for a packet delivered at t_r: the error *before* is that of the last estimate sample with
  t < t_r; *after* is that of the last sample at exactly t_r if there is one (an estimator that
  logs its update), else the first sample after t_r.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from acomms_sim.analysis.trace_summary import aoi_at, receptions, run_duration
from acomms_sim.trace.read import read, read_header, run_dir, trace_path

STATE_COLUMNS = ("t", "id", "x", "y", "z")
ESTIMATE_COLUMNS = ("t", "observer", "subject", "x", "y", "z")


class RunFilesError(ValueError):
    """A run folder without the files (or columns) an analysis needs; one line of text."""


def load_run_tables(run: str | os.PathLike[str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``states.parquet`` and ``estimates.parquet`` of a run (only the columns used here).

    Raises
    ------
    FileNotFoundError
        When either file is missing.
    RunFilesError
        When a file lacks a needed column.
    """
    folder = run_dir(run)
    tables = []
    for name, cols in (("states.parquet", STATE_COLUMNS), ("estimates.parquet", ESTIMATE_COLUMNS)):
        path = folder / name
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such file (trace impact needs states.parquet "
                                    "and estimates.parquet beside trace.jsonl)")
        import pyarrow.parquet as pq

        have = set(pq.read_schema(path).names)
        missing = [c for c in cols if c not in have]
        if missing:
            raise RunFilesError(f"{path}: missing column(s) {', '.join(missing)} (expected "
                                f"{', '.join(cols)})")
        tables.append(pd.read_parquet(path, columns=list(cols)))
    return tables[0], tables[1]


def estimation_errors(states: pd.DataFrame, estimates: pd.DataFrame) -> pd.DataFrame:
    """The error of every estimate sample against the subject's interpolated true position.

    Parameters
    ----------
    states : pandas.DataFrame
        Columns ``t, id, x, y, z`` (states.parquet).
    estimates : pandas.DataFrame
        Columns ``t, observer, subject, x, y, z`` (estimates.parquet).

    Returns
    -------
    pandas.DataFrame
        Columns ``t, observer, subject, error_m``, sorted by observer, subject and t; samples
        whose subject has no states, and self-estimates, are left out.
    """
    est = estimates.assign(observer=estimates["observer"].astype(str),
                           subject=estimates["subject"].astype(str))
    est = est[est["observer"] != est["subject"]]
    st = states.assign(id=states["id"].astype(str))
    parts = []
    truth = {name: g.sort_values("t") for name, g in st.groupby("id", sort=False)}
    for key, g in est.groupby(["observer", "subject"], sort=True):
        obs, subj = _pair(key)
        tr = truth.get(subj)
        if tr is None or not len(tr):
            continue
        g = g.sort_values("t", kind="stable")
        t = g["t"].to_numpy(dtype=float)
        tt = tr["t"].to_numpy(dtype=float)
        diff = np.column_stack([g[c].to_numpy(dtype=float)
                                - np.interp(t, tt, tr[c].to_numpy(dtype=float))
                                for c in ("x", "y", "z")])
        parts.append(pd.DataFrame({"t": t, "observer": obs, "subject": subj,
                                   "error_m": np.linalg.norm(diff, axis=1)}))
    if not parts:
        return pd.DataFrame({"t": pd.Series(dtype=float), "observer": pd.Series(dtype=object),
                             "subject": pd.Series(dtype=object),
                             "error_m": pd.Series(dtype=float)})
    return pd.concat(parts, ignore_index=True)


def _pair(key: Any) -> tuple[str, str]:
    """A two-level groupby key as a pair of strings."""
    return str(key[0]), str(key[1])


def _deliveries(records: pd.DataFrame) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """(observer = dst, subject = src) -> delivery times and generation times, sorted by time."""
    rx = receptions(records)
    rx = rx[rx["outcome"] == "delivered"]
    out = {}
    for key, g in rx.groupby([rx["src"].astype(str), rx["dst"].astype(str)], sort=False):
        s, d = _pair(key)
        g = g.sort_values("t", kind="stable")
        out[(d, s)] = (g["t"].to_numpy(dtype=float), g["t_gen"].to_numpy(dtype=float))
    return out


def error_vs_aoi(records: pd.DataFrame, errors: pd.DataFrame) -> pd.DataFrame:
    """``errors`` (:func:`estimation_errors`) with the AoI behind each sample (``aoi_s``)."""
    deliveries = _deliveries(records)
    out = errors.copy()
    aoi = np.empty(len(out))
    for key, idx in out.groupby(["observer", "subject"], sort=False).indices.items():
        r, g = deliveries.get(_pair(key), (np.zeros(0), np.zeros(0)))
        aoi[idx] = aoi_at(out["t"].to_numpy(dtype=float)[idx], r, g)
    out["aoi_s"] = aoi
    return out


def update_effects(records: pd.DataFrame, errors: pd.DataFrame) -> pd.DataFrame:
    """For each delivered packet, the receiver's error about the sender before and after it.

    Returns
    -------
    pandas.DataFrame
        One row per delivered reception whose pair has estimates: ``pkt, src, dst, t`` (the
        delivery), ``aoi_before_s, aoi_after_s``, ``t_before, error_before_m``, ``t_after,
        error_after_m`` (NaN when there is no such sample) and ``reduction_m`` (before -
        after).
    """
    deliveries = receptions(records)
    deliveries = deliveries[deliveries["outcome"] == "delivered"]
    by_pair = {_pair(k): g for k, g in errors.groupby(["observer", "subject"], sort=False)}
    pairs = _deliveries(records)
    rows = []
    for key, g in deliveries.groupby([deliveries["src"].astype(str),
                                      deliveries["dst"].astype(str)], sort=False):
        s, d = _pair(key)
        e = by_pair.get((d, s))
        if e is None:
            continue
        ts = e["t"].to_numpy(dtype=float)
        err = e["error_m"].to_numpy(dtype=float)
        r_all, g_all = pairs[(d, s)]
        r = g["t"].to_numpy(dtype=float)
        before = np.searchsorted(ts, r, side="left") - 1
        right = np.searchsorted(ts, r, side="right")
        exact = (right > 0) & (ts[np.maximum(right - 1, 0)] == r)
        after = np.where(exact, right - 1, right)
        has_b, has_a = before >= 0, after < ts.size

        def pick(values: np.ndarray, idx: np.ndarray, ok: np.ndarray) -> np.ndarray:
            return np.where(ok, values[np.clip(idx, 0, max(values.size - 1, 0))], np.nan) \
                if values.size else np.full(idx.size, np.nan)

        eb, ea = pick(err, before, has_b), pick(err, after, has_a)
        rows.append(pd.DataFrame({
            "pkt": g["pkt"].to_numpy(), "src": s, "dst": d, "t": r,
            "aoi_before_s": aoi_at(np.nextafter(r, -np.inf), r_all, g_all),
            "aoi_after_s": aoi_at(r, r_all, g_all),
            "t_before": pick(ts, before, has_b), "error_before_m": eb,
            "t_after": pick(ts, after, has_a), "error_after_m": ea,
            "reduction_m": eb - ea,
        }))
    if not rows:
        cols = ["pkt", "src", "dst", "t", "aoi_before_s", "aoi_after_s", "t_before",
                "error_before_m", "t_after", "error_after_m", "reduction_m"]
        return pd.DataFrame({c: pd.Series(dtype=float) for c in cols})
    return pd.concat(rows, ignore_index=True).sort_values("t", kind="stable",
                                                          ignore_index=True)


def gap_growth(records: pd.DataFrame, errors: pd.DataFrame, header: Mapping[str, Any],
               min_samples: int = 3) -> pd.DataFrame:
    """How the error grew through each gap between the deliveries that refreshed a pair.

    A gap runs from one update of the observer's information about the subject (a delivery
    with a newer ``t_gen``; or t = 0) to the next (or the end of the run).

    Returns
    -------
    pandas.DataFrame
        ``observer, subject, start, end, length_s, samples, aoi_end_s, error_start_m,
        error_end_m, error_max_m, growth_m_per_s`` (least-squares slope of error against AoI
        over the gap's samples; NaN with fewer than ``min_samples``).
    """
    withaoi = error_vs_aoi(records, errors)
    deliveries = _deliveries(records)
    duration = run_duration(header, records)
    rows = []
    for key, e in withaoi.groupby(["observer", "subject"], sort=False):
        obs, subj = _pair(key)
        r, g = deliveries.get((obs, subj), (np.zeros(0), np.zeros(0)))
        keep = r <= duration
        r, g = r[keep], g[keep]
        fresh = np.maximum.accumulate(g) if g.size else g
        # Updates are deliveries that raised the freshness.
        newer = np.concatenate([[True], fresh[1:] > fresh[:-1]]) if g.size else \
            np.zeros(0, dtype=bool)
        starts = np.concatenate([[0.0], r[newer]])
        ends = np.concatenate([r[newer], [duration]])
        ts = e["t"].to_numpy(dtype=float)
        err = e["error_m"].to_numpy(dtype=float)
        aoi = e["aoi_s"].to_numpy(dtype=float)
        lo = np.searchsorted(ts, starts, side="left")
        hi = np.searchsorted(ts, ends, side="left")
        hi[-1] = np.searchsorted(ts, ends[-1], side="right")  # the last gap includes the end
        for a, b, i, j in zip(starts, ends, lo, hi, strict=True):
            n = int(j - i)
            slope = np.nan
            if n >= min_samples and np.ptp(aoi[i:j]) > 0:
                slope = float(np.polyfit(aoi[i:j], err[i:j], 1)[0])
            rows.append({"observer": obs, "subject": subj, "start": float(a), "end": float(b),
                         "length_s": float(b - a), "samples": n,
                         "aoi_end_s": float(aoi[j - 1]) if n else np.nan,
                         "error_start_m": float(err[i]) if n else np.nan,
                         "error_end_m": float(err[j - 1]) if n else np.nan,
                         "error_max_m": float(err[i:j].max()) if n else np.nan,
                         "growth_m_per_s": slope})
    return pd.DataFrame(rows)


def _aoi_bins(period: float | None, top: float) -> np.ndarray:
    step = float(period) if period else max(top / 8.0, 1e-9)
    ks = [0, 1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256]
    edges = [k * step for k in ks if k * step <= top]
    edges.append(max(top, edges[-1]) + 1e-9)
    return np.unique(np.array(edges))


def _f(x: Any) -> float | None:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return None if np.isnan(x) else x


def impact_summary(run: str | os.PathLike[str]) -> dict[str, Any]:
    """The comms' cost to estimation for one run, as a JSON-ready dict.

    Parameters
    ----------
    run : str or Path
        A run folder (``trace.jsonl``, ``states.parquet``, ``estimates.parquet``) or its trace.

    Returns
    -------
    dict
        ``pairs`` and ``samples`` (observer/subject pairs and estimate samples used),
        ``pearson_r`` and ``spearman_r`` (estimation error against AoI, all samples),
        ``error_growth_m_per_s`` (least-squares slope of error on AoI, all samples),
        ``gap_growth_median_m_per_s`` (median of the per-gap slopes), ``error_mean_m``,
        ``error_p95_m``, ``aoi_mean_s`` (over samples), ``updates`` (delivered packets with
        estimates), ``error_before_mean_m``, ``error_after_mean_m``, ``error_reduction_mean_m``,
        ``by_aoi`` (bins of AoI in broadcast periods: ``aoi_lo_s, aoi_hi_s, samples,
        error_mean_m, error_p95_m``) and ``by_pair`` (``observer, subject, samples,
        error_mean_m, aoi_mean_s, pearson_r``). Figures are None where undefined.

    Raises
    ------
    FileNotFoundError, RunFilesError, acomms_sim.trace.TraceError
    """
    path = trace_path(run)
    header = read_header(path)
    states, estimates = load_run_tables(Path(path).parent)
    records = read(path, columns=("t", "ev", "pkt", "src", "dst", "t_gen", "outcome"))
    errors = estimation_errors(states, estimates)
    samples = error_vs_aoi(records, errors)
    effects = update_effects(records, errors)
    gaps = gap_growth(records, errors, header)

    def corr(a: pd.Series, b: pd.Series, method: str) -> float | None:
        if len(a) < 2 or a.nunique() < 2 or b.nunique() < 2:
            return None
        return _f(a.corr(b, method=method))  # type: ignore[arg-type]

    aoi, err = samples["aoi_s"], samples["error_m"]
    slope = None
    if len(samples) >= 2 and aoi.nunique() >= 2:
        slope = _f(np.polyfit(aoi.to_numpy(), err.to_numpy(), 1)[0])
    by_aoi = []
    if len(samples):
        edges = _aoi_bins(header.get("broadcast_period"), float(aoi.max()))
        which = np.digitize(aoi.to_numpy(), edges) - 1
        for k in range(len(edges) - 1):
            sel = err.to_numpy()[which == k]
            if sel.size:
                by_aoi.append({"aoi_lo_s": float(edges[k]), "aoi_hi_s": float(edges[k + 1]),
                               "samples": int(sel.size), "error_mean_m": float(sel.mean()),
                               "error_p95_m": float(np.percentile(sel, 95))})
    by_pair = []
    for key, g in samples.groupby(["observer", "subject"], sort=True):
        obs, subj = _pair(key)
        by_pair.append({"observer": obs, "subject": subj, "samples": int(len(g)),
                        "error_mean_m": float(g["error_m"].mean()),
                        "aoi_mean_s": float(g["aoi_s"].mean()),
                        "pearson_r": corr(g["aoi_s"], g["error_m"], "pearson")})
    growth = gaps["growth_m_per_s"].dropna() if len(gaps) else pd.Series(dtype=float)
    return {
        "pairs": int(samples.groupby(["observer", "subject"]).ngroups) if len(samples) else 0,
        "samples": int(len(samples)),
        "pearson_r": corr(aoi, err, "pearson"),
        "spearman_r": corr(aoi, err, "spearman"),
        "error_growth_m_per_s": slope,
        "gap_growth_median_m_per_s": _f(growth.median()) if len(growth) else None,
        "error_mean_m": _f(err.mean()) if len(err) else None,
        "error_p95_m": _f(np.percentile(err, 95)) if len(err) else None,
        "aoi_mean_s": _f(aoi.mean()) if len(aoi) else None,
        "updates": int(effects["reduction_m"].notna().sum()),
        "error_before_mean_m": _f(effects["error_before_m"].mean()) if len(effects) else None,
        "error_after_mean_m": _f(effects["error_after_m"].mean()) if len(effects) else None,
        "error_reduction_mean_m": _f(effects["reduction_m"].mean()) if len(effects) else None,
        "by_aoi": by_aoi,
        "by_pair": by_pair,
    }

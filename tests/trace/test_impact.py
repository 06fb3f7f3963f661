"""The comms' cost to estimation, on a run small enough to work out by hand.

Two nodes: auv1 sits at the origin, auv2 moves along x at 1 m/s (x = t). auv2's packets are
generated at t = 2 and 6 and delivered to auv1 at 2.5 and 6.5; auv1's one packet is lost.
auv1's estimate of auv2 holds the last delivered position (x = g), sampled at t = 0..10 and
once more at 6.5 (the estimator logging its update), so its error is t - g = the AoI exactly.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from acomms_sim.analysis.impact import (
    estimation_errors,
    gap_growth,
    impact_summary,
    update_effects,
)
from acomms_sim.trace import read

HEADER = {"schema": "acomms-sim.trace/1", "scenario": "two", "seed": 1,
          "nodes": ["auv1", "auv2"], "byte_rate": 100.0, "sound_speed": 1500.0,
          "duration": 10.0, "broadcast_period": 2.0, "dropouts": []}
RECORDS = [
    {"t": 2.0, "ev": "tx", "pkt": 1, "src": "auv2", "bytes": 10, "t_end": 2.1,
     "msg": "position", "t_gen": 2.0},
    {"t": 2.5, "ev": "rx", "pkt": 1, "src": "auv2", "dst": "auv1", "t_start": 2.4,
     "dist_m": 3.0, "delay_s": 0.4, "outcome": "delivered", "cause": None, "snr_db": None},
    {"t": 4.0, "ev": "tx", "pkt": 2, "src": "auv1", "bytes": 10, "t_end": 4.1,
     "msg": "position", "t_gen": 4.0},
    {"t": 4.2, "ev": "rx", "pkt": 2, "src": "auv1", "dst": "auv2", "t_start": 4.1,
     "dist_m": 4.0, "delay_s": 0.1, "outcome": "lost", "cause": "collision", "snr_db": None},
    {"t": 6.0, "ev": "tx", "pkt": 3, "src": "auv2", "bytes": 10, "t_end": 6.1,
     "msg": "position", "t_gen": 6.0},
    {"t": 6.5, "ev": "rx", "pkt": 3, "src": "auv2", "dst": "auv1", "t_start": 6.4,
     "dist_m": 6.0, "delay_s": 0.4, "outcome": "delivered", "cause": None, "snr_db": None},
]
SAMPLE_T = [0, 1, 2, 3, 4, 5, 6, 6.5, 7, 8, 9, 10]
#           g: 0 until 2.5, 2 until 6.5, then 6
ERRORS = [0, 1, 2, 1, 2, 3, 4, 0.5, 1, 2, 3, 4]


@pytest.fixture
def run(tmp_path: Path) -> Path:
    with open(tmp_path / "trace.jsonl", "w") as fh:
        fh.write(json.dumps(HEADER) + "\n")
        for rec in RECORDS:
            fh.write(json.dumps(rec) + "\n")
    t = np.arange(0.0, 10.01, 0.5)
    zeros = np.zeros_like(t)
    states = pd.concat([
        pd.DataFrame({"t": t, "id": "auv1", "x": zeros, "y": zeros, "z": zeros}),
        pd.DataFrame({"t": t, "id": "auv2", "x": t, "y": zeros, "z": zeros}),
        pd.DataFrame({"t": t, "id": "target", "x": zeros, "y": t, "z": zeros}),
    ])
    for c in ("roll", "pitch", "yaw", "u", "v", "w", "p", "q", "r"):
        states[c] = 0.0
    ts = np.array(SAMPLE_T, dtype=float)
    g = np.where(ts < 2.5, 0.0, np.where(ts < 6.5, 2.0, 6.0))
    est = pd.DataFrame({"t": ts, "observer": "auv1", "subject": "auv2", "x": g, "y": 0.0,
                        "z": 0.0, "var_x": 1.0, "var_y": 1.0, "var_z": 1.0})
    est = pd.concat([est, est.assign(observer="auv2", subject="auv2")])  # a self-estimate: ignored
    states.to_parquet(tmp_path / "states.parquet")
    est.to_parquet(tmp_path / "estimates.parquet")
    return tmp_path


def test_errors_and_updates(run: Path) -> None:
    errors = estimation_errors(pd.read_parquet(run / "states.parquet"),
                               pd.read_parquet(run / "estimates.parquet"))
    assert errors["error_m"].tolist() == pytest.approx(ERRORS)
    fx = update_effects(read(run), errors)
    assert fx["pkt"].tolist() == [1, 3]
    # at 2.5: before = sample 2 (error 2), after = sample 3 (error 1)
    # at 6.5: before = sample 6 (error 4), after = the sample at exactly 6.5 (error 0.5)
    assert fx["t_before"].tolist() == [2.0, 6.0] and fx["t_after"].tolist() == [3.0, 6.5]
    assert fx["error_before_m"].tolist() == pytest.approx([2.0, 4.0])
    assert fx["error_after_m"].tolist() == pytest.approx([1.0, 0.5])
    assert fx["aoi_before_s"].tolist() == pytest.approx([2.5, 4.5])
    assert fx["aoi_after_s"].tolist() == pytest.approx([0.5, 0.5])


def test_gaps(run: Path) -> None:
    errors = estimation_errors(pd.read_parquet(run / "states.parquet"),
                               pd.read_parquet(run / "estimates.parquet"))
    gaps = gap_growth(read(run), errors, HEADER)
    # gaps [0, 2.5), [2.5, 6.5), [6.5, 10]: samples 3, 4 and 5; error = AoI so slope 1
    assert gaps[["start", "end", "samples"]].values.tolist() == [[0, 2.5, 3], [2.5, 6.5, 4],
                                                                 [6.5, 10, 5]]
    assert gaps["growth_m_per_s"].tolist() == pytest.approx([1.0, 1.0, 1.0])
    assert gaps["error_max_m"].tolist() == pytest.approx([2.0, 4.0, 4.0])


def test_impact_summary(run: Path) -> None:
    s = impact_summary(run)
    assert (s["pairs"], s["samples"], s["updates"]) == (1, 12, 2)
    assert s["pearson_r"] == pytest.approx(1.0)
    assert s["spearman_r"] == pytest.approx(1.0)
    assert s["error_growth_m_per_s"] == pytest.approx(1.0)
    assert s["gap_growth_median_m_per_s"] == pytest.approx(1.0)
    assert s["error_mean_m"] == pytest.approx(sum(ERRORS) / 12)
    assert s["error_before_mean_m"] == pytest.approx(3.0)
    assert s["error_after_mean_m"] == pytest.approx(0.75)
    assert s["error_reduction_mean_m"] == pytest.approx(2.25)
    # AoI bins of one broadcast period (2 s): [0, 2): 0, 1, 1, 0.5, 1; [2, 4): 2, 2, 3, 2, 3;
    # [4, ...): 4, 4
    assert [(b["aoi_lo_s"], b["samples"]) for b in s["by_aoi"]] == [(0, 5), (2, 5), (4, 2)]
    assert [b["error_mean_m"] for b in s["by_aoi"]] == pytest.approx([0.7, 2.4, 4.0])
    assert json.loads(json.dumps(s)) == s


def test_missing_files(run: Path) -> None:
    (run / "estimates.parquet").unlink()
    with pytest.raises(FileNotFoundError, match="estimates.parquet"):
        impact_summary(run)


def test_synthetic_run_error_grows_with_aoi(demo_run: Path) -> None:
    s = impact_summary(demo_run)
    assert s["pairs"] == 12
    assert s["pearson_r"] > 0.3
    assert s["error_after_mean_m"] < s["error_before_mean_m"]

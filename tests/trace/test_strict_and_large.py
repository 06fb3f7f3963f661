"""Strict JSON out, bounded memory in: what the writers never write (NaN, Infinity), and a
summary of a trace with many nodes whose memory follows the records, not the nodes squared."""

from __future__ import annotations

import json
import math
import tracemalloc
from pathlib import Path

import pytest

from acomms_sim import trace
from acomms_sim.trace.records import RxRecord, TxRecord
from acomms_sim.trace.sinks import JsonlSink


def _strict(text: str):
    def no(constant: str):
        raise ValueError(f"{constant} is not JSON")

    return json.loads(text, parse_constant=no)


def test_non_finite_values_are_written_as_null_and_read_back(tmp_path: Path) -> None:
    p = tmp_path / "trace.jsonl"
    with JsonlSink(p, {"nodes": ["a", "b"], "duration": math.inf, "byte_rate": 100.0}) as sink:
        sink.tx(TxRecord(0.0, 0, "a", 10, 0.1, "position", 0.0))
        sink.rx(RxRecord(0.5, 0, "a", "b", math.nan, math.inf, -math.inf, "delivered", None,
                         math.nan))
        sink.rx(RxRecord(0.6, 0, "a", "b", 0.1, 150.0, 0.1, "delivered", None, 12.5))
    lines = p.read_text().splitlines()
    header, _, bad, good = (_strict(x) for x in lines)
    assert header["duration"] is None and header["byte_rate"] == 100.0
    assert [bad[k] for k in ("t", "t_start", "dist_m", "delay_s", "snr_db")] == [
        0.5, None, None, None, None]
    assert good == {"t": 0.6, "ev": "rx", "pkt": 0, "src": "a", "dst": "b", "t_start": 0.1,
                    "dist_m": 150.0, "delay_s": 0.1, "outcome": "delivered", "cause": None,
                    "snr_db": 12.5}
    df = trace.read(p)
    assert len(df) == 3 and math.isnan(df["dist_m"][1]) and df["dist_m"][2] == 150.0


def test_a_moving_links_distances_are_each_receptions_own(tmp_path: Path) -> None:
    # the sink keeps one link's last distance and delay formatted: a reception at another
    # distance, back at an earlier one, at a NaN or as a numpy float writes its own values
    import numpy as np

    p = tmp_path / "trace.jsonl"
    dists = [150.0, 151.5, 150.0, 150.0, math.nan, 149.25, float(np.float64(3.5)), 3.5]
    with JsonlSink(p, {"nodes": ["a", "b", "c"]}) as sink:
        for k, d in enumerate(dists):
            sink.rx_fields(0.1 * k, k, "a", "b", 0.1 * k - 0.05, d, d / 1500.0, "delivered",
                           None, None)
        sink.rx_fields(1.0, 9, "a", "c", 0.95, np.float64(2.0), np.float64(0.002), "lost",
                       "collision", 3.0)
    rows = [_strict(x) for x in p.read_text().splitlines()[1:]]
    assert [r["dist_m"] for r in rows[:8]] == [150.0, 151.5, 150.0, 150.0, None, 149.25, 3.5,
                                               3.5]
    assert rows[1]["delay_s"] == 151.5 / 1500.0 and rows[4]["delay_s"] is None
    assert [r["pkt"] for r in rows] == list(range(8)) + [9]
    assert (rows[8]["dst"], rows[8]["dist_m"], rows[8]["delay_s"]) == ("c", 2.0, 0.002)
    assert rows[8]["cause"] == "collision" and rows[8]["snr_db"] == 3.0


def test_metrics_json_is_strict_json(tmp_path: Path) -> None:
    import acomms_sim

    # static nodes only: no formation, no estimation; latency of a run that delivers nothing
    # is undefined: null, never NaN
    s = acomms_sim.load_scenario("tdma-ring", ["duration=3", "comms.loss.kind=bernoulli",
                                               "comms.loss.p=1.0"])
    res = acomms_sim.run(s, tmp_path / "r")
    m = _strict((tmp_path / "r" / "metrics.json").read_text())
    assert m["comms"]["delivered"] == 0 and m["comms"]["latency_mean_s"] is None
    assert m == res.metrics


def test_summary_of_a_1000_node_trace_stays_small(tmp_path: Path) -> None:
    # 1000 nodes in the header, one packet from n0 heard by n1 (delivered) and n2 (lost).
    n, duration = 1000, 100.0
    p = tmp_path / "trace.jsonl"
    nodes = [f"n{k}" for k in range(n)]
    recs = [
        {"t": 0.5, "ev": "tx", "pkt": 0, "src": "n0", "bytes": 10, "t_end": 0.6, "msg": "position",
         "t_gen": 0.5},
        {"t": 1.5, "ev": "rx", "pkt": 0, "src": "n0", "dst": "n1", "t_start": 1.4, "dist_m": 150,
         "delay_s": 0.9, "outcome": "delivered", "cause": None, "snr_db": None},
        {"t": 1.5, "ev": "rx", "pkt": 0, "src": "n0", "dst": "n2", "t_start": 1.4, "dist_m": 150,
         "delay_s": 0.9, "outcome": "lost", "cause": "collision", "snr_db": None},
    ]
    p.write_text("\n".join(json.dumps(x) for x in [
        {"schema": "acomms-sim.trace/1", "nodes": nodes, "duration": duration,
         "broadcast_period": 1.0}, *recs]) + "\n")
    tracemalloc.start()
    try:
        s = trace.summary(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 150 << 20  # was 58 GiB
    assert [(lk["src"], lk["dst"]) for lk in s["links"]] == [("n0", "n1"), ("n0", "n2")]
    tot = s["totals"]
    assert (tot["tx"], tot["receptions"], tot["delivered"], tot["pdr"]) == (1, 2, 1, 0.5)
    assert tot["lost"] == {"collision": 1}
    # n0 -> n1: AoI is t until 1.5, then t - 0.5: mean (100^2/2 - 0.5 (100 - 1.5)) / 100
    a01 = (duration**2 / 2 - 0.5 * (duration - 1.5)) / duration
    assert s["links"][0]["aoi_mean_s"] == pytest.approx(a01)
    assert s["links"][0]["aoi_max_s"] == pytest.approx(99.5)
    pairs = n * (n - 1)  # every other pair never delivered: mean duration / 2, max duration
    assert tot["aoi_mean_s"] == pytest.approx((a01 + (pairs - 1) * duration / 2) / pairs)
    assert tot["aoi_max_s"] == duration
    # every link counts as up for W = 3 s from t = 0: connected during [0, 3) only
    c = s["connectivity"]
    assert c["connected_share"] == pytest.approx(3 / duration)
    assert c["strongly_connected_share"] == pytest.approx(3 / duration)
    disc = {nd["id"]: nd["disconnected_s"] for nd in s["nodes"]}
    # n0 and n1 were last in touch at 1.5: silent for more than W from 4.5 to 100
    assert disc["n0"] == pytest.approx(duration - 1.5 - 3) and disc["n1"] == disc["n0"]
    assert disc["n999"] == pytest.approx(duration - 3)

"""Reading traces: typed frames, batches, truncated files, bad files, filters, export, follow."""

from __future__ import annotations

import json
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import acomms_sim.trace as trace
from acomms_sim.trace.read import packet_kinds, parse_records, select, to_records


def test_read_types_and_counts(small_trace: Path) -> None:
    df = trace.read(small_trace)
    assert list(df.columns) == list(trace.COLUMNS)
    assert len(df) == 42
    assert df["ev"].value_counts().to_dict() == {"rx": 26, "tx": 13, "drop": 3}
    for name, kind in trace.COLUMNS.items():
        assert str(df[name].dtype) == kind, name
    # ids share the header's order; causes the canonical order
    assert list(df["src"].cat.categories) == ["auv1", "auv2", "auv3"]
    assert list(df["dst"].cat.categories) == ["auv1", "auv2", "auv3"]
    assert list(df["cause"].cat.categories) == list(trace.CAUSES)
    assert df.attrs["header"]["scenario"] == "hand-made"
    tx = df[df.ev == "tx"]
    assert tx["bytes"].sum() == 13 * 20
    assert df[df.ev == "rx"]["bytes"].isna().all()
    assert df.loc[df.pkt == 9, "snr_db"].dropna().tolist() == [3.2]


def test_run_folder_and_columns(small_trace: Path, tmp_path: Path) -> None:
    (tmp_path / "trace.jsonl").write_bytes(small_trace.read_bytes())
    df = trace.read(tmp_path, columns=["outcome"])
    assert list(df.columns) == ["t", "ev", "pkt", "src", "outcome"]
    assert (df["outcome"] == "delivered").sum() == 14


def test_batches_share_categories(small_trace: Path) -> None:
    batches = list(trace.read_batches(small_trace, batch_bytes=1024))
    assert len(batches) > 3
    assert sum(len(b) for b in batches) == 42
    whole = trace.concat(batches)
    pd.testing.assert_frame_equal(whole, trace.read(small_trace))


def test_unknown_ids_and_causes_extend_categories(tmp_path: Path) -> None:
    p = tmp_path / "t.jsonl"
    p.write_text('{"schema": "acomms-sim.trace/1", "nodes": ["a"]}\n'
                 '{"t": 1, "ev": "rx", "pkt": 1, "src": "a", "dst": "zz", "outcome": "lost",'
                 ' "cause": "gremlins"}\n')
    df = trace.read(p)
    assert list(df["dst"].cat.categories) == ["a", "zz"]
    assert df["cause"].iloc[0] == "gremlins"
    assert df["t"].iloc[0] == 1.0 and df["pkt"].iloc[0] == 1


def _truncate(src: Path, dst: Path, cut: int) -> None:
    data = src.read_bytes()
    dst.write_bytes(data[:-cut])


def test_truncated_last_line_warns_and_reads(small_trace: Path, tmp_path: Path) -> None:
    p = tmp_path / "trace.jsonl"
    _truncate(small_trace, p, 40)  # cuts into the last record
    with pytest.warns(trace.TruncatedTraceWarning, match="incomplete"):
        df = trace.read(p)
    assert len(df) == 41
    with pytest.warns(trace.TruncatedTraceWarning):
        s = trace.summary(p)
    assert s["totals"]["receptions"] == 25


def test_missing_final_newline_is_not_truncation(small_trace: Path, tmp_path: Path) -> None:
    p = tmp_path / "trace.jsonl"
    _truncate(small_trace, p, 1)  # only the final newline
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(trace.read(p)) == 42


def test_header_only_and_empty_body(tmp_path: Path) -> None:
    p = tmp_path / "trace.jsonl"
    p.write_text('{"schema": "acomms-sim.trace/1", "nodes": ["a", "b"], "duration": 5}\n')
    df = trace.read(p)
    assert len(df) == 0 and list(df.columns) == list(trace.COLUMNS)
    s = trace.summary(p)
    assert s["totals"]["tx"] == 0
    assert s["links"][0]["aoi_mean_s"] == pytest.approx(2.5)  # never updated: mean of t


@pytest.mark.parametrize("text, match", [
    ("", "empty file"),
    ('{"t": 1}\n', "not an acomms-sim trace"),
    ("hello\n", "not an acomms-sim trace"),
    ('{"schema": "acomms-sim.trace/9"}\n', "unsupported trace schema"),
    ('{"schema": "acomms-sim.trace/1"', "header line is incomplete"),
])
def test_not_a_trace(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "x.jsonl"
    p.write_text(text)
    with pytest.raises(trace.TraceError, match=match):
        trace.read(p)


@pytest.mark.parametrize("line, match", [
    ('{"t": "soon", "ev": "tx", "pkt": 2, "src": "a"}', r":3: t: 'soon' has the wrong type"),
    ('{"t": 2, "ev": "tx", "pkt": 2.5, "src": "a"}', r"pkt: 2.5"),
    ('{"t": 2, "ev": "tx", "src": "a"}', r"pkt: missing"),
    ('{"t": 2, "ev": "tx", "pkt": 2, "src": "a"', r":3: not valid JSON"),
])
def test_bad_record_names_its_line(tmp_path: Path, line: str, match: str) -> None:
    p = tmp_path / "x.jsonl"
    p.write_text('{"schema": "acomms-sim.trace/1", "nodes": ["a"]}\n'
                 '{"t": 1, "ev": "tx", "pkt": 1, "src": "a"}\n' + line + "\n"
                 '{"t": 3, "ev": "tx", "pkt": 3, "src": "a"}\n')
    with pytest.raises(trace.TraceError, match=match):
        trace.read(p)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no such file"):
        trace.read(tmp_path / "nope.jsonl")
    with pytest.raises(FileNotFoundError, match="no trace.jsonl"):
        trace.read(tmp_path)


# Filters: counts worked out from the hand-made trace (see data/small_trace.jsonl).
@pytest.mark.parametrize("kwargs, pkts, n", [
    # auv3's records: tx 3, 9; rx of 3, 9 (2 each); drops 6, 13, 15
    ({"src": ["auv3"]}, [3, 3, 3, 6, 9, 9, 9, 13, 15], 9),
    # receptions at auv3 that were lost: pkts 2, 4, 5, 7, 8, 10, 11, 12
    ({"dst": ["auv3"], "outcome": "lost"}, [2, 4, 5, 7, 8, 10, 11, 12], 8),
    ({"cause": ["rx_dropout"]}, [10, 11, 12], 3),
    ({"cause": ["queue_full", "tx_dropout"]}, [6, 13, 15], 3),
    ({"cause": ["collision", "half_duplex"], "src": ["auv2"]}, [5, 5], 2),
    # 8 <= t <= 12: tx 10 (8.5), rx 8.8, 8.9, tx 11 (9.0), rx 9.3, 9.5, tx 12, rx 10.8, 10.9
    ({"t0": 8.0, "t1": 12.0}, [10, 10, 10, 11, 11, 11, 12, 12, 12], 9),
    ({"msg": ["status"]}, [7, 7, 7], 3),
    ({"ev": ["drop"]}, [6, 13, 15], 3),
    ({"pkt": [16], "dst": ["auv1"]}, [16], 1),
    ({"outcome": "delivered", "t0": 20.0}, [16, 16], 2),
])
def test_select(small_trace: Path, kwargs: dict, pkts: list[int], n: int) -> None:
    df = trace.read(small_trace)
    hit = select(df, **kwargs)
    assert len(hit) == n
    assert sorted(hit["pkt"].tolist()) == pkts


def test_select_msg_across_batches(small_trace: Path) -> None:
    kinds: dict[int, str] = {}
    got = []
    for batch in trace.read_batches(small_trace, batch_bytes=600):
        packet_kinds(batch, into=kinds)
        got += select(batch, msg=["status"], msg_of=kinds)["pkt"].tolist()
    assert got == [7, 7, 7]


def test_to_records_round_trip(small_trace: Path) -> None:
    lines = small_trace.read_text().splitlines()[1:]
    recs = list(to_records(trace.read(small_trace)))
    assert recs == [json.loads(line) for line in lines]


def test_export_parquet_and_csv(small_trace: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "trace.jsonl").write_bytes(small_trace.read_bytes())
    pq_path = trace.export(run)
    assert pq_path == run / "trace.parquet"
    back = pd.read_parquet(pq_path)
    df = trace.read(run)
    assert len(back) == 42
    assert isinstance(back["cause"].dtype, pd.CategoricalDtype)
    np.testing.assert_allclose(back["t"], df["t"])
    import pyarrow.parquet as pq

    meta = pq.read_schema(pq_path).metadata[b"acomms_sim.trace.header"]
    assert json.loads(meta)["nodes"] == ["auv1", "auv2", "auv3"]
    with pytest.raises(FileExistsError):
        trace.export(run)
    csv_path = trace.export(run, fmt="csv")
    back = pd.read_csv(csv_path)
    assert len(back) == 42 and list(back.columns) == list(trace.COLUMNS)
    assert back["cause"].value_counts()["rx_dropout"] == 3


def test_parse_records_and_follow(small_trace: Path, tmp_path: Path) -> None:
    lines = small_trace.read_bytes().splitlines(keepends=True)
    header = json.loads(lines[0])
    frame = parse_records(b"".join(lines[1:6]), header)
    assert frame["pkt"].tolist() == [1, 1, 1, 2, 2]

    run = tmp_path / "run"
    run.mkdir()
    path = run / "trace.jsonl"

    def writer() -> None:
        with open(path, "wb") as fh:
            fh.write(lines[0][:20])  # a header not yet complete
            fh.flush()
            time.sleep(0.05)
            fh.write(lines[0][20:])
            for i, line in enumerate(lines[1:]):
                cut = len(line) // 2
                fh.write(line[:cut])  # half a line, then the rest
                fh.flush()
                if i % 10 == 0:
                    time.sleep(0.02)
                fh.write(line[cut:])
            fh.flush()
        (run / "metrics.json").write_text("{}")

    thread = threading.Thread(target=writer)
    thread.start()
    got = [f for f in trace.follow(run, poll_s=0.005)]
    thread.join()
    whole = trace.concat(got)
    assert len(whole) == 42
    assert whole["pkt"].tolist() == trace.read(small_trace)["pkt"].tolist()


def test_reads_what_the_sink_writes(tmp_path: Path) -> None:
    # The simulator's writer and this reader agree on the format (and on the summary).
    from acomms_sim.trace.records import DropRecord, RxRecord, TxRecord
    from acomms_sim.trace.sinks import CommsCounter, JsonlSink

    header = {"scenario": "sink", "seed": 3, "nodes": ["a", "b"], "byte_rate": 100.0,
              "sound_speed": 1500.0, "duration": 10.0, "broadcast_period": 1.0}
    recs = [TxRecord(t=1.0, pkt=1, src="a", bytes=10, t_end=1.1, msg="position", t_gen=0.9),
            RxRecord(t=1.2, pkt=1, src="a", dst="b", t_start=1.1, dist_m=150.0, delay_s=0.1,
                     outcome="delivered", cause=None, snr_db=12.5),
            DropRecord(t=2.0, pkt=2, src="b", cause="queue_full", bytes=10),
            TxRecord(t=3.0, pkt=3, src="b", bytes=10, t_end=3.1, msg="position", t_gen=3.0),
            RxRecord(t=3.2, pkt=3, src="b", dst="a", t_start=3.1, dist_m=150.0, delay_s=0.1,
                     outcome="lost", cause="collision", snr_db=None)]
    counter = CommsCounter(header["nodes"], 10.0)
    with JsonlSink(tmp_path / "trace.jsonl", header) as sink:
        for r in recs:
            kind = type(r).__name__[:-6].lower()
            getattr(sink, kind)(r)
            getattr(counter, kind)(r)
    df = trace.read(tmp_path)
    assert df["ev"].tolist() == ["tx", "rx", "drop", "tx", "rx"]
    assert df["snr_db"].iloc[1] == 12.5 and df["cause"].iloc[4] == "collision"
    s = trace.summary(tmp_path)
    m = counter.as_dict()
    assert s["totals"]["pdr"] == pytest.approx(m["pdr"])
    assert s["totals"]["latency_mean_s"] == pytest.approx(m["latency_mean_s"])
    assert s["totals"]["aoi_mean_s"] == pytest.approx(m["aoi_mean_s"])
    assert s["totals"]["channel_utilization"] == pytest.approx(m["channel_utilization"])

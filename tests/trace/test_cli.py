"""The ``acomms-sim trace ...`` and ``animate`` commands, through typer's test runner."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

import acomms_sim
import acomms_sim.trace as trace


def invoke(cli, *args: str):
    runner, app = cli
    return runner.invoke(app, [str(a) for a in args])


def test_summary_json_is_the_api(cli, small_trace: Path) -> None:
    res = invoke(cli, "trace", "summary", small_trace, "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout) == trace.summary(small_trace)


def test_summary_table(cli, small_trace: Path) -> None:
    res = invoke(cli, "trace", "summary", small_trace)
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert "auv1 -> auv2" in out and "half_duplex 1, link_down 1" in out
    assert "0.667" in out  # PDR of auv1 -> auv2
    assert "13 packets on air, 26 receptions, 14 delivered" in out
    assert "connected 88.0 %" in out


def _jsonl(res) -> list[dict]:
    return [json.loads(line) for line in res.stdout.splitlines() if line.strip()]


@pytest.mark.parametrize("args, n", [
    (["--src", "auv3"], 9),
    (["--dst", "auv3", "--outcome", "lost"], 8),
    (["--cause", "rx_dropout"], 3),
    (["--from", "8", "--to", "12"], 9),
    (["--msg", "status"], 3),
    (["--src", "auv1", "--src", "auv2", "--ev", "tx"], 11),
    (["--pkt", "4", "--pkt", "5", "--cause", "collision"], 2),
])
def test_list_jsonl(cli, small_trace: Path, args: list[str], n: int) -> None:
    res = invoke(cli, "trace", "list", small_trace, "--format", "jsonl", *args)
    assert res.exit_code == 0, res.output
    recs = _jsonl(res)
    assert len(recs) == n
    originals = [json.loads(x) for x in small_trace.read_text().splitlines()[1:]]
    assert all(r in originals for r in recs)


def test_list_csv_and_table(cli, small_trace: Path) -> None:
    res = invoke(cli, "trace", "list", small_trace, "--format", "csv", "--cause", "collision")
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    assert [r["pkt"] for r in rows] == ["4", "5"] and rows[0]["dst"] == "auv3"
    res = invoke(cli, "trace", "list", small_trace, "--src", "auv3", "--limit", "3")
    assert res.exit_code == 0, res.output
    assert "queue_full" not in res.stdout  # the 4th record (pkt 6), beyond the limit
    assert "9 matching records, first 3 shown" in res.stderr
    res = invoke(cli, "trace", "list", small_trace, "--ev", "rx", "--pkt", "7")
    assert "status" in res.stdout  # rx rows show their packet's kind


@pytest.mark.parametrize("args, message", [
    (["trace", "list", "{t}", "--src", "auv9"], "--src: unknown node 'auv9'"),
    (["trace", "list", "{t}", "--cause", "gremlins"], "--cause: unknown cause 'gremlins'"),
    (["trace", "list", "{t}", "--outcome", "maybe"], "--outcome: unknown outcome"),
    (["trace", "list", "{t}", "--format", "xml"], "--format: unknown format"),
    (["trace", "list", "{t}", "--from", "5", "--to", "1"], "--from: 5 is after --to 1"),
    (["trace", "summary", "{missing}"], "no such file"),
    (["trace", "summary", "{notrace}"], "not an acomms-sim trace"),
    (["trace", "summary", "{dir}"], "no trace.jsonl in this folder"),
    (["trace", "impact", "{t}"], "states.parquet"),
    (["trace", "graph", "{t}", "-o", "{out}", "--at", "3", "--window", "0", "1"], "not both"),
    (["trace", "timeline", "{t}", "-o", "{nodir}"], "no such folder"),
    (["animate", "{t}", "-o", "{gif}"], "states.parquet"),
])
def test_user_errors_exit_2(cli, small_trace: Path, tmp_path: Path, args: list[str],
                            message: str) -> None:
    notrace = tmp_path / "notes.txt"
    notrace.write_text("hello\n")
    where = {"t": small_trace, "missing": tmp_path / "nope", "notrace": notrace,
             "dir": tmp_path, "out": tmp_path / "x.png", "gif": tmp_path / "x.gif",
             "nodir": tmp_path / "no" / "x.png"}
    res = invoke(cli, *[a.format(**where) for a in args])
    assert res.exit_code == 2, res.output
    assert message in res.stderr
    assert "Traceback" not in res.output
    assert len(res.stderr.strip().splitlines()) == 1


def test_truncated_trace_warns_on_one_line(cli, small_trace: Path, tmp_path: Path) -> None:
    p = tmp_path / "trace.jsonl"
    p.write_bytes(small_trace.read_bytes()[:-30])
    res = invoke(cli, "trace", "summary", p, "--json")
    assert res.exit_code == 0
    assert res.stderr.startswith("warning: ") and "incomplete" in res.stderr
    assert json.loads(res.stdout)["totals"]["receptions"] == 25


def test_export(cli, small_trace: Path, tmp_path: Path) -> None:
    out = tmp_path / "t.csv"
    res = invoke(cli, "trace", "export", small_trace, "--format", "csv", "-o", out)
    assert res.exit_code == 0, res.output
    assert out.read_text().count("\n") == 43
    res = invoke(cli, "trace", "export", small_trace, "--format", "csv", "-o", out)
    assert res.exit_code == 2 and "already exists" in res.stderr
    res = invoke(cli, "trace", "export", small_trace, "-o", tmp_path / "t.parquet")
    assert res.exit_code == 0 and (tmp_path / "t.parquet").stat().st_size > 0


def test_list_follow(cli, small_trace: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "trace.jsonl").write_bytes(small_trace.read_bytes())
    (run / "metrics.json").write_text("{}")  # the run is over: follow drains and stops
    res = invoke(cli, "trace", "list", run, "--follow", "--format", "jsonl", "--cause",
                 "collision", "--poll", "0.01")
    assert res.exit_code == 0, res.output
    assert [r["pkt"] for r in _jsonl(res)] == [4, 5]
    res = invoke(cli, "trace", "list", run, "-f", "--dst", "auv3", "--ev", "rx",
                 "--outcome", "delivered", "--poll", "0.01")
    assert res.exit_code == 0, res.output
    assert res.stdout.count("delivered") == 3


def test_plots_commands(cli, demo_run: Path, tmp_path: Path) -> None:
    res = invoke(cli, "trace", "timeline", demo_run, "-o", tmp_path / "tl.png", "--from", "10",
                 "--to", "30")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "tl.png").stat().st_size > 10_000
    res = invoke(cli, "trace", "graph", demo_run, "-o", tmp_path / "g.png", "--at", "30")
    assert res.exit_code == 0, res.output
    assert "links over [24, 30] s" in res.stdout and "connected: yes" in res.stdout
    assert (tmp_path / "g.png").stat().st_size > 10_000
    res = invoke(cli, "trace", "impact", demo_run, "-o", tmp_path / "i.png")
    assert res.exit_code == 0, res.output
    assert "Pearson r" in res.stdout and (tmp_path / "i.png").stat().st_size > 10_000
    res = invoke(cli, "trace", "impact", demo_run, "--json")
    assert json.loads(res.stdout)["pairs"] == 12


def test_animate(cli, demo_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "replay.gif"
    res = invoke(cli, "animate", demo_run, "-o", out, "--from", "40", "--to", "44",
                 "--speed", "2", "--fps", "2")
    assert res.exit_code == 0, res.output
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames == 5  # 40, 41, ..., 44 s
    res = invoke(cli, "animate", demo_run, "-o", tmp_path / "replay.avi")
    assert res.exit_code == 2 and "expected .gif or .mp4" in res.stderr


def test_import_is_light() -> None:
    # Importing the package, the trace API and the analysis modules never imports matplotlib.
    code = ("import sys, acomms_sim, acomms_sim.trace, acomms_sim.analysis.trace_summary, "
            "acomms_sim.analysis.impact, acomms_sim.analysis.trace_plots, "
            "acomms_sim.cli.trace; print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_follow_waits_for_the_trace(cli, small_trace: Path, tmp_path: Path) -> None:
    import threading
    import time

    run = tmp_path / "run"
    run.mkdir()

    def later() -> None:
        time.sleep(0.1)
        (run / "trace.jsonl").write_bytes(small_trace.read_bytes())
        (run / "metrics.json").write_text("{}")

    thread = threading.Thread(target=later)
    thread.start()
    res = invoke(cli, "trace", "list", run, "-f", "--format", "jsonl", "--ev", "drop",
                 "--poll", "0.01")
    thread.join()
    assert res.exit_code == 0, res.output
    assert [r["pkt"] for r in _jsonl(res)] == [6, 13, 15]


def test_list_table_shows_measured_ranges(cli, tmp_path: Path) -> None:
    # two static modems 500 m apart (300, 400), pinging every 10 s with perfect clocks: each
    # reply at its pinger measures the distance, 500.00 m (tests/link/test_two_way_ranging.py)
    from tests.link.test_two_way_ranging import _pair

    acomms_sim.run(_pair(duration=15.0), tmp_path / "run")
    res = invoke(cli, "trace", "list", tmp_path / "run", "--dst", "auv1")
    assert res.exit_code == 0, res.output
    header = res.stdout.splitlines()[0].split()
    assert header[-1] == "range_m"
    rows = [ln.split() for ln in res.stdout.splitlines()[2:] if ln.strip()]
    assert [r[-1] for r in rows] == ["500.00", "500.00"]  # the replies to pings at 1 and 11 s
    # a trace without ranges keeps the fixed columns
    res = invoke(cli, "trace", "list", tmp_path / "run", "--dst", "auv2")
    assert "range_m" not in res.stdout

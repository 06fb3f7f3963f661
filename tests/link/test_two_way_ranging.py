"""Two-way travel-time pings (``comms.ranging.two_way``), against hand-worked exchanges."""

from __future__ import annotations

from pathlib import Path

import pytest

import acomms_sim
from acomms_sim.link.clocks import Clock, draw_clocks
from acomms_sim.link.ranging import twtt_range_m
from acomms_sim.scenario import ScenarioError, load
from acomms_sim.world import Streams
from tests.conftest import scenario

C = 1500.0
A = 0.02  # a 2-byte ping or reply at 100 bytes/s, no header
T = 0.5  # turnaround


def _pair(clocks=None, *, auv2_phase=999.0, duration=30.0, **two_way):
    # auv1 at the origin, auv2 at (300, 400, 0): 500 m apart, 1/3 s at 1500 m/s; their own
    # broadcasts kept off the air (one at 999 s, after the run) unless auv2_phase says so
    return scenario(duration=duration, agents={"list": [
        {"id": "auv1", "start": [0, 0, -10], "vehicle": "static", "broadcast_phase": 999.0},
        {"id": "auv2", "start": [300, 400, -10], "vehicle": "static",
         "broadcast_phase": auv2_phase}]},
        comms={"broadcast_period": 1000.0, "clocks": clocks, "ranging": {"two_way": {
            "period_s": 10.0, "pairs": [["auv1", "auv2"]], "turnaround_s": T,
            "ping_bytes": 2, "phase": 1.0, **two_way}}})


def test_an_exchange_by_hand_measures_the_distance():
    res = acomms_sim.run(_pair())
    tx = res._memory.txs
    pings = [r for r in tx if r.msg == "ping"]
    replies = [r for r in tx if r.msg == "ping_reply"]
    # pings at 1, 11, 21 s; each reply a turnaround after the ping's last bit reached auv2
    assert [r.t for r in pings] == pytest.approx([1.0, 11.0, 21.0])
    assert [r.src for r in replies] == ["auv2"] * 3
    assert [r.t for r in replies] == pytest.approx([t + A + 500 / C + T for t in (1, 11, 21)])
    rx = res._memory.rxs
    at_pinger = [r for r in rx if r.dst == "auv1"]
    assert len(at_pinger) == 3 and all(r.outcome == "delivered" for r in at_pinger)
    # the reply's last bit: 1 + 2 (A + 1/3) + T; the range c (round trip - T - 2A) / 2
    assert at_pinger[0].t == pytest.approx(1.0 + 2 * (A + 500 / C) + T)
    for r in at_pinger:
        assert r.range_m == pytest.approx(500.0, abs=1e-9)
    # the ping at auv2 carries no range (no clocks: no one-way ranges)
    assert all(r.range_m is None for r in rx if r.dst == "auv2")


def test_clock_offsets_cancel_and_drifts_leave_a_centimetre():
    # an offset of a second on either clock changes nothing: each time is a difference on
    # one clock
    res = acomms_sim.run(_pair({"offset_s_std": 1.0, "drift_ppm_std": 0.0}))
    ranges = [r.range_m for r in res._memory.rxs if r.dst == "auv1"]
    assert len(ranges) == 3 and ranges == pytest.approx([500.0] * 3, abs=1e-9)
    # while the one-way range the same clocks give is off by c times their difference
    clocks = draw_clocks(["auv1", "auv2"], 1.0, 0.0, Streams(1).get)
    assert abs(C * (clocks["auv1"].offset_s - clocks["auv2"].offset_s)) > 100.0
    # drifts: range = c/2 ((1 + dp) (2 d/c + 2 A + T / (1 + dr)) - T - 2 A)
    s = _pair({"offset_s_std": 0.01, "drift_ppm_std": 20.0})
    res = acomms_sim.run(s)
    clocks = draw_clocks(["auv1", "auv2"], 0.01, 20.0, Streams(s.seed).get)
    dp, dr = clocks["auv1"].drift, clocks["auv2"].drift
    expected = C / 2 * ((1 + dp) * (2 * 500 / C + 2 * A + T / (1 + dr)) - T - 2 * A)
    ranges = [r.range_m for r in res._memory.rxs if r.dst == "auv1"]
    assert len(ranges) == 3 and ranges == pytest.approx([expected] * 3, abs=1e-9)
    assert 1e-4 < abs(expected - 500.0) < 0.05  # 20 ppm on a 1.2 s exchange


def test_twtt_range_formula():
    # 500 m: d/c = 1/3; the pinger's clock 10 ppm fast: c/2 * 1e-5 * round trip
    t_end = 2 * (A + 500 / C) + T
    assert twtt_range_m(Clock(), 0.0, t_end, T, A, A, C) == pytest.approx(500.0, abs=1e-9)
    assert twtt_range_m(Clock(5.0, 1e-5), 0.0, t_end, T, A, A, C) == pytest.approx(
        500.0 + C / 2 * 1e-5 * t_end, abs=1e-9)


def test_a_reply_due_while_the_replier_transmits_is_dropped():
    # auv2's own 11-byte broadcast (0.11 s) goes on air 0.05 s before the first reply is due
    due = 1.0 + A + 500 / C + T
    res = acomms_sim.run(_pair(auv2_phase=due - 0.05))
    drops = [d for d in res._memory.drops if d.cause == "modem_busy"]
    assert len(drops) == 1 and drops[0].src == "auv2" and drops[0].t == pytest.approx(due)
    assert len([r for r in res._memory.txs if r.msg == "ping_reply"]) == 2


def test_a_ping_and_a_queued_packet_do_not_overlap():
    # auv2's broadcast is generated while its reply is on air: it waits for the reply's end
    due = 1.0 + A + 500 / C + T
    res = acomms_sim.run(_pair(auv2_phase=due + 0.01))
    mine = sorted((r.t, r.t_end) for r in res._memory.txs if r.src == "auv2")
    assert all(a[1] <= b[0] + 1e-12 for a, b in zip(mine, mine[1:], strict=False))
    position = next(r for r in res._memory.txs if r.msg == "position" and r.src == "auv2")
    assert position.t == pytest.approx(due + A)


def test_a_ping_is_lost_to_half_duplex_like_any_packet():
    # auv2 is on air (its 0.11 s broadcast) when the first ping reaches it: no reply to it
    res = acomms_sim.run(_pair(auv2_phase=1.0 + 500 / C - 0.05))
    first = next(r for r in res._memory.rxs if r.dst == "auv2" and r.t_start < 2.0)
    assert first.outcome == "lost" and first.cause == "half_duplex"
    assert len([r for r in res._memory.txs if r.msg == "ping_reply"]) == 2


BASE = """\
version: 1
duration: 30
agents: {count: 3, vehicle: static}
comms:
  broadcast_phase: 0.0
"""


def _errors(tmp_path: Path, text: str) -> list[str]:
    p = tmp_path / "s.yaml"
    p.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load(p)
    return [str(i) for i in info.value.issues]


@pytest.mark.parametrize(("snippet", "where", "needle"), [
    ("  ranging: {two_way: {turnaround_s: -1}}\n", ":6:", "comms.ranging.two_way.turnaround_s"),
    ("  ranging: {two_way: {ping_bytes: 0}}\n", ":6:", "comms.ranging.two_way.ping_bytes"),
    ("  ranging: {two_way: {period_s: 0}}\n", ":6:", "comms.ranging.two_way.period_s"),
    ("  ranging: {two_way: {pairs: [[auv1, auv9]]}}\n", ":6:",
     "comms.ranging.two_way.pairs.0.1: unknown node 'auv9' (expected one of auv1, auv2, auv3)"),
    ("  ranging: {two_way: {pairs: [[auv1, auv1]]}}\n", ":6:",
     "comms.ranging.two_way.pairs.0: auv1 pings itself"),
    ("  ranging: {two_way: {pairs: [[auv1, auv2], [auv1, auv2]]}}\n", ":6:",
     "comms.ranging.two_way.pairs.1: the pair [auv1, auv2] again"),
    ("  ranging: {travel_time_std_s: 0.001}\n", ":6:",
     "comms.ranging.travel_time_std_s: no travel time is measured"),
    ("estimation: {use_ranges: true}\n", ":6:",
     "estimation.use_ranges: no ranges are measured (expected comms.clocks"),
])
def test_bad_ranging_values_are_located_errors(tmp_path, snippet, where, needle):
    errors = _errors(tmp_path, BASE + snippet)
    assert any(needle in e for e in errors), errors
    assert all(where in e or "estimation" in needle for e in errors), errors

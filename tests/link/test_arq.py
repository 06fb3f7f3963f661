"""Acknowledged delivery (stop-and-wait ARQ) against cases worked out by hand.

Two static nodes 15 m apart: a propagation delay d = 15 / 1500 = 0.01 s. 100 bytes/s and 4
header bytes: a one-byte message is 5 bytes on air (a = 0.05 s), an ACK of 2 bytes 6 bytes
(a_ack = 0.06 s). The timeout from the start of each attempt is
T = 2 d + a + a_ack + 1 us = 0.130001 s. Messages are sent at t = 1 s.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from acomms_sim.link.messages import arq_timeout_s
from acomms_sim.runner import run
from acomms_sim.scenario import ScenarioError, load, load_scenario
from acomms_sim.scenario.build import build_world
from acomms_sim.trace.sinks import CommsCounter, MemorySink

D, A, A_ACK = 0.01, 0.05, 0.06
T = 2 * D + A + A_ACK + 1e-6

SCENARIO = """\
version: 1
name: arq
duration: 10
agents:
  list:
    - {id: auv1, vehicle: static, start: [0, 0, -10]}
    - {id: auv2, vehicle: static, start: [15, 0, -10]}
comms:
  byte_rate: 100
  header_bytes: 4
  broadcast_period: 100
  broadcast_phase: 50          # no position broadcast in the run
  dropouts: DROPOUTS
messages:
  - name: cmd
    fields: [{name: go, enum: [stop, go]}]      # 1 bit -> 1 byte
    from: auv1
    dst: auv2
    on_demand: true
    ack: true
    max_attempts: 4
    TTL
"""


def world_of(tmp_path: Path, dropouts: str = "[]", ttl: str = "", sends: int = 1):
    p = tmp_path / "s.yaml"
    p.write_text(SCENARIO.replace("DROPOUTS", dropouts).replace("TTL", ttl))
    w = build_world(load_scenario(p))
    sink = MemorySink()
    w.hooks.subscribe(sink)
    counter = CommsCounter(w.nodes, w.duration, header_bytes=4)
    w.hooks.subscribe(counter)
    inbox: list = []
    w.endpoints["auv2"].on_message = inbox.append

    def agent(env):
        yield env.timeout(1.0)
        for k in range(sends):
            w.endpoints["auv1"].send("cmd", {"go": "go" if k == 0 else "stop"})

    w.env.process(agent(w.env))
    w.run()
    return w, sink, counter, inbox


def test_timeout_formula():
    assert arq_timeout_s(A, A_ACK, D) == pytest.approx(0.130001, abs=1e-12)


def test_first_attempt_gets_through(tmp_path):
    w, sink, counter, inbox = world_of(tmp_path)
    data = [r for r in sink.txs if r.msg == "cmd"]
    acks = [r for r in sink.txs if r.msg == "ack"]
    assert [(r.t, r.attempt, r.dst, r.bytes) for r in data] == [(1.0, 1, "auv2", 5)]
    # the ACK leaves auv2 as the data's last bit arrives: 1 + a + d
    assert len(acks) == 1 and acks[0].t == pytest.approx(1.0 + A + D, abs=1e-12)
    assert (acks[0].src, acks[0].dst, acks[0].bytes) == ("auv2", "auv1", 6)
    assert len(inbox) == 1 and inbox[0].fields == {"go": "go"} and inbox[0].attempt == 1
    m = counter.as_dict()["by_kind"]["cmd"]
    assert m["retransmissions"] == 0 and m["messages_delivered"] == 1
    assert m["latency_mean_s"] == pytest.approx(A + D, abs=1e-12)
    assert m["goodput_bps"] == pytest.approx(8 * 1 / 10.0)  # one payload byte in 10 s


def test_a_lost_first_attempt_costs_one_timeout(tmp_path):
    # the link auv1 -> auv2 is down while the first attempt arrives ([1.01, 1.06])
    w, sink, counter, inbox = world_of(tmp_path, "[{link: [auv1, auv2], start: 1.0, end: 1.05}]")
    data = [r for r in sink.txs if r.msg == "cmd"]
    assert [r.attempt for r in data] == [1, 2] and data[0].pkt == data[1].pkt
    assert data[1].t == pytest.approx(1.0 + T, abs=1e-12)
    rx = [r for r in sink.rxs if r.pkt == data[0].pkt]
    assert [r.cause for r in rx] == ["link_down", None]
    # latency = one timeout + the second airtime + the delay
    assert len(inbox) == 1 and inbox[0].attempt == 2
    assert inbox[0].record.t - inbox[0].t_gen == pytest.approx(T + A + D, abs=1e-12)
    m = counter.as_dict()["by_kind"]["cmd"]
    assert (m["packets_sent"], m["retransmissions"], m["messages_delivered"]) == (2, 1, 1)
    assert m["latency_mean_s"] == pytest.approx(T + A + D, abs=1e-12)


def test_giving_up_after_max_attempts(tmp_path):
    w, sink, counter, inbox = world_of(tmp_path, "[{link: [auv1, auv2], start: 0.5}]")
    data = [r for r in sink.txs if r.msg == "cmd"]
    assert [r.attempt for r in data] == [1, 2, 3, 4]
    assert [r.t for r in data] == pytest.approx([1.0, 1.0 + T, 1.0 + 2 * T, 1.0 + 3 * T])
    drops = [(r.cause, r.pkt, r.msg) for r in sink.drops]
    assert drops == [("max_retries", data[0].pkt, "cmd")]
    assert sink.drops[0].t == pytest.approx(1.0 + 4 * T, abs=1e-12)
    assert not inbox
    m = counter.as_dict()["by_kind"]["cmd"]
    assert m["retransmissions"] == 3 and m["drops_by_cause"] == {"max_retries": 1}
    assert m["messages_delivered"] == 0 and m["latency_mean_s"] is None


def test_a_lost_ack_is_resent_and_the_copy_not_handed_over(tmp_path):
    # the ACK auv2 -> auv1 arrives during [1.07, 1.13]: the link back is down then
    w, sink, counter, inbox = world_of(tmp_path, "[{link: [auv2, auv1], start: 1.05, end: 1.1}]")
    data = [r for r in sink.txs if r.msg == "cmd"]
    acks = [r for r in sink.txs if r.msg == "ack"]
    assert [r.attempt for r in data] == [1, 2] and len(acks) == 2
    assert len(inbox) == 1 and inbox[0].attempt == 1  # the duplicate is acknowledged only
    m = counter.as_dict()["by_kind"]["cmd"]
    assert m["messages_delivered"] == 1 and m["delivered"] == 2


def test_stop_and_wait_one_message_in_flight(tmp_path):
    # the second message waits for the first's ACK: its last bit is back at
    # 1 + a + d + a_ack + d = 1.13
    w, sink, counter, inbox = world_of(tmp_path, sends=2)
    data = [r for r in sink.txs if r.msg == "cmd"]
    assert [r.t for r in data] == pytest.approx([1.0, 1.0 + A + D + A_ACK + D], abs=1e-12)
    assert [m.fields["go"] for m in inbox] == ["go", "stop"]


def test_ttl_holds_across_attempts(tmp_path):
    # ttl 0.2 s: attempts at 1 and 1 + T; at 1 + 2T = 1.26 the message is older than its ttl
    w, sink, counter, inbox = world_of(tmp_path, "[{link: [auv1, auv2], start: 0.5}]",
                                       ttl="ttl_s: 0.2")
    assert [r.attempt for r in sink.txs if r.msg == "cmd"] == [1, 2]
    assert [(r.cause, round(r.t, 6)) for r in sink.drops] == [("ttl_expired", 1.260002)]


def test_arq_run_writes_attempts_and_metrics(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(SCENARIO.replace("DROPOUTS", "[]").replace("TTL", "").replace(
        "on_demand: true", "period_s: 2\n    phase_s: 0.5"))
    res = run(load_scenario(p), tmp_path / "out", plots=False)
    lines = (tmp_path / "out" / "trace.jsonl").read_text().splitlines()
    assert ('{"t": 0.5, "ev": "tx", "pkt": 0, "src": "auv1", "bytes": 5, "t_end": 0.55, '
            '"msg": "cmd", "t_gen": 0.5, "dst": "auv2", "attempt": 1}') in lines
    by_kind = res.metrics["comms"]["by_kind"]
    assert by_kind["cmd"]["messages_delivered"] == 5 and by_kind["ack"]["packets_sent"] == 5
    # the summary of the trace agrees with the streamed figures
    from acomms_sim.trace import summary

    kinds = {k["msg"]: k for k in summary(tmp_path / "out")["kinds"]}
    assert set(kinds) == {"cmd", "ack"}
    for name, k in kinds.items():
        m = by_kind[name]
        assert (k["tx"], k["retransmissions"], k["messages_delivered"]) == (
            m["packets_sent"], m["retransmissions"], m["messages_delivered"])
        assert k["latency_mean_s"] == pytest.approx(m["latency_mean_s"], abs=1e-12)
        assert k["goodput_bps"] == pytest.approx(m["goodput_bps"], abs=1e-12)
    assert kinds["cmd"]["latency_mean_s"] == pytest.approx(A + D, abs=1e-12)


def test_ack_on_a_broadcast_is_a_located_error(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(SCENARIO.replace("DROPOUTS", "[]").replace("TTL", "").replace(
        "    dst: auv2\n", ""))
    with pytest.raises(ScenarioError) as info:
        load(p)
    assert any(": messages.0: ack: true on a broadcast" in str(i) for i in info.value.issues)


def test_arq_under_tdma_warns(tmp_path):
    p = tmp_path / "s.yaml"
    text = SCENARIO.replace("DROPOUTS", "[]").replace("TTL", "").replace(
        "  byte_rate: 100\n", "  byte_rate: 100\n  mac: {kind: tdma, slot_s: 0.2}\n")
    p.write_text(textwrap.dedent(text))
    loaded = load(p)
    assert any("messages.0.ack" in str(w) and "set timeout_s" in str(w)
               for w in loaded.warnings)

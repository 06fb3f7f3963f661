"""The channel's batched mode: a transmission's receptions resolved and traced together.

Checked three ways: the sinks' ``rx_batch`` against numbers and lines worked out by hand;
the channel in batched mode against the same channel one reception at a time (its mode for
SINR collisions, kept for the protocol model when ``_batched`` is False), record for record
and byte for byte of trace.jsonl; and a hand-worked overlap of two bursts at one receiver.
"""

from __future__ import annotations

import pytest

import acomms_sim
from acomms_sim.link.channel import Channel
from acomms_sim.link.hooks import TraceHooks
from acomms_sim.runner import trace_header
from acomms_sim.scenario.build import build_world
from acomms_sim.trace.records import RxRecord, TxRecord
from acomms_sim.trace.sinks import CommsCounter, JsonlSink, MemorySink
from tests.conftest import scenario


def test_batched_where_some_node_is_not_listened_to():
    ring = build_world(CASES["ring"])
    ring.run()
    assert ring.channel._batched is True  # comms only: nothing listens anywhere
    agents = build_world(CASES["agents listening, moving"])
    agents.run()
    assert agents.channel._batched is False  # an agent at every node: an event each


def test_subscribe_takes_rx_batch_beside_rx_fields():
    hooks = TraceHooks()
    counter = CommsCounter(["a", "b"], 10.0)
    memory = MemorySink()
    hooks.subscribe(counter)
    hooks.subscribe(memory)
    assert hooks.on_rx_batch == [counter.rx_batch]
    assert hooks.on_rx_fields == [counter.rx_fields]
    assert hooks.on_rx == [memory.rx]


def test_counter_batch_by_hand():
    # packet 0 from a, generated at 1.0, heard at b, c and d: delivered at b (t 1.5) and d
    # (t 1.75), lost at c (collision). Latencies 0.5 and 0.75: mean 0.625; payload bytes
    # 23 - 12 = 11 per delivery; AoI of b about a: g = 1.0 from t = 1.5.
    counter = CommsCounter(["a", "b", "c", "d"], 10.0, header_bytes=12)
    counter.tx(TxRecord(1.0, 0, "a", 23, 1.23, "position", 1.0))
    counter.rx_batch([1.5, 1.6, 1.75], 0, "a", ("b", "c", "d"), [1.27, 1.37, 1.52],
                     (400.0, 550.0, 780.0), (0.27, 0.37, 0.52), (None, "collision", None))
    m = counter.as_dict()
    assert (m["receptions"], m["delivered"]) == (3, 2)
    assert m["lost_by_cause"] == {"collision": 1}
    assert m["latency_mean_s"] == pytest.approx(0.625, abs=1e-12)
    kind = m["by_kind"]["position"]
    assert (kind["receptions"], kind["delivered"], kind["messages_delivered"]) == (3, 2, 2)
    assert kind["latency_max_s"] == pytest.approx(0.75, abs=1e-12)
    assert kind["goodput_bps"] == pytest.approx(8.0 * 22 / 10.0, abs=1e-12)
    # b about a: age t - 0 until 1.5, then t - 1.0: integral of g over [0, 10] = 8.5
    assert counter._aoi[("b", "a")] == [1.5, 1.0, 0.0]
    assert counter._open == {}  # every reception of packet 0 counted: its entry is gone


def test_counter_batch_equals_one_by_one():
    args = ([2.5, 2.6, 2.7], 4, "a", ("b", "c", "d"), [2.2, 2.3, 2.4], (1.0, 2.0, 3.0),
            (0.1, 0.2, 0.3))
    for causes in [(None, None, None), ("collision",) * 3, ("half_duplex", None, "collision")]:
        one, many = (CommsCounter(["a", "b", "c", "d"], 10.0, 12) for _ in range(2))
        for c in (one, many):
            c.tx(TxRecord(2.0, 4, "a", 23, 2.23, "position", 1.9))
        t, pkt, src, dsts, starts, dists, delays = args
        for i in range(3):
            one.rx_fields(t[i], pkt, src, dsts[i], starts[i], dists[i], delays[i],
                          "lost" if causes[i] else "delivered", causes[i], None)
        many.rx_batch(*args, causes)
        assert one.as_dict() == many.as_dict()
        assert dict(one._aoi) == dict(many._aoi)


def test_jsonl_batch_lines_by_hand(tmp_path):
    path = tmp_path / "t.jsonl"
    with JsonlSink(path, {}) as sink:
        sink.rx_batch([1.26, 1.5], 0, "a", ("b", "c"), [1.03, 1.27], (45.0, 400.0),
                      (0.03, 0.27), ("collision", None), None)
        sink.rx_batch([2.5], 1, "b", ("a",), [2.2], (45.0,), (0.03,), (None,), [12.5])
    lines = path.read_text().splitlines()[1:]
    assert lines == [
        '{"t": 1.26, "ev": "rx", "pkt": 0, "src": "a", "dst": "b", "t_start": 1.03, '
        '"dist_m": 45.0, "delay_s": 0.03, "outcome": "lost", "cause": "collision", '
        '"snr_db": null}',
        '{"t": 1.5, "ev": "rx", "pkt": 0, "src": "a", "dst": "c", "t_start": 1.27, '
        '"dist_m": 400.0, "delay_s": 0.27, "outcome": "delivered", "cause": null, '
        '"snr_db": null}',
        '{"t": 2.5, "ev": "rx", "pkt": 1, "src": "b", "dst": "a", "t_start": 2.2, '
        '"dist_m": 45.0, "delay_s": 0.03, "outcome": "delivered", "cause": null, '
        '"snr_db": 12.5}']


def test_jsonl_batch_not_finite_written_as_null(tmp_path):
    path = tmp_path / "t.jsonl"
    with JsonlSink(path, {}) as sink:
        sink.rx_batch([float("inf")], 0, "a", ("b",), [1.0], (1.0,), (0.1,), (None,), None)
    assert path.read_text().splitlines()[1].startswith('{"t": null, "ev": "rx", "pkt": 0, ')


def test_two_bursts_overlap_at_one_receiver_only():
    # A at 0 m, R at 1500 m, B at 3000 m on a line, 1500 m/s, 0.23 s on air (23 bytes at
    # 100 B/s). A sends at 0: it reaches R over [1, 1.23], B over [2, 2.23]. B sends at 0.1:
    # it reaches R over [1.1, 1.33], A over [2.1, 2.33]. The two overlap at R only (both
    # lost there, collision); at A and at B each arrives alone, after the receiver's own
    # transmission ended (both delivered). The bursts' spans overlap without either holding
    # the other at every receiver: the receiver-by-receiver check decides.
    agents = {"list": [
        {"id": "A", "start": [0, 0, -10], "vehicle": "static", "broadcast_phase": 0.0},
        {"id": "R", "start": [1500, 0, -10], "vehicle": "static", "broadcast_phase": 9.0},
        {"id": "B", "start": [3000, 0, -10], "vehicle": "static", "broadcast_phase": 0.1}]}
    s = scenario(duration=5.0, agents=agents,
                 comms={"header_bytes": 12, "broadcast_period": 10.0,
                        "loss": {"kind": "none"}})
    rx = acomms_sim.run(s)._memory.rxs
    causes = {(r.src, r.dst): r.cause for r in rx}
    assert causes == {("A", "R"): "collision", ("B", "R"): "collision",
                      ("A", "B"): None, ("B", "A"): None}
    at = {(r.src, r.dst): r for r in rx}
    assert at[("A", "R")].t == pytest.approx(1.23, abs=1e-9)
    assert at[("B", "R")].t_start == pytest.approx(1.1, abs=1e-9)


CASES = {
    "ring": scenario(duration=60.0, agents={"count": 8, "vehicle": "static"},
                     comms={"header_bytes": 12, "broadcast_phase": "random"}),
    "lossy with dropouts": scenario(
        duration=60.0, agents={"count": 5, "vehicle": "static"}, formation={"radius": 800.0},
        comms={"header_bytes": 12, "broadcast_phase": "random", "traffic": "poisson",
               "loss": {"kind": "bernoulli", "p": 0.2},
               "dropouts": [{"node": "auv2", "start": 10, "end": 20, "mode": "rx"},
                            {"link": ["auv1", "auv3"], "start": 5, "end": 40}]}),
    "no collisions, full duplex": scenario(
        duration=60.0, agents={"count": 4, "vehicle": "static"},
        comms={"header_bytes": 12, "broadcast_phase": "random", "collisions": False,
               "half_duplex": False}),
    "range loss": scenario(
        duration=60.0, agents={"count": 6, "vehicle": "static"}, formation={"radius": 900.0},
        comms={"header_bytes": 12, "broadcast_phase": "random", "traffic": "poisson",
               "loss": {"kind": "range", "max_range": 1500}}),
}


CASES["agents listening, moving"] = acomms_sim.load_scenario("lossy-tracking", duration=160.0)
CASES["one node listening"] = scenario(  # a tap at auv2 (below)
    duration=120.0, agents={"count": 5, "vehicle": "static"},
    comms={"header_bytes": 12, "broadcast_phase": "random", "broadcast_period": 3.0})


def _run(s, tmp_path, name, batched, tapped=None):
    world = build_world(s)
    # batched, even where every node listens (the channel would not batch there by itself),
    # or one reception at a time, as before batching
    world.channel._batched = batched
    if tapped is not None:
        world.channel.taps["auv2"] = lambda packet, record: tapped.append(
            (world.env.now, packet.id, record))
    return run_with_sinks(world, s, tmp_path / f"{name}.jsonl")


def run_with_sinks(world, s, path):
    """Run ``world`` with a metrics counter, a trace at ``path`` and a memory sink: the
    counter's figures, the rx records and the trace's bytes."""
    counter = CommsCounter(world.nodes, s.duration, s.comms.header_bytes)
    memory = MemorySink()
    sink = JsonlSink(path, trace_header(s))
    for x in (counter, sink, memory):
        world.hooks.subscribe(x)
    world.run()
    sink.close()
    return counter.as_dict(), memory.rxs, path.read_bytes()


@pytest.mark.parametrize("case", list(CASES))
def test_batched_equals_one_reception_at_a_time(case, tmp_path):
    s = CASES[case]
    tapped: list | None = [] if case == "one node listening" else None
    tapped0: list | None = [] if case == "one node listening" else None
    counted, rxs, trace = _run(s, tmp_path, "batched", True, tapped)
    counted0, rxs0, trace0 = _run(s, tmp_path, "single", False, tapped0)
    assert len(rxs) > 100
    assert tapped == tapped0
    if tapped is not None:  # called at each delivery's last bit, in the trace's order
        assert len(tapped) > 10
        assert all(t == r.t for t, _, r in tapped)
    assert rxs == rxs0
    assert trace == trace0
    assert counted == counted0


def test_batched_sinks_equal_sinks_one_by_one(tmp_path):
    # the same batched channel, its sinks called with rx_batch or (a record-only sink
    # subscribed beside them) one reception at a time: the same trace and figures
    s = CASES["lossy with dropouts"]
    counted, _, trace = _run(s, tmp_path, "a", True)
    world = build_world(s)
    counter = CommsCounter(world.nodes, s.duration, s.comms.header_bytes)
    sink = JsonlSink(tmp_path / "b.jsonl", trace_header(s))
    seen: list[RxRecord] = []
    for x in (counter, sink):
        world.hooks.subscribe(x)
    world.hooks.on_rx.append(seen.append)  # a record subscriber: no batches
    world.run()
    sink.close()
    assert (tmp_path / "b.jsonl").read_bytes() == trace
    assert counter.as_dict() == counted
    assert len(seen) == counted["receptions"]


def test_order_of_equal_times_follows_the_fanout_as_the_send_time_grows(tmp_path,
                                                                         monkeypatch):
    # auv2 at 1500 m (delay 1 s) and auv3 at 1500 - 1e-10 m (6.7e-14 s sooner) from auv1:
    # early on the last bits arrive auv3 first; once the send time's rounding step (ulp of
    # 1000 s: 1.1e-13 s) swallows the difference they arrive together, and equal times go
    # in fanout order, auv2 first. Batched mode must change its order when that happens.
    agents = {"list": [
        {"id": "auv1", "start": [0, 0, -10], "vehicle": "static", "broadcast_phase": 0.25},
        {"id": "auv2", "start": [1500, 0, -10], "vehicle": "static", "broadcast_phase": 1e4},
        {"id": "auv3", "start": [0, 1499.9999999999, -10], "vehicle": "static",
         "broadcast_phase": 1e4}]}
    s = scenario(duration=1500.0, agents=agents, comms={"header_bytes": 12})
    layouts = []
    real = Channel._layout_now
    monkeypatch.setattr(Channel, "_layout_now",
                        lambda self, *a: layouts.append(1) or real(self, *a))
    _, rxs, trace = _run(s, tmp_path, "batched", True)
    _, rxs0, trace0 = _run(s, tmp_path, "single", False)
    assert len(layouts) > 1  # the order changed at least once
    assert rxs == rxs0 and trace == trace0
    first = [r.dst for r in rxs[:2]]
    last = [r.dst for r in rxs[-2:]]
    assert first == ["auv3", "auv2"] and last == ["auv2", "auv3"]

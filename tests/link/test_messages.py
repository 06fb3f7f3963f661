"""User-defined messages: DCCL bit counts worked out by hand, the queue's kinds (priority, ttl,
replace newest), on-demand sends and deliveries, and located errors for bad message specs."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from acomms_sim.link.messages import MessageError, MessageKind
from acomms_sim.link.packet import EncodingError, EnumField, FieldSpec
from acomms_sim.scenario import ScenarioError, dump_resolved, load, load_scenario
from acomms_sim.scenario.build import build_world
from acomms_sim.trace.sinks import MemorySink


# --- bit counts (DCCL: ceil(log2((max - min) / resolution + 1)), enum ceil(log2(n))) -------
@pytest.mark.parametrize(("field", "bits"), [
    (FieldSpec("depth", 0.0, 100.0, 0.1), 10),      # 1001 values: 2^9 = 512 < 1001 <= 1024
    (FieldSpec("heading", 0.0, 360.0, 1.0), 9),     # 361 values: 256 < 361 <= 512
    (FieldSpec("battery", 0.0, 1.0, 0.01), 7),      # 101 values: 64 < 101 <= 128
    (FieldSpec("x", -5000.0, 5000.0, 0.01), 20),    # 1 000 001 values: 2^19 < n <= 2^20
    (FieldSpec("flag", 0.0, 1.0, 1.0), 1),          # 2 values
    (FieldSpec("t", 0.0, 255.0, 1.0), 8),           # 256 values exactly
    (FieldSpec("t", 0.0, 256.0, 1.0), 9),           # 257 values: one more bit
    (EnumField("mode", ("a",)), 0),                 # one value: nothing to send
    (EnumField("mode", ("a", "b")), 1),
    (EnumField("mode", ("a", "b", "c")), 2),
    (EnumField("mode", ("a", "b", "c", "d")), 2),
    (EnumField("mode", ("a", "b", "c", "d", "e")), 3),
])
def test_field_bits_by_hand(field, bits):
    assert field.bits == bits


def test_message_size_and_round_trip():
    # 10 + 9 + 2 = 21 bits -> 3 bytes
    k = MessageKind("status", (FieldSpec("depth", 0.0, 100.0, 0.1),
                               FieldSpec("heading", 0.0, 360.0, 1.0),
                               EnumField("mode", ("idle", "track", "return"))))
    assert (k.bits, k.size_bytes) == (21, 3)
    data = k.encode({"depth": 42.06, "heading": 359.6, "mode": "track"})
    # depth 42.06 -> code 421, heading 359.6 -> 360, mode track -> 1, then 3 bits of padding
    word = ((421 << 9 | 360) << 2 | 1) << 3
    assert data == word.to_bytes(3, "big")
    assert k.decode(data) == {"depth": 42.1, "heading": 360.0, "mode": "track"}


@pytest.mark.parametrize(("values", "needle"), [
    ({"depth": 101.0, "mode": "idle"}, "outside [0.0, 100.0]"),
    ({"depth": float("nan"), "mode": "idle"}, "outside"),
    ({"depth": 1.0, "mode": "dive"}, "is not one of"),
    ({"mode": "idle"}, "'depth' is missing"),
    ({"depth": 1.0, "mode": "idle", "speed": 2}, "has no field 'speed'"),
])
def test_encoding_errors(values, needle):
    k = MessageKind("status", (FieldSpec("depth", 0.0, 100.0, 0.1),
                               EnumField("mode", ("idle", "track"))))
    with pytest.raises(EncodingError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        k.encode(values)


# --- scenarios ---------------------------------------------------------------------------
BASE = """\
version: 1
name: m
duration: 20
agents: {count: 3, vehicle: static}
comms:
  byte_rate: 100
  header_bytes: 4
  broadcast_period: 100.0
  broadcast_phase: 50.0
  collisions: false
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(textwrap.dedent(text))
    return p


def run(tmp_path: Path, messages: str, setup=None):
    s = load_scenario(write(tmp_path, BASE + messages))
    w = build_world(s)
    sink = MemorySink()
    w.hooks.subscribe(sink)
    got: dict[str, list] = {n: [] for n in w.nodes}
    for n, ep in w.endpoints.items():
        ep.on_message = got[n].append
    if setup is not None:
        w.env.process(setup(w))
    w.run()
    return w, sink, got


STATUS = """\
messages:
  - name: status
    fields:
      - {name: depth, min: 0, max: 100, resolution: 0.1}
      - {name: mode, enum: [idle, track, return]}
    from: auv1
    period_s: 5
    phase_s: 0.5
"""


def test_periodic_message_on_air_and_delivered(tmp_path):
    w, sink, got = run(tmp_path, STATUS)
    tx = [r for r in sink.txs if r.msg == "status"]
    # 12 bits -> 2 bytes + 4 header bytes = 6 bytes: 0.06 s at 100 B/s; at 0.5, 5.5, 10.5, 15.5
    assert [r.t for r in tx] == [0.5, 5.5, 10.5, 15.5]
    assert {r.bytes for r in tx} == {6} and {r.src for r in tx} == {"auv1"}
    assert all(abs(r.t_end - r.t - 0.06) < 1e-12 for r in tx)
    # a broadcast: both other nodes get each one, with the lowest values (no provider)
    assert len(got["auv2"]) == len(got["auv3"]) == 4 and not got["auv1"]
    assert got["auv2"][0].fields == {"depth": 0.0, "mode": "idle"}
    assert got["auv2"][0].src == "auv1" and got["auv2"][0].t_gen == 0.5


def test_on_demand_send_and_errors(tmp_path):
    msgs = STATUS.replace("period_s: 5\n    phase_s: 0.5\n", "on_demand: true\n")

    def setup(w):
        yield w.env.timeout(2.0)
        ep = w.endpoints["auv1"]
        assert ep.send("status", {"depth": 12.34, "mode": "track"}) is not None
        assert ep.send("status", {"depth": 1.0, "mode": "idle"}, dst="auv3") is not None
        with pytest.raises(MessageError, match="does not send"):
            w.endpoints["auv2"].send("status", {"depth": 1.0, "mode": "idle"})
        with pytest.raises(MessageError, match="unknown message kind"):
            ep.send("nope", {})
        with pytest.raises(MessageError, match="is not another node"):
            ep.send("status", {"depth": 1.0, "mode": "idle"}, dst="auv1")
        with pytest.raises(EncodingError):
            ep.send("status", {"depth": 1e3, "mode": "idle"})

    w, sink, got = run(tmp_path, msgs, setup)
    assert [m.fields for m in got["auv3"]] == [{"depth": 12.3, "mode": "track"},
                                               {"depth": 1.0, "mode": "idle"}]
    assert [m.fields for m in got["auv2"]] == [{"depth": 12.3, "mode": "track"}]  # not unicast
    unicast = [r for r in sink.txs if r.msg == "status" and r.dst == "auv3"]
    assert len(unicast) == 1 and unicast[0].attempt is None


def test_priority_ttl_and_replace(tmp_path):
    # auv1 queues at t = 1, while its modem is busy with a long message (1 + 4 bytes...).
    msgs = """\
    messages:
      - name: big
        fields: [{name: v, min: 0, max: 1.0e9, resolution: 1}]   # 30 bits -> 4 bytes
        from: auv1
        on_demand: true
      - name: low
        fields: [{name: v, min: 0, max: 1, resolution: 1}]
        from: auv1
        on_demand: true
      - name: high
        fields: [{name: v, min: 0, max: 1, resolution: 1}]
        from: auv1
        on_demand: true
        priority: 5
      - name: state
        fields: [{name: v, min: 0, max: 1, resolution: 1}]
        from: auv1
        on_demand: true
        replace: newest
      - name: stale
        fields: [{name: v, min: 0, max: 1, resolution: 1}]
        from: auv1
        on_demand: true
        ttl_s: 0.05
    """

    def setup(w):
        ep = w.endpoints["auv1"]
        yield w.env.timeout(1.0)
        ep.send("big", {"v": 7})          # on air [1.0, 1.08]: 8 bytes at 100 B/s
        ep.send("low", {"v": 0})          # queued; 5 bytes each: 0.05 s
        ep.send("stale", {"v": 0})        # expires at 1.05, still queued
        ep.send("state", {"v": 0})        # replaced by the next one
        ep.send("high", {"v": 1})         # jumps the queue
        ep.send("state", {"v": 1})

    w, sink, got = run(tmp_path, textwrap.dedent(msgs), setup)
    order = [(r.msg, round(r.t, 9)) for r in sink.txs if r.src == "auv1" and r.msg != "position"]
    # big ends at 1.08; then high (priority 5) 1.08-1.13; then low and state, oldest first
    assert order == [("big", 1.0), ("high", 1.08), ("low", 1.13), ("state", 1.18)]
    drops = [(r.cause, round(r.t, 9)) for r in sink.drops]
    assert ("ttl_expired", 1.05) in drops and ("replaced", 1.0) in drops
    assert [m.fields["v"] for m in got["auv2"] if m.kind == "state"] == [1]


def test_position_queue_policy_and_paper_default(tmp_path):
    s = load_scenario(write(tmp_path, BASE + "messages:\n  - {name: position, priority: 3}\n"))
    w = build_world(s)
    assert w.modems["auv1"].policies["position"].priority == 3.0
    assert load_scenario(write(tmp_path, dump_resolved(s))) == s
    plain = build_world(load_scenario(write(tmp_path, BASE)))
    assert plain.modems["auv1"].policies == {} and plain.endpoints == {}


# --- validation: located errors ----------------------------------------------------------
def errors_of(tmp_path: Path, text: str) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load(write(tmp_path, BASE + text))
    return [str(i) for i in info.value.issues]


def one(fields: str = "[{name: v, min: 0, max: 1, resolution: 0.1}]", extra: str = "") -> str:
    return f"messages:\n  - {{name: m1, fields: {fields}, on_demand: true{extra}}}\n"


@pytest.mark.parametrize(("text", "path", "needle"), [
    (one("[{name: v, min: 2, max: 1, resolution: 0.1}]"), "messages.0.fields.0",
     "min (2) is not below max (1)"),
    (one("[{name: v, min: 1, max: 1, resolution: 0.1}]"), "messages.0.fields.0",
     "is not below max"),
    (one("[{name: v, min: 0, max: 1, resolution: 0}]"), "messages.0.fields.0.resolution",
     "0 is too small"),
    (one("[{name: v, min: 0, max: 1, resolution: -1}]"), "messages.0.fields.0.resolution",
     "-1 is too small"),
    (one("[{name: v, min: 0, max: 1, resolution: 5}]"), "messages.0.fields.0",
     "resolution 5 is larger than the range"),
    (one("[{name: v, enum: []}]"), "messages.0.fields.0.enum", "the enum is empty"),
    (one("[{name: v, enum: [a, a]}]"), "messages.0.fields.0.enum", "enum values repeat"),
    (one("[]"), "messages.0", "a message needs fields"),
    (one("[{name: v, enum: [a]}, {name: v, enum: [b]}]"), "messages.0", "field names repeat"),
    (one(extra=", from: auv9"), "messages.0.from", "unknown node 'auv9'"),
    (one(extra=", from: [auv1, ghost]"), "messages.0.from.1", "unknown node 'ghost'"),
    (one(extra=", dst: auv7"), "messages.0.dst", "unknown node 'auv7'"),
    (one(extra=", ack: true"), "messages.0", "ack: true on a broadcast"),
    (one(extra=", period_s: 3"), "messages.0", "give exactly one of period_s and on_demand"),
    (one(extra=", from: auv2, dst: auv2"), "messages.0.from", "does not send to itself"),
    (one(extra=", max_attempts: 0"), "messages.0.max_attempts", "0 is too small"),
    (one(extra=", replace: oldest"), "messages.0.replace", "newest"),
    ("messages:\n  - {name: ack, fields: [{name: v, enum: [a]}], on_demand: true}\n",
     "messages.0", "reserved for acknowledgements"),
    ("messages:\n  - {name: position, period_s: 2}\n", "messages.0",
     "takes only priority, ttl_s and replace, not period_s"),
    (one() + "  - {name: m1, fields: [{name: w, enum: [a]}], on_demand: true}\n",
     "messages.1.name", "a second message called 'm1'"),
])
def test_bad_message_specs_are_located_errors(tmp_path, text, path, needle):
    lines = errors_of(tmp_path, text)
    assert any(f": {path}: " in line and needle in line for line in lines), lines
    file, line_no, col, _ = next(line for line in lines if f": {path}: " in line).split(":", 3)
    assert file.endswith("s.yaml") and int(line_no) >= 11 and int(col) >= 1


def test_a_message_larger_than_the_packet(tmp_path):
    text = BASE.replace("  collisions: false\n", "  collisions: false\n  frame_bytes: 3\n") + one(
        "[{name: a, min: 0, max: 1.0e9, resolution: 1}]")  # 30 bits = 4 bytes > 3
    with pytest.raises(ScenarioError) as info:
        load(write(tmp_path, text))
    lines = [str(i) for i in info.value.issues]
    assert any(": messages.0.fields: the message is 30 bits = 4 bytes and does not fit a "
               "3-byte frame" in line for line in lines), lines


def test_trace_list_by_kind_includes_drops(tmp_path):
    # a kind whose only packet expires in the queue: its drop record names it, and
    # `trace list --msg` finds it (its never-sent packet has no tx record)
    msgs = """\
    messages:
      - name: big
        fields: [{name: v, min: 0, max: 1.0e9, resolution: 1}]
        from: auv1
        period_s: 100
        phase_s: 1.0
      - name: stale
        fields: [{name: v, min: 0, max: 1, resolution: 1}]
        from: auv1
        period_s: 100
        phase_s: 1.0
        ttl_s: 0.05
    """
    from acomms_sim.runner import run
    from acomms_sim.trace import read, summary
    from acomms_sim.trace.read import select

    p = write(tmp_path, BASE + textwrap.dedent(msgs))
    run(load_scenario(p), tmp_path / "out", plots=False)
    lines = (tmp_path / "out" / "trace.jsonl").read_text().splitlines()
    drop = [line for line in lines if '"ev": "drop"' in line]
    assert drop == ['{"t": 1.05, "ev": "drop", "pkt": 1, "src": "auv1", "cause": "ttl_expired", '
                    '"bytes": 5, "msg": "stale"}']
    picked = select(read(tmp_path / "out"), msg=["stale"])
    assert picked["ev"].astype(str).tolist() == ["drop"]
    kinds = {k["msg"]: k for k in summary(tmp_path / "out")["kinds"]}
    assert kinds["stale"]["drops"] == {"ttl_expired": 1} and kinds["stale"]["tx"] == 0
    assert kinds["big"]["messages_delivered"] == 2  # the two other nodes

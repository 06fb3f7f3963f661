"""The own-position encoding and the traffic generator as plug-ins (``comms.message_encoding``,
``comms.traffic``: ``MODULE:ATTR`` or an entry point), with outcomes worked out by hand, and
bad names as located errors."""

from __future__ import annotations

import importlib
import struct
import sys
from pathlib import Path

import pytest

from acomms_sim.scenario import ScenarioError, load, load_scenario
from acomms_sim.scenario.build import build_world
from acomms_sim.scenario.plugins import KINDS, resolve
from acomms_sim.trace.sinks import MemorySink

PLUGIN = '''\
"""Test plug-ins: a float32 position encoding and a burst traffic generator."""
import struct
from itertools import count

from acomms_sim.link.packet import PositionMessage


class Float32:
    """t, x, y, z as four big-endian float32: 16 bytes."""

    name = "float32"

    def size_bytes(self):
        return 16

    def encode(self, message):
        return struct.pack(">4f", message.t, message.x, message.y, message.z)

    def decode(self, data):
        return PositionMessage(*struct.unpack(">4f", data[:16]))


def pairs(period_s, phase_s, jitter_s, rng):
    """Two broadcasts 0.5 s apart every other period."""
    for k in count():
        yield phase_s + 2 * k * period_s
        yield phase_s + 2 * k * period_s + 0.5


class NoDecode:
    def encode(self, message):
        return b""

    def size_bytes(self):
        return 0
'''

HEAD = """\
version: 1
name: t
duration: 10
agents: {count: 2, vehicle: static}
comms:
  byte_rate: 100
  broadcast_period: 1.0
  broadcast_phase: 0.0
  collisions: false
  half_duplex: false
"""


@pytest.fixture
def module(tmp_path, monkeypatch):
    site = tmp_path / "site"
    site.mkdir()
    (site / "pl_msg.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "pl_msg", raising=False)
    importlib.invalidate_caches()
    return site


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


def test_an_encoding_plugin_sets_the_bytes_on_air(tmp_path, module):
    p = _write(tmp_path, HEAD + '  message_encoding: "pl_msg:Float32"\n')
    w = build_world(load_scenario(p))
    sink = MemorySink()
    w.hooks.subscribe(sink)
    got = []
    w.channel.receivers["auv2"] = lambda packet, message, record: got.append(message)
    w.run()
    assert {r.bytes for r in sink.txs} == {16}  # 16 bytes, no header
    assert all(abs(r.t_end - r.t - 0.16) < 1e-12 for r in sink.txs)
    assert got and got[0].t == 0.0 and got[0].x == pytest.approx(
        struct.unpack(">f", struct.pack(">f", w.position_of("auv1")[0]))[0])


def test_a_traffic_plugin_sets_the_generation_times(tmp_path, module):
    p = _write(tmp_path, HEAD + '  traffic: "pl_msg:pairs"\n')
    w = build_world(load_scenario(p))
    sink = MemorySink()
    w.hooks.subscribe(sink)
    w.run()
    times = sorted({r.t_gen for r in sink.txs if r.src == "auv1"})
    assert times == [0.0, 0.5, 2.0, 2.5, 4.0, 4.5, 6.0, 6.5, 8.0, 8.5]


@pytest.mark.parametrize(("snippet", "path", "needle"), [
    ('  message_encoding: "pl_msg:NoDecode"\n', "comms.message_encoding",
     "has no method decode()"),
    ("  message_encoding: float32\n", "comms.message_encoding",
     "unknown kind 'float32'"),
    ('  traffic: "pl_msg:nothing"\n', "comms.traffic", "has no attribute 'nothing'"),
    ("  traffic: bursty\n", "comms.traffic", "expected one of: periodic, poisson"),
])
def test_bad_encoding_and_traffic_plugins_are_located_errors(tmp_path, module, snippet, path,
                                                             needle):
    with pytest.raises(ScenarioError) as info:
        load(_write(tmp_path, HEAD + snippet))
    lines = [str(i) for i in info.value.issues]
    assert any(f": {path}: " in line and needle in line for line in lines), lines


def test_the_built_in_encodings_and_traffic_are_the_registries():
    from acomms_sim.scenario.build import ENCODINGS, TRAFFIC

    for kind, registry in (("encoding", ENCODINGS), ("traffic", TRAFFIC)):
        assert list(KINDS[kind].names) == list(registry), kind
        assert all(resolve(kind, n).obj is registry[n] for n in registry)
    assert KINDS["encoding"].group == "acomms_sim.encodings"
    assert KINDS["traffic"].group == "acomms_sim.traffic"

"""A broadcast's payload is decoded once for all its receivers (the built-in encodings are
pure functions of the bytes), and each receiver still gets its own payload noise; a plug-in
encoding is asked at every reception."""

from __future__ import annotations

import pytest

import acomms_sim
from acomms_sim.link import packet as packet_module
from acomms_sim.link.channel import Channel

pytestmark = pytest.mark.filterwarnings("ignore::acomms_sim.scenario.ScenarioWarning")


def test_one_decode_per_payload(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[bytes] = []
    decode = packet_module.CompactEncoding.decode

    def counted(self, data):  # type: ignore[no-untyped-def]
        calls.append(data)
        return decode(self, data)

    monkeypatch.setattr(packet_module.CompactEncoding, "decode", counted)
    s = acomms_sim.load_scenario("paper-fig5", overrides=["duration=20"])
    res = acomms_sim.run(s)
    rx = res.trace().query("ev == 'rx' and outcome == 'delivered'")
    # three agents, each broadcast heard by the two others: two receptions a packet
    assert len(rx) == 2 * rx["pkt"].nunique() > 0
    assert len(calls) == rx["pkt"].nunique() == len(set(calls))


def _channel():  # type: ignore[no-untyped-def]
    from acomms_sim.scenario.build import build_world

    return build_world(acomms_sim.load_scenario("paper-fig6", overrides=["duration=5"])).channel


def test_noise_is_drawn_per_reception() -> None:
    ch = _channel()
    assert isinstance(ch, Channel) and ch.payload_noise_std == pytest.approx(0.1)  # 0.01 m^2
    m = ch.encoding.encode(packet_module.PositionMessage(1.0, 2.0, 3.0, -4.0))
    pkt = packet_module.Packet(1, "auv1", "position", m, 12)
    a, b = ch._decode(pkt), ch._decode(pkt)
    assert a.t == b.t == 1.0  # the time stamp is not noised
    assert a.x != b.x and abs(a.x - 2.0) < 1.0 and abs(b.x - 2.0) < 1.0


def test_a_plugin_encoding_is_asked_each_time() -> None:
    class Mine:
        name = "mine"
        calls = 0

        def encode(self, message):  # type: ignore[no-untyped-def]
            return b"x"

        def decode(self, data):  # type: ignore[no-untyped-def]
            Mine.calls += 1
            return packet_module.PositionMessage(0.0, 0.0, 0.0, 0.0)

    ch = _channel()
    ch.encoding = Mine()
    pkt = packet_module.Packet(1, "auv1", "position", b"x", 12)
    ch._decode(pkt)
    ch._decode(pkt)
    assert Mine.calls == 2


def test_noise_drawn_in_blocks_is_three_at_a_time() -> None:
    # the draws a block at a time are the values numpy gives three at a time from the same
    # stream, in order (normal fills its output one draw after another); a block runs out
    # after NOISE_BLOCK / 3 receptions and the next is drawn; the standard deviation is read
    # at each reception
    import numpy as np

    from acomms_sim.link.channel import NOISE_BLOCK

    ch = _channel()
    assert isinstance(ch, Channel)
    ch.rng = np.random.default_rng(7)
    same = np.random.default_rng(7)
    m = ch.encoding.encode(packet_module.PositionMessage(1.0, 2.0, 3.0, -4.0))
    pkt = packet_module.Packet(1, "auv1", "position", m, 12)
    for i in range(NOISE_BLOCK // 3 + 5):
        if i == 100:  # a new standard deviation scales the draws from where the stream is
            ch.payload_noise_std = 0.5
        got = ch._decode(pkt)
        n = same.normal(0.0, ch.payload_noise_std, 3)
        assert (got.x, got.y, got.z) == (2.0 + n[0], 3.0 + n[1], -4.0 + n[2])

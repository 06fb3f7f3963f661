"""Modem presets, frames and frame errors, against their sources and hand-worked numbers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

import acomms_sim
from acomms_sim.cli.app import _register, app
from acomms_sim.link.modems import MODEMS, noncoherent_bfsk_fer, umodem_fh_fsk_per
from acomms_sim.scenario.schema import Scenario


def _scenario(comms, duration=20.0, count=3, **extra):
    return Scenario.model_validate({
        "version": 1, "name": "modems", "seed": 4, "duration": duration,
        "agents": {"count": count, "vehicle": "static"}, "formation": {"radius": 10.0},
        "comms": {"broadcast_phase": 0.0, **comms}, **extra})


def test_umodem_fh_fsk_per_matches_ns3():
    # ns-3 UanPhyPerUmodem for a 32-byte frame (shared/reference/acoustics.md 1.6, computed
    # from the formula): 0.74 at 7.5 dB, 0.066 at 8 dB; 0 from 10 dB, 1 up to 6 dB.
    assert umodem_fh_fsk_per(7.5) == pytest.approx(0.74, abs=0.005)
    assert umodem_fh_fsk_per(8.0) == pytest.approx(0.066, abs=0.001)
    assert umodem_fh_fsk_per(10.0) == 0.0 and umodem_fh_fsk_per(6.0) == 1.0


def test_presets_quote_their_sources():
    # WHOI ros_acomms mac_utils.py: PSK rate 1 192 bytes in 3072 ms, rate 3 512 in 3072 ms,
    # rate 5 2048 in 3000 ms; Goby mm_driver.cpp: 3 x 64, 2 x 256, 8 x 256; rate 0: 80 bit/s,
    # one 32-byte frame. Rate 5 with the 0.3 s probe: 2048 x 8 / 3.3 = 4965 bit/s (~5000).
    m = MODEMS
    assert (m["micromodem_psk1"].frames_per_packet, m["micromodem_psk1"].frame_bytes) == (3, 64)
    assert m["micromodem_psk1"].packet_airtime_s == pytest.approx(3.072 + 0.3)
    assert m["micromodem_psk3"].packet_bytes == 512
    assert m["micromodem_psk3"].packet_airtime_s == pytest.approx(3.072 + 0.3)
    assert m["micromodem_psk5"].packet_bytes == 2048
    assert m["micromodem_psk5"].burst_rate_bps == pytest.approx(4965, abs=1)
    assert m["micromodem_fsk0"].burst_rate_bps == pytest.approx(80.0)
    # ros_acomms sim_packet_performance_node.py: rate 1's FER is 0.17 at -6.845 dB
    assert dict(m["micromodem_psk1"].fer_curve)[-6.84530249111293] == 0.17
    assert all(p.sources for p in m.values())


def test_preset_fills_what_is_left_out_and_explicit_keys_win():
    s = _scenario({"modem": "micromodem_psk1"})
    c = s.comms
    assert (c.byte_rate, c.preamble_s, c.frame_bytes, c.frames_per_packet) == (
        62.5, 0.3, 64, 3)
    assert c.fer_curve[3] == (-6.84530249111293, 0.17)
    c = _scenario({"modem": "micromodem_psk1", "byte_rate": 50.0, "frame_bytes": 32}).comms
    assert (c.byte_rate, c.frame_bytes, c.preamble_s) == (50.0, 32, 0.3)


def test_airtime_of_a_one_frame_position_message_at_psk_rate1():
    # an 11-byte compact message fills one 64-byte frame: 64 / 62.5 + 0.3 = 1.324 s on air
    res = acomms_sim.run(_scenario({"modem": "micromodem_psk1", "broadcast_period": 10.0,
                                    "collisions": False, "half_duplex": False}, duration=5.0))
    tx = res._memory.txs[0]
    assert tx.bytes == 64
    assert tx.t_end - tx.t == pytest.approx(1.324)
    rx = res._memory.rxs[0]
    assert (rx.frames, rx.frames_ok, rx.outcome) == (1, 1, "delivered")  # SNR ~ 63 dB


def test_message_spans_frames_and_frames_are_lost_independently():
    # 4-byte frames, 3 per packet: the 11-byte message takes 3 frames (12 bytes on air); a
    # constant FER of 0.3 per frame: frames_ok ~ Binomial(3, 0.7), delivered 0.7^3 = 0.343.
    s = _scenario({"frame_bytes": 4, "frames_per_packet": 3, "collisions": False,
                   "half_duplex": False, "fer_curve": [[-100, 0.3], [200, 0.3]]},
                  duration=2000.0)
    res = acomms_sim.run(s)
    assert {t.bytes for t in res._memory.txs} == {12}
    ok = np.array([r.frames_ok for r in res._memory.rxs])
    n = len(ok)
    assert n == 12_000 and {r.frames for r in res._memory.rxs} == {3}
    for k in range(4):
        p = math.comb(3, k) * 0.7**k * 0.3 ** (3 - k)
        assert abs(np.mean(ok == k) - p) < 4 * math.sqrt(p * (1 - p) / n)
    lost = [r for r in res._memory.rxs if r.frames_ok < 3]
    assert {(r.outcome, r.cause) for r in lost} == {("lost", "snr")}


def test_frame_error_rate_follows_the_curve_at_the_link_snr():
    # 3 nodes on a 10 m circle, 17.32 m apart: TL = 15 log10(17.32) + 0.0173 x 6.1 = 18.7 dB;
    # noise 75.5 dB (25 kHz, 5 kHz band): a 99.2 dB source gives SNR 5.0 dB. PSK rate 5's
    # curve (ros_acomms) between (4.443, 0.135) and (6.015, 0): FER(5.0) = 0.135 x (6.015 -
    # 5.0) / (6.015 - 4.443) = 0.087 per frame; the message is one 256-byte frame.
    s = _scenario({"modem": "micromodem_psk5", "collisions": False, "half_duplex": False,
                   "byte_rate": 1000.0, "broadcast_period": 0.5,
                   "phy": {"source_level_db": 99.2}}, duration=2000.0)
    res = acomms_sim.run(s)
    rxs = res._memory.rxs
    snr = rxs[0].snr_db
    assert snr == pytest.approx(5.0, abs=0.2)
    fer = 0.135 * (6.01504558096942 - snr) / (6.01504558096942 - 4.44256115246717)
    ok = np.mean([r.outcome == "delivered" for r in rxs])
    assert abs(ok - (1 - fer)) < 4 * math.sqrt(fer * (1 - fer) / len(rxs))


def test_noncoherent_bfsk_frame_error_rate_by_hand():
    # Pb = exp(-Eb/2N0) / 2; with B = Rb and one bit, Eb/N0 = SNR: at 5 dB, 0.5 exp(-3.1623/2)
    # = 0.1029, MathWorks berawgn(5, 'fsk', 2, 'noncoherent') (its fskdemod example)
    assert noncoherent_bfsk_fer(5.0, 1.0, 1.0, 1) == pytest.approx(0.1029, abs=5e-5)
    # UnetStack's CONTROL frame: 18 bytes = 144 bits in 2.04 s (70.588 bit/s) over 4160 Hz:
    # Eb/N0 = SNR x 4160 / 70.588 = SNR x 58.93 (+17.70 dB).
    rb = 144 / 2.04
    # -6 dB: Eb/N0 = 0.25119 x 58.93 = 14.803; Pb = 0.5 exp(-7.4017) = 3.051e-4;
    # FER = 1 - (1 - 3.051e-4)^144 = 0.0430
    assert noncoherent_bfsk_fer(-6.0, 4160.0, rb, 144) == pytest.approx(0.0430, abs=5e-5)
    # -8 dB: Eb/N0 = 0.15849 x 58.93 = 9.340; Pb = 0.5 exp(-4.670) = 4.685e-3;
    # FER = 1 - (1 - 4.685e-3)^144 = 1 - exp(144 ln 0.995315) = 0.4915
    assert noncoherent_bfsk_fer(-8.0, 4160.0, rb, 144) == pytest.approx(0.4915, abs=5e-4)
    # -10 dB: Eb/N0 = 5.893, Pb = 0.02626, FER = 1 - 0.97374^144 = 0.978
    assert noncoherent_bfsk_fer(-10.0, 4160.0, rb, 144) == pytest.approx(0.978, abs=5e-4)


def test_unetstack_fhbfsk_preset_is_unet_audios_control_channel():
    # Unet audio's phy[1] (org-arl/unet-blog, 2020-12-06): frameLength 18, frameDuration 2.04 s,
    # dataRate 70.588234 bit/s, a 480-sample preamble at the 12 kHz baseband rate (0.04 s):
    # 18 bytes in 2.04 - 0.04 = 2.0 s is 9 bytes/s of data.
    m = MODEMS["unetstack_fhbfsk"]
    assert (m.frame_bytes, m.frames_per_packet, m.byte_rate) == (18, 1, 9.0)
    assert m.preamble_s == pytest.approx(0.04)
    assert m.packet_airtime_s == pytest.approx(2.04)
    assert m.burst_rate_bps == pytest.approx(70.588234, abs=5e-6)  # printed as a float32
    curve = dict(m.fer_curve)
    assert curve[-6.0] == pytest.approx(0.0430, abs=5e-5)
    assert curve[-8.0] == pytest.approx(0.4915, abs=5e-4)
    assert curve[0.0] == 0.0 and curve[-12.0] > 0.9999
    assert any("unet-blog" in src for src in m.sources)
    assert any("Proakis" in src for src in m.sources)


def test_unetstack_fhbfsk_on_air_and_its_frame_errors():
    # the 11-byte compact message in one 18-byte frame: 18 / 9 + 0.04 = 2.04 s on air; at a
    # source level giving an SNR near -7 dB (17.32 m apart, TL 18.7 dB, noise 75.5 dB in the
    # default 5 kHz band at 25 kHz: SL 87.2 dB) the delivered share follows 1 - FER(SNR)
    s = _scenario({"modem": "unetstack_fhbfsk", "collisions": False, "half_duplex": False,
                   "broadcast_period": 2.5, "phy": {"source_level_db": 87.2}},
                  duration=3000.0)
    res = acomms_sim.run(s)
    tx = res._memory.txs[0]
    assert tx.bytes == 18 and tx.t_end - tx.t == pytest.approx(2.04)
    rxs = res._memory.rxs
    snr = rxs[0].snr_db
    assert snr == pytest.approx(-7.0, abs=0.2)
    fer = noncoherent_bfsk_fer(snr, 4160.0, 144 / 2.04, 144)  # the tabulated curve, 0.25 dB
    tab = float(np.interp(snr, *zip(*MODEMS["unetstack_fhbfsk"].fer_curve, strict=True)))
    assert tab == pytest.approx(fer, abs=0.01)
    ok = np.mean([r.outcome == "delivered" for r in rxs])
    assert abs(ok - (1 - tab)) < 4 * math.sqrt(tab * (1 - tab) / len(rxs))


def test_trace_lines_carry_frames(tmp_path):
    s = _scenario({"modem": "micromodem_fsk0", "broadcast_period": 10.0}, duration=5.0)
    acomms_sim.run(s, tmp_path / "run")
    lines = [json.loads(x) for x in (tmp_path / "run" / "trace.jsonl").read_text().splitlines()]
    rx = next(x for x in lines if x.get("ev") == "rx")
    assert rx["frames"] == 1 and rx["frames_ok"] in (0, 1)
    plain = _scenario({"broadcast_period": 10.0}, duration=5.0)
    acomms_sim.run(plain, tmp_path / "plain")
    rx = next(json.loads(x) for x in (tmp_path / "plain" / "trace.jsonl").read_text()
              .splitlines() if '"rx"' in x)
    assert "frames" not in rx


def test_modems_command_lists_presets_with_sources():
    _register()
    res = CliRunner().invoke(app, ["modems", "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.output)
    assert [r["name"] for r in rows] == list(MODEMS)
    assert all(r["sources"] and r["fer_curve"] for r in rows)
    table = CliRunner().invoke(app, ["modems"])
    assert table.exit_code == 0 and "micromodem_psk5" in table.output

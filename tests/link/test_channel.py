"""The channel and modems in small worlds, checked against numbers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

import acomms_sim
from acomms_sim.link.loss.gilbert_elliott import GilbertElliottLoss, long_run_loss
from tests.conftest import scenario


def rx_records(res):
    return res._memory.rxs


def tx_records(res):
    return res._memory.txs


def test_delay_and_airtime_exact_for_known_geometry():
    # auv1 at the origin, auv2 at (300, 400, 0): 500 m, 1500 m/s -> 1/3 s of delay;
    # 12 header + 11 compact bytes at 100 B/s + 0.2 s preamble -> 0.43 s on air.
    s = scenario(agents={"list": [
        {"id": "auv1", "start": [0, 0, -10], "vehicle": "static", "broadcast_phase": 0.5},
        {"id": "auv2", "start": [300, 400, -10], "vehicle": "static", "broadcast_phase": 5.0}]},
        duration=1.0, comms={"header_bytes": 12, "preamble_s": 0.2, "broadcast_period": 10.0})
    res = acomms_sim.run(s)
    (tx,) = tx_records(res)
    (rx,) = rx_records(res)
    assert tx.t == 0.5 and tx.bytes == 23
    assert tx.t_end - tx.t == pytest.approx(0.43, abs=1e-9)
    assert rx.dist_m == pytest.approx(500.0, abs=1e-9)
    assert rx.delay_s == pytest.approx(1 / 3, abs=1e-9)
    assert rx.t_start == pytest.approx(0.5 + 1 / 3, abs=1e-9)
    assert rx.t == pytest.approx(0.5 + 1 / 3 + 0.43, abs=1e-9)
    assert rx.outcome == "delivered" and rx.cause is None
    assert res.metrics["comms"]["latency_mean_s"] == pytest.approx(1 / 3 + 0.43, abs=1e-9)


def _batch_se(values: np.ndarray, batches: int = 25) -> float:
    """Standard error of the mean by batch means (receptions are correlated in time)."""
    means = np.array([b.mean() for b in np.array_split(values, batches)])
    return float(means.std(ddof=1) / math.sqrt(batches))


@pytest.mark.parametrize("load", [0.01, 0.03, 0.06])
def test_pure_aloha_delivered_fraction(load):
    # N nodes, Poisson traffic of rate lam each, airtime T = 0.12 s (12-byte frames at
    # 100 B/s), delay ~ 7e-7 s (1 mm ring):
    # a reception survives when none of the other N - 1 nodes (the receiver included, by
    # half-duplex) starts within T either side: P = exp(-2 (N - 1) lam T).
    n, airtime = 5, 0.12
    lam = load / airtime
    s = scenario(agents={"count": n, "vehicle": "static"}, formation={"radius": 0.001},
                 duration=40_000 * 1 / (n * lam) / (n - 1) * 3, seed=7,
                 comms={"traffic": "poisson", "broadcast_period": 1 / lam, "byte_rate": 100.0,
                        "frame_bytes": 12, "broadcast_phase": 0.0})
    res = acomms_sim.run(s)
    ok = np.array([r.cause is None for r in rx_records(res)], dtype=float)
    expected = math.exp(-2 * (n - 1) * lam * airtime)
    assert len(ok) > 30_000
    assert abs(ok.mean() - expected) < 3 * _batch_se(ok)


def test_tdma_no_collisions_at_full_load_with_long_delays():
    # A 1 km ring of 6: the largest delay is 2 km... no, the diameter 1000 m -> 0.667 s; airtime
    # 0.23 s; a 0.9 s slot covers both. Every slot used: period = cycle = 6 x 0.9 s.
    s = scenario(agents={"count": 6, "vehicle": "static"}, formation={"radius": 500.0},
                 duration=540.0, comms={"header_bytes": 12, "mac": {"kind": "tdma",
                                        "slot_s": 0.9}, "broadcast_period": 5.4})
    res = acomms_sim.run(s)
    c = res.metrics["comms"]
    assert c["packets_sent"] == 600  # 540 s / 5.4 s x 6 nodes
    assert c["receptions"] == 3000 and c["delivered"] == 3000
    assert c["lost_by_cause"] == {}


def test_tdma_too_short_slots_collide_and_warn():
    with pytest.warns(UserWarning, match="shorter than airtime"):
        acomms_sim.load_scenario("tdma-ring", ["comms.mac.slot_s=0.2", "duration=20"])


def test_gilbert_elliott_long_run_loss_and_burst_length():
    # p = 0.05, r = 0.2, k = 0.98, h = 0.1:
    # loss = (1-k) r/(p+r) + (1-h) p/(p+r) = 0.02 * 0.8 + 0.9 * 0.2 = 0.196
    p, r, loss_good, loss_bad = 0.05, 0.2, 0.02, 0.9
    model = GilbertElliottLoss(p, r, loss_good, loss_bad, np.random.default_rng(3))
    lost = np.array([model.evaluate(1.0).cause is not None for _ in range(200_000)], float)
    assert long_run_loss(p, r, loss_good, loss_bad) == pytest.approx(0.196)
    assert abs(lost.mean() - 0.196) < 3 * _batch_se(lost, 50)
    # h = 0, k = 1: runs of losses are the sojourns in B, mean 1/r = 5 packets
    model = GilbertElliottLoss(p, r, 0.0, 1.0, np.random.default_rng(4))
    seq = np.array([model.evaluate(1.0).cause is not None for _ in range(200_000)], int)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], seq, [0]])))
    runs = edges[1::2] - edges[::2]
    assert abs(runs.mean() - 1 / r) < 3 * runs.std(ddof=1) / math.sqrt(len(runs))


def test_gilbert_elliott_from_mean_loss_in_scenario():
    s = scenario(comms={"loss": {"kind": "gilbert_elliott", "mean_loss": 0.2, "mean_burst": 3}})
    ge = s.comms.loss[0]
    assert ge.p_bg == pytest.approx(1 / 3) and ge.p_gb == pytest.approx(1 / 12)


def test_dropouts_lose_exactly_the_packets_in_their_windows():
    # 3 nodes 10 m apart, broadcasting once a second at phases 0, 0.3 and 0.6 s (no overlaps:
    # 0.23 s on air + 6.7 ms of delay < 0.3 s).
    agents = {"list": [
        {"id": f"auv{k + 1}", "start": [10.0 * k, 0, -10], "vehicle": "static",
         "broadcast_phase": 0.3 * k} for k in range(3)]}
    s = scenario(duration=60.0, agents=agents, comms={"header_bytes": 12, "dropouts": [
        {"node": "auv1", "start": 10, "end": 20},                 # tx (the default mode)
        {"node": "auv2", "start": 30, "end": 40, "mode": "rx"},
        {"node": "auv3", "start": 50, "mode": "both"},            # open-ended
        {"link": ["auv1", "auv2"], "start": 25, "end": 27}]})
    res = acomms_sim.run(s)
    drops = res._memory.drops
    assert sorted(d.t for d in drops if d.src == "auv1") == [float(k) for k in range(10, 20)]
    assert sorted(d.t for d in drops if d.src == "auv3") == pytest.approx(
        [k + 0.6 for k in range(50, 60)])
    assert all(d.cause == "tx_dropout" for d in drops)
    for r in rx_records(res):
        expect = None
        if r.dst == "auv2" and r.t_start < 40 and r.t >= 30:
            expect = "rx_dropout"
        elif r.dst == "auv3" and r.t >= 50:
            expect = "rx_dropout"
        elif (r.src, r.dst) == ("auv1", "auv2") and r.t_start < 27 and r.t >= 25:
            expect = "link_down"
        assert r.cause == expect, r
    counts = {n: sum(1 for x in tx_records(res) if x.src == n) for n in ("auv1", "auv2", "auv3")}
    assert counts == {"auv1": 50, "auv2": 60, "auv3": 50}
    lost = res.metrics["comms"]["lost_by_cause"]
    # rx at auv2 in [30, 40): 10 s x 2 senders; auv3 deaf from 50: 10 x 2 (auv3 is silent
    # itself); link auv1->auv2 down over [25, 27): the packets of 25 and 26 s
    assert lost == {"rx_dropout": 20 + 20, "link_down": 2}


def _line(collisions):
    # receiver R at 0, near sender A at 10 m, far sender B at 1000 m along x; B sends at 0,
    # A at 0.66 s: at R, B arrives over [0.6667, 0.8967], A over [0.6667, 0.8967] (~0.7 ms
    # later): they overlap. Received levels differ by TL(1000) - TL(10) = 51.1 - 15.1 = 36 dB.
    return scenario(duration=1.0, agents={"list": [
        {"id": "R", "start": [0, 0, -10], "vehicle": "static", "broadcast_phase": 0.3},
        {"id": "A", "start": [10, 0, -10], "vehicle": "static", "broadcast_phase": 0.66},
        {"id": "B", "start": [1000, 0, -10], "vehicle": "static", "broadcast_phase": 0.0}]},
        comms={"header_bytes": 12, "broadcast_period": 10.0, "collisions": collisions})


def test_sinr_capture_near_sender_survives_far_one_lost():
    res = acomms_sim.run(_line("sinr"))
    at_r = {r.src: r for r in rx_records(res) if r.dst == "R"}
    assert at_r["A"].outcome == "delivered"
    assert at_r["A"].snr_db == pytest.approx(36.0, abs=0.5)  # SINR, noise far below
    assert at_r["B"].cause == "collision"
    assert at_r["B"].snr_db == pytest.approx(-36.0, abs=0.5)


def test_protocol_collisions_lose_both():
    res = acomms_sim.run(_line(True))
    at_r = {r.src: r for r in rx_records(res) if r.dst == "R"}
    assert at_r["A"].cause == at_r["B"].cause == "collision"


def test_half_duplex_loses_receptions_overlapping_own_transmission():
    # auv1 sends at 0, auv2 at 0.1: auv2 is on air [0.1, 0.33] while auv1's packet arrives
    # [0.0115, 0.2415] -> lost at auv2 (half_duplex); and auv2's arrives at auv1 after auv1's
    # transmission ended at 0.23 + ... : [0.1115, 0.3415] overlaps auv1's [0, 0.23] -> lost.
    s = scenario(duration=1.0, agents={"list": [
        {"id": "auv1", "start": [0, 0, -10], "vehicle": "static", "broadcast_phase": 0.0},
        {"id": "auv2", "start": [17.32, 0, -10], "vehicle": "static", "broadcast_phase": 0.1}]},
        comms={"header_bytes": 12, "broadcast_period": 10.0})
    causes = {(r.src, r.dst): r.cause for r in rx_records(acomms_sim.run(s))}
    assert causes == {("auv1", "auv2"): "half_duplex", ("auv2", "auv1"): "half_duplex"}
    s2 = s.model_copy(update={"comms": s.comms.model_copy(update={"half_duplex": False})})
    causes = {(r.src, r.dst): r.cause for r in rx_records(acomms_sim.run(s2))}
    assert causes == {("auv1", "auv2"): None, ("auv2", "auv1"): None}


def test_queue_full_drops():
    # 1 byte/s and 11-byte messages: 11 s on air each, one generated a second; the queue
    # holds 2: of the first 5 packets, #0 goes on air at t=0, #1 and #2 wait, #3 and #4 drop.
    s = scenario(duration=5.0, agents={"count": 2, "vehicle": "static"},
                 comms={"byte_rate": 1.0, "queue_size": 2})
    res = acomms_sim.run(s)
    drops = [(d.src, d.t, d.cause) for d in res._memory.drops if d.src == "auv1"]
    assert drops == [("auv1", 3.0, "queue_full"), ("auv1", 4.0, "queue_full")]


def test_range_and_bernoulli_and_link_override():
    s = scenario(duration=2000.0, comms={
        "loss": {"kind": "range", "max_range": 15.0},  # 17.3 m apart: all lost by range
        "links": [{"src": "auv1", "dst": "auv2", "loss": {"kind": "bernoulli", "p": 0.25}}],
        "mac": {"kind": "tdma", "slot_s": 0.3}})
    rxs = rx_records(acomms_sim.run(s))
    over = [r for r in rxs if (r.src, r.dst) == ("auv1", "auv2")]
    others = [r for r in rxs if (r.src, r.dst) != ("auv1", "auv2")]
    assert all(r.cause == "range" for r in others)
    lost = np.mean([r.cause == "random_loss" for r in over])
    assert abs(lost - 0.25) < 3 * math.sqrt(0.25 * 0.75 / len(over))


def test_snr_loss_threshold_by_range():
    # 25 kHz, SL 140 dB, B 5 kHz, s 0.5, w 5: noise 38.55 + 36.99 = 75.5 dB; with the 8 dB
    # threshold the SNR falls below at TL > 56.5 dB: at 10 m TL = 15.2 (kept), 1.7 km TL = 58.8.
    s = scenario(duration=3.0, agents={"list": [
        {"id": "a", "start": [0, 0, -10], "vehicle": "static", "broadcast_phase": 0.0},
        {"id": "b", "start": [10, 0, -10], "vehicle": "static", "broadcast_phase": 1.0},
        {"id": "c", "start": [1700, 0, -10], "vehicle": "static", "broadcast_phase": 2.0}]},
        comms={"broadcast_period": 10.0, "loss": {"kind": "snr", "source_level_db": 140}})
    rxs = {(r.src, r.dst): r for r in rx_records(acomms_sim.run(s))}
    assert rxs[("a", "b")].cause is None
    assert rxs[("a", "c")].cause == "snr"
    assert rxs[("a", "b")].snr_db == pytest.approx(140 - 15.06 - 75.54, abs=0.05)

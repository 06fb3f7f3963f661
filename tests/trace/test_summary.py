"""The summary of the hand-made trace, checked against figures worked out by hand.

data/small_trace.jsonl: auv3 -- 300 m -- auv1 -- 150 m -- auv2 on a line (delays 0.2, 0.1 and
0.3 s), 20-byte packets at 100 B/s (0.2 s airtime), duration 20 s, broadcast period 2 s.

pkt  src   t     t_gen  at auv1                at auv2               at auv3
1    auv1  0.5   0.5    -                      delivered 0.8         delivered 0.9
2    auv2  1.0   1.0    delivered 1.3          -                     random_loss 1.5
3    auv3  1.6   1.5    delivered 2.0          delivered 2.1         -
4    auv1  2.5   2.5    -                      half_duplex 2.8       collision 2.9
5    auv2  2.55  2.55   half_duplex 2.85       -                     collision 3.05
6    auv3  drop queue_full at 3.0
7    auv1  4.5   4.5    -   (msg status)       delivered 4.8         burst_loss 4.9
8    auv2  5.0   4.8    delivered 5.3          -                     range 5.5
9    auv3  6.0   5.5    snr 6.4                delivered 6.5         -
10   auv1  8.5   8.5    -                      delivered 8.8         rx_dropout 8.9
11   auv2  9.0   9.0    delivered 9.3          -                     rx_dropout 9.5
12   auv1  10.5  10.5   -                      link_down 10.8        rx_dropout 10.9
13   auv3  drop tx_dropout at 13.0
14   auv1  14.5  14.5   -                      delivered 14.8        delivered 14.9
15   auv3  drop tx_dropout at 17.0
16   auv2  19.8  19.8   delivered 20.1         -                     delivered 20.3

Deliveries after t = 20 (pkt 16) count as delivered and in latency, not in AoI.
"""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import acomms_sim.trace as trace
from acomms_sim.analysis.trace_summary import (
    aoi_at,
    aoi_curve,
    aoi_stats,
    connectivity,
    disconnected_time,
    graph_connectivity,
    link_graph,
    receptions,
    summarize,
)

approx = pytest.approx

# Expected per link: receptions, delivered, lost, pdr, latency mean, p95, AoI mean, AoI max.
# AoI is the integral of the sawtooth over [0, 20] / 20, e.g. auv1 -> auv2, deliveries at
# 0.8 (g 0.5), 4.8 (4.5), 8.8 (8.5), 14.8 (14.5):
#   0.8^2/2 + (0.3+4.3)/2*4 + (0.3+4.3)/2*4 + (0.3+6.3)/2*6 + (0.3+5.5)/2*5.2
#   = 0.32 + 9.2 + 9.2 + 19.8 + 15.08 = 53.6 -> mean 2.68, max 6.3 (just before 14.8).
# auv1 -> auv3 (0.9 g 0.5; 14.9 g 14.5): 0.405 + 103.6 + 15.045 = 119.05 -> 5.9525, max 14.4.
# auv2 -> auv1 (1.3 g 1.0; 5.3 g 4.8; 9.3 g 9.0; 20.1 too late): 0.845 + 9.2 + 10.0 + 60.455
#   = 80.5 -> 4.025, max 11.0 at the end; latencies 0.3, 0.5, 0.3, 0.3 -> mean 0.35,
#   p95 = 0.3 + 0.85 * 0.2 = 0.47 (linear interpolation at rank 0.95 * 3 = 2.85).
# auv2 -> auv3: the only delivery is at 20.3 > 20: AoI = t, mean 10, max 20; latency 0.5.
# auv3 -> auv1 (2.0 g 1.5): 2.0 + (0.5+18.5)/2*18 = 173 -> 8.65, max 18.5.
# auv3 -> auv2 (2.1 g 1.5; 6.5 g 5.5): 2.205 + 12.32 + 104.625 = 119.15 -> 5.9575, max 14.5;
#   latencies 0.6, 1.0 -> mean 0.8, p95 0.6 + 0.95 * 0.4 = 0.98.
LINKS = {
    ("auv1", "auv2"): (6, 6, 4, {"half_duplex": 1, "link_down": 1}, 4 / 6, 0.3, 0.3, 2.68, 6.3),
    ("auv1", "auv3"): (6, 6, 2, {"collision": 1, "burst_loss": 1, "rx_dropout": 2}, 1 / 3,
                       0.4, 0.4, 5.9525, 14.4),
    ("auv2", "auv1"): (5, 5, 4, {"half_duplex": 1}, 0.8, 0.35, 0.47, 4.025, 11.0),
    ("auv2", "auv3"): (5, 5, 1, {"random_loss": 1, "collision": 1, "range": 1, "rx_dropout": 1},
                       0.2, 0.5, 0.5, 10.0, 20.0),
    ("auv3", "auv1"): (2, 2, 1, {"snr": 1}, 0.5, 0.5, 0.5, 8.65, 18.5),
    ("auv3", "auv2"): (2, 2, 2, {}, 1.0, 0.8, 0.98, 5.9575, 14.5),
}


@pytest.fixture
def s(small_trace: Path) -> dict:
    return trace.summary(small_trace)


def test_links(s: dict) -> None:
    assert [(lk["src"], lk["dst"]) for lk in s["links"]] == list(LINKS)
    for lk in s["links"]:
        sent, rx, ok, lost, pdr, lat, p95, aoi, aoi_max = LINKS[(lk["src"], lk["dst"])]
        assert lk["sent"] == sent and lk["receptions"] == rx and lk["delivered"] == ok
        assert lk["lost"] == lost
        assert lk["pdr"] == approx(pdr)
        assert lk["latency_mean_s"] == approx(lat)
        assert lk["latency_p95_s"] == approx(p95)
        assert lk["aoi_mean_s"] == approx(aoi)
        assert lk["aoi_max_s"] == approx(aoi_max)


def test_nodes(s: dict) -> None:
    # airtime 0.2 s per tx: auv1 6 tx, auv2 5, auv3 2; utilisation = airtime / 20 s.
    # Disconnected (W = 3 x 2 s = 6 s): auv3's delivered packets in or out are at 0.9, 2.0,
    # 2.1, 6.5, 14.9 (20.3 is after the end): the gap 6.5 -> 14.9 exceeds 6 s by 2.4 s.
    # auv1's and auv2's longest gaps are 5.5 s.
    nodes = {n["id"]: n for n in s["nodes"]}
    assert list(nodes) == ["auv1", "auv2", "auv3"]
    for name, tx, air, drops, disc in [("auv1", 6, 1.2, {}, 0.0), ("auv2", 5, 1.0, {}, 0.0),
                                       ("auv3", 2, 0.4, {"queue_full": 1, "tx_dropout": 2},
                                        2.4)]:
        n = nodes[name]
        assert n["tx"] == tx
        assert n["airtime_s"] == approx(air)
        assert n["utilization"] == approx(air / 20.0)
        assert n["drops"] == drops
        assert n["disconnected_s"] == approx(disc)
    # receptions at each node: auv1 7 (5 delivered), auv2 8 (6), auv3 11 (3)
    assert [(n["receptions"], n["delivered"]) for n in s["nodes"]] == [(7, 5), (8, 6), (11, 3)]


def test_totals(s: dict) -> None:
    t = s["totals"]
    assert (t["tx"], t["receptions"], t["delivered"]) == (13, 26, 14)
    assert t["lost"] == {"random_loss": 1, "burst_loss": 1, "range": 1, "snr": 1,
                         "collision": 2, "half_duplex": 2, "rx_dropout": 3, "link_down": 1}
    assert t["pdr"] == approx(14 / 26)
    assert t["drops"] == {"tx_dropout": 2, "queue_full": 1}
    assert t["channel_utilization"] == approx(2.6 / 20)
    # 14 latencies: 0.3 x7, 0.4 x2, 0.5 x3, 0.6, 1.0 -> sum 6.0; p95 at rank 12.35: 0.6 + 0.35*0.4
    assert t["latency_mean_s"] == approx(6.0 / 14)
    assert t["latency_p95_s"] == approx(0.74)
    assert t["aoi_mean_s"] == approx((2.68 + 5.9525 + 4.025 + 10 + 8.65 + 5.9575) / 6)
    assert t["aoi_max_s"] == approx(20.0)


def test_connectivity(s: dict) -> None:
    # Undirected links are up for 6 s after each delivery (and from t = 0): auv1-auv2 always;
    # auv1-auv3 (0.9, 2.0, 14.9) down [8.0, 14.9); auv2-auv3 (2.1, 6.5) down from 12.5.
    # auv3 is cut off during [12.5, 14.9): connected 17.6 / 20 = 0.88.
    # Directed: 1->2 always up; 2->1 until 15.3; 1->3 [0, 6.9) and from 14.9; 3->1 until 8.0;
    # 2->3 until 6.0; 3->2 until 12.5. Strongly connected only while someone reaches auv3 and
    # auv3 reaches someone: [0, 6.9) -> 0.345.
    c = s["connectivity"]
    assert c["window_s"] == approx(6.0) and c["k_periods"] == 3.0
    assert c["connected_share"] == approx(0.88)
    assert c["strongly_connected_share"] == approx(0.345)


def test_contract_shape(s: dict) -> None:
    assert {"links", "nodes", "totals"} <= set(s)
    for lk in s["links"]:
        assert {"src", "dst", "sent", "receptions", "delivered", "lost", "pdr",
                "latency_mean_s", "latency_p95_s", "aoi_mean_s", "aoi_max_s"} <= set(lk)
    for n in s["nodes"]:
        assert {"id", "tx", "airtime_s", "utilization", "drops"} <= set(n)
    assert {"tx", "receptions", "delivered", "lost", "pdr"} <= set(s["totals"])


def test_k_periods_changes_window(small_trace: Path) -> None:
    s = trace.summary(small_trace, k_periods=2.0)  # W = 4 s
    nodes = {n["id"]: n["disconnected_s"] for n in s["nodes"]}
    # auv3: gaps 0.9, 1.1, 0.1, 4.4, 8.4, 5.1 -> 0.4 + 4.4 + 1.1 = 5.9
    assert nodes["auv3"] == approx(5.9)
    # auv1: gaps 0.8 0.1 0.4 0.7 2.8 0.5 3.5 0.5 5.5 0.1 5.1 -> 1.5 + 1.1 = 2.6
    assert nodes["auv1"] == approx(2.6)


def test_receptions_join(small_trace: Path) -> None:
    rx = receptions(trace.read(small_trace))
    assert len(rx) == 26
    row = rx[(rx.pkt == 9) & (rx.dst == "auv2")].iloc[0]
    assert row["t_tx"] == 6.0 and row["t_gen"] == 5.5 and row["latency_s"] == approx(1.0)
    assert rx[rx.pkt == 7]["msg"].unique().tolist() == ["status"]


def test_link_graph_window(small_trace: Path) -> None:
    df = trace.read(small_trace)
    g = link_graph(df, df.attrs["header"], t0=8.0, t1=12.0)
    # receptions in [8, 12]: 1->2 (8.8 ok, 10.8 link_down), 1->3 (8.9, 10.9 rx_dropout),
    # 2->1 (9.3 ok), 2->3 (9.5 rx_dropout)
    assert dict(g.edges[("auv1", "auv2")]) == {"receptions": 2, "delivered": 1, "pdr": 0.5,
                                               "lost": {"link_down": 1}}
    assert g.edges[("auv1", "auv3")]["pdr"] == 0.0
    assert g.edges[("auv2", "auv1")]["pdr"] == 1.0
    assert not g.has_edge("auv3", "auv1")
    assert g.nodes["auv1"]["tx"] == 2 and g.nodes["auv3"]["tx"] == 0
    # auv3 heard nothing and sent nothing in the window: links that only lose do not connect
    assert graph_connectivity(g) == (False, False)
    whole = link_graph(df, df.attrs["header"])
    assert graph_connectivity(whole) == (True, True)


def test_aoi_out_of_order_delivery() -> None:
    # A stale packet (g = 1) delivered after a fresher one (g = 3) does not rejuvenate.
    r, g = np.array([2.0, 4.0, 6.0]), np.array([1.0, 3.0, 1.0])
    mean, mx = aoi_stats(r, g, 10.0)
    # 0..2: 2; 2..4 (G=1): (1+3)/2*2 = 4; 4..10 (G=3): (1+7)/2*6 = 24 -> 30 / 10
    assert mean == approx(3.0) and mx == approx(7.0)
    np.testing.assert_allclose(aoi_at(np.array([0.0, 2.0, 5.0, 7.0]), r, g), [0, 1, 2, 4])
    ts, ages = aoi_curve(r, g, 10.0)
    assert ages.max() == approx(7.0) and ts[-1] == 10.0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 50), st.floats(0, 5)), max_size=20))
def test_aoi_mean_matches_sampling(pairs: list[tuple[float, float]]) -> None:
    # deliveries (r, lag): generated at r - lag (>= 0)
    r = np.array([p[0] for p in pairs])
    g = np.clip(r - np.array([p[1] for p in pairs]), 0, None)
    order = np.argsort(r)
    mean, mx = aoi_stats(r, g, 40.0)
    t = (np.arange(400_000) + 0.5) * 40.0 / 400_000
    sampled = aoi_at(t, r[order], g[order])
    assert mean == approx(sampled.mean(), abs=1e-3)
    assert mx == approx(sampled.max(), abs=1e-3)


def test_disconnected_time() -> None:
    assert disconnected_time(np.array([]), 3.0, 10.0) == approx(7.0)
    assert disconnected_time(np.array([5.0]), 3.0, 10.0) == approx(2.0 + 2.0)
    assert disconnected_time(np.array([2.0, 4.0, 11.0]), 3.0, 10.0) == approx(3.0)


def test_connectivity_against_networkx(demo_run: Path) -> None:
    # The sweep (XOR masks, matrix closure) against networkx at many sampled times.
    df = trace.read(demo_run)
    header = df.attrs["header"]
    c = connectivity(df, header)
    w, dur = c["window_s"], header["duration"]
    rx = df[(df.ev == "rx") & (df.outcome == "delivered") & (df.t <= dur)]
    times = (np.arange(6000) + 0.5) * dur / 6000
    nodes = header["nodes"]
    last = {}  # per link: time of the newest delivery at or before each sample (0 if none)
    for a in nodes:
        for b in nodes:
            r = np.concatenate([[0.0], rx[(rx.src == a) & (rx.dst == b)]["t"].to_numpy()])
            last[(a, b)] = r[np.searchsorted(r, times, side="right") - 1]
    conn = strong = 0
    for k, t in enumerate(times):
        g = nx.DiGraph()
        g.add_nodes_from(nodes)
        g.add_edges_from(e for e, lt in last.items() if e[0] != e[1] and t - lt[k] < w)
        conn += nx.is_connected(g.to_undirected())
        strong += nx.is_strongly_connected(g)
    assert c["connected_share"] == approx(conn / times.size, abs=2e-3)
    assert c["strongly_connected_share"] == approx(strong / times.size, abs=2e-3)
    assert 0 < c["strongly_connected_share"] < 1  # the drifting auv4 makes it interesting


def test_summarize_matches_reading_whole(small_trace: Path) -> None:
    df = trace.read(small_trace)
    assert summarize(df, df.attrs["header"]) == trace.summary(small_trace)

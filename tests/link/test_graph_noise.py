"""The link graph over time, payload noise on what arrives, and Mackenzie sound speed in runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

import acomms_sim
from acomms_sim.link.graph import link_graph, links_up
from acomms_sim.scenario.build import build_world, link_losses, schedule_of
from acomms_sim.world import Streams
from tests.conftest import scenario


def test_link_graph_and_links_up_at_t():
    s = scenario(comms={"dropouts": [{"node": "auv1", "start": 5, "end": 8},
                                     {"node": "auv2", "start": 5, "mode": "rx"},
                                     {"link": ["auv3", "auv1"], "start": 0, "end": 1}],
                        "links": [{"src": "auv1", "dst": "auv3",
                                   "loss": {"kind": "bernoulli", "p": 0.5}}]})
    losses, configs = link_losses(s, Streams(1))
    g = link_graph(s.agents.ids(), losses, configs)
    assert g.number_of_edges() == 6
    assert g.edges["auv1", "auv3"]["config"][0].p == 0.5
    sched = schedule_of(s)
    assert set(links_up(g, sched, 0.5).edges) == set(g.edges) - {("auv3", "auv1")}
    # at 6 s auv1 is silent (nothing out of it) and auv2 deaf (nothing into it)
    assert set(links_up(g, sched, 6.0).edges) == {("auv3", "auv1"), ("auv2", "auv1"),
                                                  ("auv2", "auv3")}
    assert set(links_up(g, sched, 9.0).edges) == {("auv1", "auv3"), ("auv3", "auv1"),
                                                  ("auv2", "auv1"), ("auv2", "auv3")}


def test_payload_noise_has_the_configured_variance():
    # 0.01 m^2 as in the paper's Fig. 6; compact encoding quantises to 1 cm, which adds a
    # uniform rounding error of variance 0.01^2 / 12 (negligible next to 0.01).
    s = scenario(duration=2000.0, agents={"list": [
        {"id": "auv1", "start": [0, 0, -10], "vehicle": "static"},
        {"id": "auv2", "start": [3.0, 4.0, -10], "vehicle": "static", "broadcast_phase": 0.5}]},
        comms={"payload_noise_var": 0.01})
    world = build_world(s)
    got: list[tuple[float, float, float]] = []
    truth = (3.0, 4.0, -10.0)
    world.channel.receivers["auv1"] = lambda pkt, msg, rec: got.append((msg.x, msg.y, msg.z))
    world.run()
    err = np.array(got) - np.array(truth)
    assert len(err) == 2000
    var = err.var(axis=0, ddof=1)
    se = 0.01 * math.sqrt(2 / (len(err) - 1))  # SE of a sample variance of Gaussian data
    assert np.all(np.abs(var - (0.01 + 1e-4 / 12)) < 3 * se)
    assert np.all(np.abs(err.mean(axis=0)) < 3 * 0.1 / math.sqrt(len(err)))


def test_mackenzie_sound_speed_sets_the_delay():
    s = scenario(duration=1.0, agents={"count": 2, "vehicle": "static"},
                 comms={"sound_speed": {"kind": "mackenzie", "temperature_c": 10,
                                        "salinity_ppt": 35, "depth_m": 10}})
    rx = acomms_sim.run(s)._memory.rxs[0]
    assert rx.delay_s == pytest.approx(20.0 / 1489.966, rel=1e-5)  # 20 m apart, 1489.97 m/s


def test_poisson_traffic_rate():
    s = scenario(duration=5000.0, agents={"count": 2, "vehicle": "static"},
                 comms={"traffic": "poisson", "broadcast_period": 2.0})
    n = acomms_sim.run(s).metrics["comms"]["packets_sent"]
    # Poisson count: mean 2 x 2500, sd sqrt(5000)
    assert abs(n - 5000) < 3 * math.sqrt(5000)

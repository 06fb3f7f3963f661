"""Receptions lost at their admission at a listening node wait in the channel's agenda.

In the protocol model a reception that collided with one already at its receiver, arrived
while its receiver transmits, or was lost to the loss model or the schedule can never be
delivered, and a lost reception calls nobody: it needs no event of its own. Checked against
the channel with one event per reception at a listening node (``lost_in_agenda = False``),
byte for byte of trace.jsonl, and by hand on one collision.
"""

from __future__ import annotations

import acomms_sim
from acomms_sim.scenario.build import build_world
from tests.conftest import scenario
from tests.link.test_batched import run_with_sinks


def _run(s, tmp_path, name, lost_in_agenda):
    world = build_world(s)
    world.channel.lost_in_agenda = lost_in_agenda
    # a tap at every node: every node listens (else the channel batches)
    delivered = []
    for node in world.nodes:
        world.channel.taps[node] = lambda packet, record, node=node: delivered.append(
            (world.env.now, node, packet.id, record))
    counted, rxs, trace = run_with_sinks(world, s, tmp_path / f"{name}.jsonl")
    return world, counted, rxs, delivered, trace


def _line():
    # A at 0 m, R at 1500 m, B at 3000 m on a line, 1500 m/s, 0.23 s on air (23 bytes at
    # 100 B/s). A sends at 0: R hears it over [1, 1.23], B over [2, 2.23]. B sends at 0.1: R
    # hears it over [1.1, 1.33], A over [2.1, 2.33]. At R, B's packet overlaps A's, admitted
    # at 0: it is lost as it is admitted (collision), and A's is lost at its last bit. A's
    # tap and B's each get the other's packet.
    agents = {"list": [
        {"id": "A", "start": [0, 0, -10], "vehicle": "static", "broadcast_phase": 0.0},
        {"id": "R", "start": [1500, 0, -10], "vehicle": "static", "broadcast_phase": 9.0},
        {"id": "B", "start": [3000, 0, -10], "vehicle": "static", "broadcast_phase": 0.1}]}
    return scenario(duration=5.0, agents=agents,
                    comms={"header_bytes": 12, "broadcast_period": 10.0,
                           "loss": {"kind": "none"}})


def test_one_collision_by_hand(tmp_path):
    s = _line()
    world, counted, rxs, delivered, trace = _run(s, tmp_path, "agenda", True)
    world0, counted0, rxs0, delivered0, trace0 = _run(s, tmp_path, "events", False)
    assert world.channel._batched is False
    # in the order of their last bits: 1.23, 1.33, 2.23, 2.33
    assert [(r.src, r.dst, r.cause) for r in rxs] == [
        ("A", "R", "collision"), ("B", "R", "collision"), ("A", "B", None), ("B", "A", None)]
    assert [round(r.t, 9) for r in rxs] == [1.23, 1.33, 2.23, 2.33]
    # the taps get what they got before, when they got it
    assert [(round(t, 9), node) for t, node, _, _ in delivered] == [(2.23, "B"), (2.33, "A")]
    assert delivered == delivered0
    assert (rxs, trace, counted) == (rxs0, trace0, counted0)
    # one reception (B's at R) had no event of its own
    assert world0.events - world.events == 1


def test_crowded_network_the_same_as_one_event_each(tmp_path):
    # 8 static nodes broadcasting 23 bytes every 2 s at random phases: a channel nearly as
    # busy as it can carry, with half-duplex losses and collisions
    s = scenario(duration=40.0, agents={"count": 8, "vehicle": "static"},
                 formation={"radius": 600.0},
                 comms={"header_bytes": 12, "broadcast_period": 2.0,
                        "broadcast_phase": "random"})
    world, counted, rxs, delivered, trace = _run(s, tmp_path, "agenda", True)
    world0, counted0, rxs0, delivered0, trace0 = _run(s, tmp_path, "events", False)
    assert world.channel._batched is False
    lost = counted["receptions"] - counted["delivered"]
    assert set(counted["lost_by_cause"]) == {"collision", "half_duplex"}
    assert lost > 500 and counted["delivered"] > 100
    assert (rxs, trace, counted, delivered) == (rxs0, trace0, counted0, delivered0)
    # each reception without an event of its own was lost: at most every loss saves one
    assert 0 < world0.events - world.events <= lost


def test_moving_agents_with_bursty_loss_and_dropouts_the_same(tmp_path):
    s = acomms_sim.load_scenario("lossy-tracking", duration=160.0)
    world, counted, rxs, delivered, trace = _run(s, tmp_path, "agenda", True)
    world0, counted0, rxs0, delivered0, trace0 = _run(s, tmp_path, "events", False)
    assert {"burst_loss", "rx_dropout", "collision"} <= set(counted["lost_by_cause"])
    assert len(delivered) > 100
    assert (rxs, trace, counted, delivered) == (rxs0, trace0, counted0, delivered0)
    assert world0.events > world.events

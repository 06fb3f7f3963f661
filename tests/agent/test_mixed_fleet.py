"""A mixed fleet: two paper agents and a user behaviour (a plug-in named ``module:attr``) that
holds station and sends one extra position message, run end to end; the counts and the held
position are worked out by hand from the scenario. Bad behaviour names and parameters are
located errors."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

import acomms_sim
from acomms_sim.scenario import ScenarioError, load
from acomms_sim.scenario.build import build_world

AGENTS = '''\
"""A user behaviour: hold the start position, send one extra position message."""
from pydantic import BaseModel, ConfigDict, Field

from acomms_sim.agent.behaviour.base import Behaviour


class HoldStation(Behaviour):
    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        report_at_s: float | None = Field(None, ge=0)

    def run(self, ctx):
        start = ctx.mission.start_states[ctx.mission.index(ctx.id)]
        yield ctx.until(0.0)
        ctx.command_setpoint(start[:3], yaw=float(start[5]))
        if self.params.report_at_s is not None:
            yield ctx.until(self.params.report_at_s)
            p = ctx.position()
            ctx.send("position", {"x": p[0], "y": p[1], "z": p[2]})


class Chatty(Behaviour):
    def run(self, ctx):
        yield ctx.until(1.0)
        ctx.send("status", {"battery": 0.5})


class Push(Behaviour):
    """Thrusts directly: the minimum-norm thrust of a surge force of force_N."""

    class Params(BaseModel):
        force_N: float = 10.0

    def run(self, ctx):
        import numpy as np

        from acomms_sim.agent.control.autopilot import force_to_thrust
        from acomms_sim.agent.dynamics.params import VehicleParams

        yield ctx.until(0.0)
        ctx.command_thrust(np.array([self.params.force_N, 0.0, 0.0])
                           @ force_to_thrust(VehicleParams()))


NOT_A_BEHAVIOUR = 42
'''

MIXED = """\
version: 1
name: mixed
duration: 20
agents:
  list:
    - {id: auv1}
    - {id: auv2}
    - {id: buoy, behaviour: {kind: "ma_agents:HoldStation", report_at_s: 5.5}}
target: {start: [0, 0, -10]}
sensing: {nav_error_m: 0.0}
comms: {collisions: false, half_duplex: false, broadcast_phase: 0.0, header_bytes: 12}
"""


@pytest.fixture()
def agents_module(tmp_path, monkeypatch):
    site = tmp_path / "site"
    site.mkdir()
    (site / "ma_agents.py").write_text(AGENTS)
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "ma_agents", raising=False)
    importlib.invalidate_caches()
    return site


def _scenario(tmp_path: Path, text: str = MIXED) -> Path:
    p = tmp_path / "mixed.yaml"
    p.write_text(text)
    return p


def test_two_paper_agents_and_a_station_keeper(tmp_path, agents_module):
    s = load(_scenario(tmp_path)).scenario
    behaviours = build_world(s).fleet.behaviours
    assert [type(b).__name__ for b in behaviours] == ["PaperAgent", "PaperAgent", "HoldStation"]
    assert behaviours[2].params.report_at_s == 5.5
    res = acomms_sim.run(s, tmp_path / "run")
    states, trace = res.states(), res.trace()
    # the buoy starts on the 10 m circle about the target at (0, 0, -10), third of three
    # (auv1 at 90 deg, auv2 at -30 deg, buoy at 210 deg: (-8.660, -5.000)); with no navigation
    # error its autopilot sees the true state, at rest at its set-point: no error, no thrust,
    # and the vehicle is neutrally buoyant, so it stays exactly there
    b = states[states.id == "buoy"][["x", "y", "z"]].to_numpy()
    assert np.allclose(b[0], [-10 * np.sqrt(3) / 2, -5.0, -10.0])
    assert np.abs(b - b[0]).max() < 1e-9
    # broadcasts at t = 0, 1, ..., 19 s (phase 0, nothing at the end), and the buoy's extra
    # message at 5.5 s: 20 + 20 + 21 packets
    tx = trace[trace.ev == "tx"]
    assert tx.groupby("src").size().to_dict() == {"auv1": 20, "auv2": 20, "buoy": 21}
    extra = tx[(tx.src == "buoy") & ((tx.t_gen * 2) % 2 == 1)]
    assert extra.t_gen.tolist() == [5.5] and extra.t.tolist() == [5.5]  # the modem was idle
    # the buoy heard every packet of the other two (no loss, no collisions, full duplex)
    rx = trace[(trace.ev == "rx") & (trace.dst == "buoy")]
    assert len(rx) == 40 and (rx.outcome == "delivered").all()
    # the paper agents fuse the buoy's 21 messages; it keeps no estimates itself
    est = res.estimates()
    assert set(est.observer) == {"auv1", "auv2"}
    assert set(est[est.observer == "auv1"].subject) == {"auv2", "buoy"}
    # agreement is measured between the agents that plan: the two paper agents, at
    # t = 0, 1, ..., 20 s
    assert res.metrics["formation"]["agreement_fraction"] == 1.0


def test_a_behaviour_hears_every_delivered_message_with_its_delay(tmp_path, agents_module):
    world = build_world(load(_scenario(tmp_path)).scenario)
    world.run()
    inbox = world.fleet.contexts[2].inbox  # HoldStation keeps the default on_message
    assert len(inbox) == 40 and {r.src for r in inbox} == {"auv1", "auv2"}
    for r in inbox:
        # airtime (12 + 11 bytes at 100 B/s) plus the propagation over the ring's 17.3 m,
        # give or take the metre or so a paper agent strays from its slot
        assert 0.23 + 15 / 1500 < r.delay_s < 0.23 + 20 / 1500
        assert r.kind == "position" and set(r.fields) == {"x", "y", "z"}
    assert len(world.fleet.formation_log) == 21  # the paper agents' plans at 0, 1, ..., 20 s


def test_a_message_kind_the_link_does_not_know_is_a_clear_error(tmp_path, agents_module):
    text = MIXED.replace('{kind: "ma_agents:HoldStation", report_at_s: 5.5}',
                         '"ma_agents:Chatty"')
    world = build_world(load(_scenario(tmp_path, text)).scenario)
    with pytest.raises(ValueError, match="unknown message kind 'status' "
                                         r"\(expected one of: position; declare others in "
                                         r"messages:\)"):
        world.run()


@pytest.mark.parametrize(("behaviour", "path", "needle"), [
    ('{kind: "ma_agents:HoldStation", report_at: 5}', "agents.list.2.behaviour.report_at",
     "unknown key 'report_at'; did you mean 'report_at_s'?"),
    ('{kind: "ma_agents:HoldStation", report_at_s: -1}', "agents.list.2.behaviour.report_at_s",
     "greater than or equal to 0"),
    ('"ma_agents:Missing"', "agents.list.2.behaviour", "has no attribute 'Missing'"),
    ('"ma_agents:NOT_A_BEHAVIOUR"', "agents.list.2.behaviour", "is not a Behaviour subclass"),
    ("{kind: paper, radius: 3}", "agents.list.2.behaviour.radius",
     "unknown key 'radius' (expected kind only)"),
    ("papr", "agents.list.2.behaviour", "did you mean 'paper'?"),
])
def test_bad_behaviours_are_located_errors(tmp_path, agents_module, behaviour, path, needle):
    text = MIXED.replace('{kind: "ma_agents:HoldStation", report_at_s: 5.5}', behaviour)
    with pytest.raises(ScenarioError) as info:
        load(_scenario(tmp_path, text))
    lines = [str(i) for i in info.value.issues]
    assert any(":8:" in line and f": {path}" in line and needle in line for line in lines), lines


def test_thrust_commanded_directly_bypasses_the_autopilot(tmp_path, agents_module):
    # a surge force X = 10 N (the pseudo-inverse of the allocation), no autopilot: the vehicle
    # accelerates until the quadratic drag holds it, D_q u^2 = X (D_l = 0 in surge), so
    # u = sqrt(10 / 85.625) = 0.34174 m/s, along its start heading, which nothing turns
    from acomms_sim.agent.dynamics.params import VehicleParams

    p = VehicleParams()
    assert p.damping_linear[0] == 0.0 and p.damping_quadratic[0] == 85.625
    text = MIXED.replace('{kind: "ma_agents:HoldStation", report_at_s: 5.5}', '"ma_agents:Push"')
    res = acomms_sim.run(load(_scenario(tmp_path, text)).scenario)
    buoy = res.states().query("id == 'buoy' and t >= 15")
    assert np.allclose(buoy.u, np.sqrt(10.0 / 85.625), atol=1e-4)
    assert np.allclose(buoy.yaw, np.radians(30.0), atol=1e-9)  # facing the target from 210 deg
    assert np.abs(buoy.v).max() < 1e-9


def test_agents_behaviour_applies_to_every_agent(tmp_path, agents_module):
    text = MIXED.replace("  list:\n    - {id: auv1}\n    - {id: auv2}\n    - {id: buoy, "
                         'behaviour: {kind: "ma_agents:HoldStation", report_at_s: 5.5}}\n',
                         '  count: 2\n  behaviour: "ma_agents:HoldStation"\n')
    world = build_world(load(_scenario(tmp_path, text)).scenario)
    assert [type(b).__name__ for b in world.fleet.behaviours] == ["HoldStation"] * 2

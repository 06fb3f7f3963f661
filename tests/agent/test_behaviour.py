"""The behaviour interface: what an agent's process is handed, and that it is only what a real
vehicle could know (its navigated state, its pinger fixes, what its packets say)."""

from __future__ import annotations

import numpy as np
import pytest

from acomms_sim.agent.behaviour.base import Behaviour, Mission, Reception
from acomms_sim.scenario.build import build_world
from tests.conftest import scenario


class Spy(Behaviour):
    """Reads everything the context offers, once a second, and keeps it."""

    def __init__(self, params=None):
        super().__init__(params)
        self.samples = []
        self.fixes = []
        self.receptions = []

    def run(self, ctx):
        while True:
            t = yield ctx.sleep(1.0)
            self.samples.append((t, ctx.now, ctx.navigation(), ctx.position()))

    def on_target_fix(self, ctx, fix):
        self.fixes.append(fix)

    def on_message(self, ctx, reception):
        self.receptions.append(reception)


def _world_with(monkeypatch, behaviours, **sections):
    import acomms_sim.scenario.build as build

    real = build.build_behaviours

    def replaced(s, ids, paper):
        made = real(s, ids, paper)
        return [behaviours.get(a, made[k]) for k, a in enumerate(ids)]

    monkeypatch.setattr(build, "build_behaviours", replaced)
    s = scenario(duration=20.0, agents={"count": 3},
                 target={"start": [0, 0, -10], "motion": {"kind": "segments", "segments": [
                     {"duration": 20, "speed": 0.3, "heading_deg": 90.0}]}},
                 comms={"collisions": False, "half_duplex": False, "header_bytes": 12,
                        "broadcast_phase": 0.0}, **sections)
    return build_world(s)


def test_the_context_exposes_no_truth(monkeypatch):
    spy = Spy()
    world = _world_with(monkeypatch, {"auv3": spy})
    fleet = world.fleet
    # the public interface: the id, the mission plan, the inboxes and methods; nothing that
    # holds the world, the plant, the channel or the other vehicles' states
    ctx = fleet.contexts[2]
    public = {k: getattr(ctx, k) for k in dir(ctx) if not k.startswith("_")}
    assert {k for k, v in public.items() if not callable(v)} == {
        "id", "mission", "inbox", "target_fixes", "range_fixes", "now"}
    assert ctx.id == "auv3" and isinstance(ctx.mission, Mission)
    assert set(vars(ctx.mission)) == {"ids", "start_states", "target_start", "control_period_s"}
    world.run()
    rows = {(round(r[0], 6), r[1]): np.array(r[2:14]) for r in fleet.state_rows}
    assert len(spy.samples) == 20  # woken at 1, 2, ..., 20 s
    for t, now, nav, pos in spy.samples:
        truth = rows[(round(t, 6), "auv3")]  # the state recorded at that tick, before the step
        assert now == pytest.approx(t, abs=1e-9)
        err = nav[:3] - truth[:3]
        # the navigated position is off the truth by the navigation error (0.2 m per axis),
        # never exactly on it; attitude and velocities are the sensors' (the truth)
        assert 0 < np.abs(err).max() < 1.0
        assert np.array_equal(nav[3:], truth[3:])
        assert np.array_equal(pos, nav[:3])
    # pinger fixes at 0, 1, ..., 20 s: the target relative to the vehicle plus noise (0.3 m)
    assert [f.t for f in spy.fixes] == pytest.approx(list(range(21)))
    target = {round(r[0], 6): np.array(r[2:5]) for r in fleet.state_rows if r[1] == "target"}
    for f in spy.fixes:
        assert 0 < np.abs(f.position - target[round(f.t, 6)]).max() < 2.0
    # what the others' packets say: their navigated positions at the time stamp, not the truth
    assert spy.receptions and all(isinstance(r, Reception) for r in spy.receptions)
    for r in spy.receptions:
        assert r.kind == "position" and r.src in ("auv1", "auv2")
        assert r.delay_s == pytest.approx(r.t - r.t_sent)
        assert r.range_m is None  # no ranging in this scenario
        # only what a modem reports: no true distance or propagation delay
        assert not {"dist_m", "record"} & set(vars(r))


@pytest.mark.parametrize("own_points", [False, True])
def test_a_plan_steers_to_the_assignments_points(own_points):
    # the paper agent's plan: its own slot as the set-point and the others' as what it plans
    # for them, the points of the strategy's Assignment; a strategy's own Assignment class
    # places them itself (here: 1 m east of the circle's), the built-in one as
    # Assignment.points (the plan computes those compiled: the same bits)
    import dataclasses
    import warnings

    import acomms_sim
    from acomms_sim.agent.formation.base import Assignment

    class Shifted(Assignment):
        def points(self, centre, radius):
            return super().points(centre, radius) + np.array([1.0, 0.0, 0.0])

    made = []

    def strategy(known, target, radius, **_):
        angles = np.array([0.0, 2.0, 4.0])
        made.append((Shifted if own_points else Assignment)(angles, (0, 1, 2)))
        return made[-1]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (the silences after 1 s)
        world = build_world(acomms_sim.load_scenario("paper-fig6", ["duration=1"]))
    fleet = world.fleet
    agent, ctx = fleet.behaviours[1], fleet.contexts[1]
    agent.s = dataclasses.replace(agent.s, strategy=strategy, strategy_options={})
    fleet._tick_t = 0.5
    agent.plan(ctx, 0.5)
    tpos, tvel = agent.tracker.estimate(0.5)
    want = made[0].points(tpos, agent.s.radius)
    plain = Assignment(np.array([0.0, 2.0, 4.0])).points(tpos, agent.s.radius)
    assert np.array_equal(want, plain + [1.0, 0.0, 0.0] if own_points else plain)
    assert np.array_equal(fleet.planner.slot[1], want[1])  # its own, as its set-point
    assert np.array_equal(agent.plan_slot, want[[0, 2]])  # what it plans for auv1 and auv3
    assert (agent.plan_vel == tvel).all() and (agent.plan_face == tpos).all()
    assert (agent.plan_t_rows == 0.5).all() and agent.plan_t == 0.5
    # by hand: auv1's slot at angle 0 is the radius east of the target's estimate
    assert want[0].tolist() == [tpos[0] + agent.s.radius + own_points, tpos[1], tpos[2]]

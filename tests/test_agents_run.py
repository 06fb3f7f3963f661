"""Agents closing the loop over the link layer: formation, estimation and loss of formation,
against expectations worked out from the scenario (speeds, windows, geometry)."""

from __future__ import annotations

import numpy as np
import pytest

import acomms_sim
from tests.conftest import scenario


def tracking(duration, speed, *, comms=None, segments=None, **sections):
    segs = segments or [{"duration": duration, "speed": speed, "heading_deg": 90.0}]
    base_comms = {"broadcast_phase": "random", "header_bytes": 12}
    return scenario(duration=duration, agents={"count": 3},
                    target={"start": [0, 0, -10], "motion": {"kind": "segments",
                                                             "segments": segs}},
                    comms={**base_comms, **(comms or {})}, **sections)


PERFECT = {"collisions": False, "half_duplex": False}


def test_perfect_comms_holds_the_circle():
    res = acomms_sim.run(tracking(120.0, 0.3, comms=PERFECT))
    f = res.metrics["formation"]
    assert f["radial_error_mean_m"] < 0.5
    assert f["agreement_fraction"] == 1.0
    assert f["collisions"] == 0 and f["lost"] is False
    # three agents on a 10 m circle, evenly spread: about 17.3 m apart
    assert f["min_separation_m"] > 15.0
    assert res.metrics["comms"]["pdr"] == 1.0


@pytest.mark.parametrize("model", ["constant_velocity", "closed_loop"])
def test_covariance_grows_while_silent_and_shrinks_at_the_next_packet(model):
    # auv2 silent over [30, 60): the others' variance of it grows from its last delivered
    # packet until the first one after 60 s, then drops. At constant velocity it grows at
    # every sample (P = F P F' + Q with F = [[1, T], [0, 1]] only adds); the closed loop
    # contracts errors toward the planned slot (its poles all have negative real parts), so
    # there the variance grows to a steady level F P F' + Q = P and stays near it
    res = acomms_sim.run(tracking(80.0, 0.3, comms={
        **PERFECT, "dropouts": [{"node": "auv2", "start": 30, "end": 60}]},
        estimation={"motion_model": model}))
    est = res.estimates()
    trace = res.trace()
    for observer in ("auv1", "auv3"):
        e = est[(est.observer == observer) & (est.subject == "auv2")].sort_values("t")
        rx = trace[(trace.ev == "rx") & (trace.src == "auv2") & (trace.dst == observer)
                   & (trace.outcome == "delivered")]
        last_before = rx[rx.t < 30].t.max()
        first_after = rx[rx.t >= 60].t.min()
        silent = e[(e.t > last_before) & (e.t < first_after)]
        assert len(silent) > 250  # 10 Hz over ~30 s
        var = silent.var_x.to_numpy()
        if model == "constant_velocity":
            assert np.all(np.diff(var) > 0)
        else:
            assert np.all(np.diff(var[:50]) > 0)  # the first 5 s
            assert var[50:].min() > 0.5 * var.max() > 5 * var[0]
        after = e[e.t >= first_after].var_x.iloc[0]
        assert after < silent.var_x.iloc[-1]


def test_target_faster_than_the_vehicles_loses_the_formation():
    # acomms-sim vehicle info: the top surge speed is about 1.1 m/s; a 3 m/s target outruns it
    res = acomms_sim.run(tracking(150.0, 3.0, comms=PERFECT))
    assert res.metrics["formation"]["lost"] is True
    assert res.metrics["formation"]["lost_time_s"] > 30.0


def test_paper_dropout_pattern_keeps_the_formation():
    # Fig. 5: one agent silent from 50 s, a second from 200 s; the target cruises at 0.5 m/s
    # and turns, well inside what the vehicles can follow
    segments = [{"duration": 150, "speed": 0.5, "heading_deg": 0.0},
                {"duration": 100, "speed": 0.5, "turn_rate_deg_s": 0.9},
                {"duration": 150, "speed": 0.5, "turn_rate_deg_s": -0.6}]
    res = acomms_sim.run(tracking(400.0, 0.5, segments=segments, comms={
        "dropouts": [{"node": "auv2", "start": 50}, {"node": "auv3", "start": 200}]}))
    f = res.metrics["formation"]
    assert f["lost"] is False
    assert f["collisions"] == 0
    # one broadcast a second: auv2's 350 from 50 s and auv3's 200 from 200 s never go on air
    assert res.metrics["comms"]["drops_by_cause"] == {"tx_dropout": 350 + 200}
    states = res.states()
    assert set(states.id.unique()) == {"auv1", "auv2", "auv3", "target"}


def test_closed_loop_model_predicts_a_silent_agent_far_better():
    # auv2 silent from 20 s while the target cruises at 0.3 m/s: a constant-velocity EKF
    # extrapolates auv2's last velocity; the closed-loop model steers the estimate to the slot
    # the observer's own formation plans for auv2, where auv2 really goes
    def silent_rmse(model):
        res = acomms_sim.run(tracking(120.0, 0.3, comms={
            **PERFECT, "dropouts": [{"node": "auv2", "start": 20}]},
            estimation={"motion_model": model}))
        e = res.estimates()
        e = e[(e.subject == "auv2") & (e.t > 60)]
        return float(np.sqrt(np.mean(e.err_m**2))), float(e.nees.mean())

    cv, _ = silent_rmse("constant_velocity")
    cl, cl_nees = silent_rmse("closed_loop")
    assert cl < 1.0 and cl < 0.2 * cv
    assert 1.0 < cl_nees < 10.0  # 3 for a perfectly consistent 3-D error


def test_a_strategy_sees_only_what_its_agent_knows(monkeypatch):
    # wrap the strategy: every call's positions must be the caller's navigated position and its
    # EKF estimates of the others, and the target its own track, never the true states
    import dataclasses

    from acomms_sim.agent.formation import paper_score
    from acomms_sim.scenario.build import build_world

    s = tracking(10.0, 0.3, comms=PERFECT)
    world = build_world(s)
    f = world.fleet
    checked = []

    def spy(positions, target, radius, **kw):
        k = len(checked) % 3  # agents call in agent order at each formation update
        me = f.ids[k]
        pos = np.asarray(positions)
        assert np.allclose(pos[k], f.nav_position(me))
        for j, other in enumerate(f.ids):
            if other != me:
                assert np.allclose(pos[j], f.behaviours[k].bank.estimate(other)[0])
        truth = np.array([f.position_of(a) for a in f.ids])
        tgt_truth = f.target.state(world.env.now)[0]
        checked.append((np.abs(pos - truth).max(), np.abs(np.asarray(target) - tgt_truth).max()))
        return paper_score(positions, target, radius, **kw)

    for agent in f.behaviours:
        monkeypatch.setattr(agent, "s", dataclasses.replace(agent.s, strategy=spy))
    world.run()
    assert len(checked) == 3 * 11  # three agents, formation at 0, 1, ..., 10 s
    # after the first update the inputs differ from the truth (navigation and pinger noise)
    assert all(dp > 1e-3 and dt > 1e-3 for dp, dt in checked[3:])

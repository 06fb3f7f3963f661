"""Range measurements in the EKF bank (``EstimatorBank.update_range``, ``estimation.use_ranges``):
the Jacobian against finite differences, one update worked by hand, and the ranges a run feeds
it against the geometry."""

from __future__ import annotations

import numpy as np
import pytest

import acomms_sim
from acomms_sim.agent.estimation.bank import EstimatorBank, range_H, range_h
from acomms_sim.agent.estimation.base import ConstantVelocity
from acomms_sim.agent.estimation.closed_loop import delayed_position_H12, delayed_position_h12
from acomms_sim.agent.estimation.motion import delayed_position_H, delayed_position_h
from acomms_sim.scenario.build import build_world


@pytest.mark.parametrize("model", ["constant_velocity", "closed_loop"])
def test_the_range_jacobian_matches_finite_differences(model):
    rng = np.random.default_rng(4)
    own = np.array([1.0, -2.0, -10.0])
    delay = 0.3
    if model == "constant_velocity":
        x = np.array([8.0, 5.0, -11.0, 0.4, -0.3, 0.1])

        def pos(x):
            return delayed_position_h(x, delay)

        H = range_H(pos(x), delayed_position_H(delay), own)
    else:
        x = np.concatenate([[8.0, 5.0, -11.0], rng.normal(0, 0.1, 2), [0.7],
                            [0.9, -0.2, 0.05], rng.normal(0, 0.05, 3)])

        def pos(x):
            return delayed_position_h12(x, delay)

        H = range_H(pos(x), delayed_position_H12(x, delay), own)
    eps = 1e-6
    numeric = np.array([(range_h(pos(x + eps * e), own) - range_h(pos(x - eps * e), own))
                        / (2 * eps) for e in np.eye(len(x))])
    assert H.shape == (1, len(x))
    assert np.allclose(H[0], numeric, atol=1e-8)
    assert np.linalg.norm(H[0, :3]) == pytest.approx(1.0)  # a unit line of sight


@pytest.mark.parametrize("model", ["constant_velocity", "closed_loop", "plugin"])
def test_one_update_by_hand_on_a_line(model):
    # the subject believed at x = 10 (variance 0.25), the owner at the origin: the line of
    # sight is x, so the update is the scalar Kalman filter on x with H = 1:
    # K = 0.25 / (0.25 + R) = 0.5 for R = 0.25; x = 10 + 0.5 (11 - 10) = 10.5;
    # P = (1 - K)^2 0.25 + K^2 R = 0.125 (Joseph form), y and z untouched; the same through a
    # plug-in motion model (its delayed_position gives h and H)
    start = np.array([10.0, 0.0, -10.0])
    state = np.zeros(12)
    state[:3] = start
    if model == "plugin":  # the contract's constant-velocity model (variance 0.25 too)
        model = ConstantVelocity()
    bank = EstimatorBank("auv1", ["auv2"], {"auv2": start}, motion_model=model,
                         initial_pos_var=0.25, initial_vel_var=0.04,
                         initial_states={"auv2": state})
    x0, P0 = bank.state("auv2")
    assert bank.update_range("auv2", 11.0, 0.0, 0.0, np.array([0.0, 0.0, -10.0]), 0.25)
    x, P = bank.state("auv2")
    assert x[0] == pytest.approx(10.5)
    assert P[0, 0] == pytest.approx(0.125)
    assert np.allclose(x[1:], x0[1:]) and np.allclose(P[1:, 1:], P0[1:, 1:])
    # the bank's arrays and the filter agree (the filter's x and P are views of them)
    assert np.allclose(bank.X[0, :, 0], x) and np.allclose(bank.P[0], P)
    # an estimate on top of the owner gives no line of sight: the range is not used
    assert not bank.update_range("auv2", 1.0, 0.0, 0.0, x[:3], 0.25)


TDMA = ["comms.mac={kind: tdma, slot_s: 0.5}", "comms.broadcast_period=1.5",
        "comms.ranging.two_way={period_s: 3, turnaround_s: 0.1, phase: 0.0}"]


def _run(sets, duration=40.0):
    s = acomms_sim.load_scenario("paper-fig4", [f"duration={duration}", *sets])
    world = build_world(s)
    rxs, txs = [], []
    world.hooks.on_rx.append(rxs.append)
    world.hooks.on_tx.append(txs.append)
    world.run()
    return world, rxs, txs


def test_one_way_ranges_of_moving_agents_are_the_distance_at_transmit_time():
    # perfect clocks: c (t_arrival - t_tx) = c (d / c) = d, the channel's dist_m
    _, rxs, _ = _run(["comms.clocks={offset_s_std: 0, drift_ppm_std: 0}"])
    ranged = [r for r in rxs if r.range_m is not None]
    assert len(ranged) > 50
    assert all(r.range_m == pytest.approx(r.dist_m, abs=1e-9) for r in ranged)


def test_two_way_ranges_of_moving_agents_are_the_mean_of_both_legs():
    # range = (d1 + d2) / 2: d1 the ping's distance when it left, d2 the reply's
    # TDMA slots of 0.5 s: a ping, its 0.1 s turnaround and the reply fit the pinger's slot
    _, rxs, txs = _run(TDMA)
    kind = {t.pkt: t.msg for t in txs}
    replies = [r for r in rxs if r.range_m is not None]
    assert replies and all(kind[r.pkt] == "ping_reply" for r in replies)
    legs = {(r.pkt, r.dst): r.dist_m for r in rxs}
    by_pkt = {t.pkt: t for t in txs}
    # a reply answers the last ping its replier received from the pinger
    pings = sorted((r.t, r.pkt, r.src, r.dst) for r in rxs
                   if kind[r.pkt] == "ping" and r.outcome == "delivered")
    for r in replies:
        t_reply = by_pkt[r.pkt].t
        ping = max(p for p in pings if p[2] == r.dst and p[3] == r.src and p[0] < t_reply)
        d1 = legs[(ping[1], r.src)]
        assert r.range_m == pytest.approx((d1 + r.dist_m) / 2, abs=1e-9)


def test_use_ranges_reaches_the_paper_agents_bank():
    # every range an agent's modem measures reaches its behaviour (on_range) and, with
    # use_ranges, its EKF bank, with R = nav_error^2 + (c 1e-4)^2 / 2 (two way); the pings
    # go by a fixed TDMA schedule, so both runs measure as many ranges
    noisy = ["comms.payload_noise_var=25", *TDMA, "comms.ranging.travel_time_std_s=0.0001"]
    calls = []
    s = acomms_sim.load_scenario("paper-fig4", ["duration=30", *noisy,
                                                "estimation.use_ranges=true"])
    world = build_world(s)
    agent = world.fleet.behaviours[0]
    bank = agent.bank
    real = bank.update_range

    def spy(*args, **kw):
        calls.append(args)
        return real(*args, **kw)

    bank.update_range = spy
    world.run()
    assert calls and all(c[0] in ("auv2", "auv3") for c in calls)
    assert all(c[5] == pytest.approx(0.2**2 + (1500 * 1e-4) ** 2 / 2) for c in calls)
    # without use_ranges the ranges still reach the behaviour, and the bank is left alone
    s = s.model_copy(update={"estimation": s.estimation.model_copy(
        update={"use_ranges": False})})
    world = build_world(s)
    agent = world.fleet.behaviours[0]
    fixes, fused = [], []
    seen = agent.on_range
    agent.on_range = lambda ctx, fix: (fixes.append(fix), seen(ctx, fix))
    agent.bank.update_range = lambda *a, **k: fused.append(a)
    world.run()
    assert len(fixes) == len(calls) and all(f.two_way for f in fixes) and not fused

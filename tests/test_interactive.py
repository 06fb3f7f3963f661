"""Interactive steering without a display: key events drive the target, frames advance in
(accelerated) real time, the window's drawing runs on the Agg backend."""

from __future__ import annotations

import math

import matplotlib
import numpy as np
import pytest

import acomms_sim
from acomms_sim.interactive import InteractiveSession, SteeredTarget
from acomms_sim.scenario.build import build_world

matplotlib.use("Agg")


def test_steered_target_follows_its_commands():
    # 10 s north at 1 m/s, then east at 2 m/s: (0, 10) at 10 s, (10, 10) at 15 s
    tgt = SteeredTarget((0.0, 0.0, -10.0), speed=1.0, heading_deg=0.0)
    tgt.command(10.0, speed=2.0, heading_deg=90.0)
    assert tgt.state(10.0)[0] == pytest.approx([0, 10, -10])
    assert tgt.state(15.0)[0] == pytest.approx([10, 10, -10])
    assert tgt.state(5.0)[0] == pytest.approx([0, 5, -10])  # the past keeps its leg
    tgt.command(16.0, speed=99.0)
    assert tgt.speed == 14.0  # a shark's burst is the limit


def test_key_events_steer_and_frames_advance():
    s = acomms_sim.load_scenario("paper-fig4", ["duration=20"])
    session = InteractiveSession(s, speedup=200.0, frame_s=0.05)  # 10 simulated s per frame
    world = build_world(s, **session.build_options)
    session.attach(world)
    session.setup_figure()
    # the first segment: 0.5 m/s north; two "up" and six "right" make 0.7 m/s east
    for key in ["up", "up"] + ["right"] * 6:
        assert session.on_key(key)
    assert not session.on_key("x")
    assert session.target.speed == pytest.approx(0.7)
    assert session.target.heading_deg == pytest.approx(90.0)
    assert session.step()
    session.draw()
    assert session.env.now == pytest.approx(10.0)
    p, v = session.target.state(session.env.now)
    assert p == pytest.approx([7.0, 0.0, -10.0]) and v == pytest.approx([0.7, 0.0, 0.0],
                                                                          abs=1e-12)
    # the fleet tracks the steered target, not the scenario's path
    assert world.fleet.target is session.target
    assert not session.step()  # 20 s reached
    session.on_key(" ")
    assert session.target.speed == 0.0
    session.on_key("q")
    assert session.closed


def test_interactive_run_writes_outputs(tmp_path, monkeypatch):
    # the driver without a window: replace the GUI loop by stepping to the end
    s = acomms_sim.load_scenario("paper-fig4", ["duration=8"])
    session = InteractiveSession(s, speedup=400.0, frame_s=0.02)

    def headless(world):
        session.attach(world)
        session.on_key("left")
        while session.step():
            pass
        world.drain()
        from acomms_sim.world import RunStats
        return RunStats(0.1, world.duration, 0, False)

    res = acomms_sim.run(s, tmp_path / "live", build_options=session.build_options,
                         driver=headless)
    st = res.states()
    tgt = st[st.id == "target"].sort_values("t")
    # heading 0 - 15 = 345 degrees at 0.5 m/s from t = 0
    h = math.radians(345.0)
    assert tgt[["x", "y"]].iloc[-1].to_numpy() == pytest.approx(
        [8.0 * 0.5 * math.sin(h), 8.0 * 0.5 * math.cos(h)], abs=0.06)
    assert (tmp_path / "live" / "trace.jsonl").is_file()
    assert res.metrics["interrupted"] is False
    assert np.isfinite(res.metrics["formation"]["min_target_distance_m"])


def test_cli_interactive_without_display_is_a_clear_error(monkeypatch):
    from typer.testing import CliRunner

    from acomms_sim.cli.app import _register, app

    _register()
    monkeypatch.delenv("DISPLAY", raising=False)
    res = CliRunner().invoke(app, ["run", "paper-fig4", "--interactive", "-o", "/tmp/x-none"])
    assert res.exit_code == 2 and "needs a display" in res.output


def test_the_steering_replays_from_the_resolved_scenario(tmp_path):
    # steer, then run the steered scenario non-interactively: the target follows the same path
    s = acomms_sim.load_scenario("paper-fig4", ["duration=30"])
    session = InteractiveSession(s, speedup=400.0, frame_s=0.025)
    world = build_world(s, **session.build_options)
    session.attach(world)
    keys = iter(["up", "right", "right", "down", "left"])
    while session.step():
        key = next(keys, None)
        if key:
            session.on_key(key)
    replay = session.steered_scenario(s)
    assert replay.target.motion.kind == "segments"
    assert sum(g.duration for g in replay.target.motion.segments) == pytest.approx(30.0)
    from acomms_sim.scenario.build import target_path
    from acomms_sim.world import Streams

    path = target_path(replay, Streams(1))
    for t in (0.0, 7.3, 12.0, 29.9):
        assert path.state(t)[0] == pytest.approx(session.target.state(t)[0], abs=1e-9)

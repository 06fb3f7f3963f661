"""metrics.runtime.events counts what the simulation scheduled, not how the run loop chunked
wall time: the same scenario and seed give the same count however it is chunked."""

from __future__ import annotations

import math

import pytest

from acomms_sim.scenario import load_scenario
from acomms_sim.scenario.build import build_world


def _reference_events(s) -> int:
    """The count from one uninterrupted SimPy run: start, run to the end, drain. The only
    events not the model's are run(until=...)'s stop event, scheduled twice (once to stop,
    once more to resume), and reading the counter takes one id, as World.events' read does."""
    world = build_world(s)
    world.start()
    world.env.run(until=s.duration)
    world.env.run()
    return world.env.events_scheduled - 2


@pytest.mark.parametrize("name, overrides", [
    ("aloha-ring", ["duration=30"]),
    ("paper-fig4", ["duration=12", "estimation.motion_model=constant_velocity"]),
])
def test_events_do_not_depend_on_chunking(name, overrides):
    s = load_scenario(name, overrides=overrides)
    expected = _reference_events(s)
    counts = []
    for chunk_s in (1.0, 0.37, 0.05):
        world = build_world(s)
        stats = world.run(chunk_s=chunk_s, chunk_wall_s=math.inf)
        assert world.clock_events > 1  # the loop really ran in several chunks
        counts.append(stats.events)
    assert counts == [expected] * 3


def test_the_clock_advances_without_an_event_only_when_none_comes_first():
    # advance_clock(d) moves now on by d (as a processed timeout of d would) when nothing is
    # scheduled at or before now + d, counting the event it stands for; else it does nothing
    from acomms_sim.world import CountingEnvironment, CountingRealtimeEnvironment

    env = CountingEnvironment()
    before = env.events_scheduled
    assert env.advance_clock(0.05) and env.now == 0.05
    env.timeout(0.1)  # at 0.15
    assert not env.advance_clock(0.1)  # an event at exactly that time: the event's way
    assert env.now == 0.05
    assert env.advance_clock(0.05) and env.now == 0.1
    assert not env.advance_clock(0.06) and env.now == 0.1  # the event comes first
    # two clock steps and the timeout, each one event, and one more id for the first read
    assert env.events_scheduled == before + 1 + 2 + 1
    assert not CountingRealtimeEnvironment().advance_clock(0.05)


@pytest.mark.filterwarnings("ignore::acomms_sim.scenario.ScenarioWarning")
def test_a_run_is_the_same_with_every_tick_an_event(monkeypatch, tmp_path):
    # the fleet's ticks that nothing comes before advance the clock without an event: the
    # same trace, byte for byte, and the same event count as with every tick an event
    import acomms_sim
    from acomms_sim.world import CountingEnvironment

    s = load_scenario("paper-fig5", overrides=["duration=30"])
    fast = acomms_sim.run(s, tmp_path / "fast", plots=False)
    skipped = []
    advance = CountingEnvironment.advance_clock

    def counted(self, delay):  # type: ignore[no-untyped-def]
        skipped.append(advance(self, delay))
        return skipped[-1]

    monkeypatch.setattr(CountingEnvironment, "advance_clock", counted)
    acomms_sim.run(s, tmp_path / "counted", plots=False)
    monkeypatch.setattr(CountingEnvironment, "advance_clock", lambda self, delay: False)
    slow = acomms_sim.run(s, tmp_path / "slow", plots=False)
    # asked after each of the 601 ticks (0 to 30 s at 20 Hz); for more than half of them
    # nothing came before the next
    assert len(skipped) == 601 and 300 < sum(skipped) < 601
    assert ((tmp_path / "fast" / "trace.jsonl").read_bytes()
            == (tmp_path / "slow" / "trace.jsonl").read_bytes())
    assert fast.metrics["runtime"]["events"] == slow.metrics["runtime"]["events"]
    assert fast.states().equals(slow.states()) and fast.estimates().equals(slow.estimates())

"""World.run moves the objects alive at its start out of the cyclic collector's reach
(``gc.freeze``) for the run, and gives them back at its end."""

from __future__ import annotations

import gc

from acomms_sim.scenario import load_scenario
from acomms_sim.scenario.build import build_world


def test_a_run_gives_back_the_objects_it_froze():
    s = load_scenario("aloha-ring", ["duration=2"])
    assert gc.get_freeze_count() == 0
    seen: list[int] = []
    world = build_world(s)

    def tick() -> None:
        # counted once: get_freeze_count walks every frozen object, and a slow ticker makes
        # the run's chunks shorter (more ticks): in a long test session, a near-hang
        if not seen:
            seen.append(gc.get_freeze_count())

    world.tickers.append(tick)
    world.run()
    assert seen and min(seen) > 0  # frozen while it ran
    assert gc.get_freeze_count() == 0  # and given back


def test_a_callers_own_freeze_is_left_alone():
    gc.freeze()  # say, before forking workers
    try:
        build_world(load_scenario("aloha-ring", ["duration=2"])).run()
        assert gc.get_freeze_count() > 0  # not unfrozen by the run
    finally:
        gc.unfreeze()

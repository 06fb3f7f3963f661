"""The recorder's batched estimates (``Behaviour.batch_estimates``, ``PaperEstimates``): what it
reads at an output period is, bit for bit, what each agent's ``estimates`` gives, with either
estimator; and a run recorded through it keeps the same estimates.parquet rows as one recorded
agent by agent. ``_consecutive_views`` is checked on hand-built views."""

from __future__ import annotations

import numpy as np
import pytest

import acomms_sim
from acomms_sim.agent.behaviour.paper import PaperAgent, PaperEstimates, _consecutive_views
from acomms_sim.scenario.build import build_world

pytestmark = pytest.mark.filterwarnings("ignore::acomms_sim.scenario.ScenarioWarning")


def _world(model: str, duration: float = 12.0):  # type: ignore[no-untyped-def]
    s = acomms_sim.load_scenario("paper-fig5", overrides=[
        f"estimation.motion_model={model}", f"duration={duration}"])
    return build_world(s)


@pytest.mark.parametrize("model", ["closed_loop", "constant_velocity"])
def test_batch_is_each_agents_estimates(model: str) -> None:
    w = _world(model)
    w.run()
    batch = w.fleet._estimate_batch
    assert isinstance(batch, PaperEstimates)
    # every bank a view of one pair of arrays (closed loop: the prediction's), read in one go
    X, P = batch._shared
    assert all(np.shares_memory(b.bank.X, X) and np.shares_memory(b.bank.P, P)
               for b in w.fleet.behaviours)
    t = 12.0
    positions, cov6 = batch(t)
    one_by_one = [b.estimates(t) for b in w.fleet.behaviours]
    assert batch.subjects == [e[0] for e in one_by_one] == [
        ["auv2", "auv3"], ["auv1", "auv3"], ["auv1", "auv2"]]
    np.testing.assert_array_equal(positions, np.concatenate([e[1] for e in one_by_one]))
    np.testing.assert_array_equal(cov6, np.concatenate([e[2] for e in one_by_one]))
    # the gathered columns are the covariance's xx yy zz xy xz yz
    P = w.fleet.behaviours[0].bank.P[0]
    np.testing.assert_array_equal(cov6[0], [P[0, 0], P[1, 1], P[2, 2], P[0, 1], P[0, 2],
                                            P[1, 2]])


@pytest.mark.parametrize("model", ["closed_loop", "constant_velocity"])
def test_recorded_the_same_without_the_batch(model: str,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    s = acomms_sim.load_scenario("paper-fig5", overrides=[
        f"estimation.motion_model={model}", "duration=20"])
    batched = acomms_sim.run(s).estimates()
    monkeypatch.setattr(PaperAgent, "batch_estimates", classmethod(lambda cls, agents: None))
    single = acomms_sim.run(s).estimates()
    assert len(batched) == 20 * 10 * 6 + 6  # 10 Hz from 0 to 20 s, 3 observers x 2 subjects
    assert batched.equals(single)


def test_consecutive_views() -> None:
    X, P = np.zeros((5, 12, 1)), np.zeros((5, 12, 12))
    assert _consecutive_views([X[0:2], X[2:5]], [P[0:2], P[2:5]]) == (X, P)
    assert _consecutive_views([X[0:0], X[0:5]], [P[0:0], P[0:5]]) == (X, P)  # an empty bank
    assert _consecutive_views([X[0:2], X[3:5]], [P[0:2], P[3:5]]) is None  # a gap
    assert _consecutive_views([X[2:5], X[0:2]], [P[2:5], P[0:2]]) is None  # out of order
    assert _consecutive_views([X[0:2], X[2:4]], [P[0:2], P[2:4]]) is None  # not all of it
    assert _consecutive_views([X[0:2], np.zeros((3, 12, 1))], [P[0:2], P[2:5]]) is None
    assert _consecutive_views([X[::2]], [P[::2]]) is None  # strided

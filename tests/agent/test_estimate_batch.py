"""The recorder's batched estimates (``Behaviour.batch_estimates``, ``PaperEstimates``): what it
reads at an output period is, bit for bit, what each agent's ``estimates`` gives, with either
estimator; and a run recorded through it keeps the same estimates.parquet rows as one recorded
agent by agent. ``_consecutive_views`` is checked on hand-built views."""

from __future__ import annotations

import numpy as np
import pandas as pd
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
    # stacked: the same two, gathered in one call with the subjects' true positions (auv2
    # and auv3 are agents 1 and 2: rows 1 and 2 of the states)
    x = w.fleet.plant.x
    rows = w.fleet._batch_rows
    assert rows.tolist() == [1, 2, 0, 2, 0, 1]
    p2, c2, truths = batch.stacked(t, x, rows)
    np.testing.assert_array_equal(p2, positions)
    np.testing.assert_array_equal(c2, cov6)
    np.testing.assert_array_equal(truths, x[[1, 2, 0, 2, 0, 1], :3])


@pytest.mark.parametrize("model", ["closed_loop", "constant_velocity"])
def test_recorded_the_same_without_the_batch(model: str,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    s = acomms_sim.load_scenario("paper-fig5", overrides=[
        f"estimation.motion_model={model}", "duration=20"])
    from acomms_sim.trace.tables import TableSink

    calls = {"sample": 0, "sample_parts": 0}

    def counting(name: str):  # type: ignore[no-untyped-def]
        method = getattr(TableSink, name)

        def counted(self, *a):  # type: ignore[no-untyped-def]
            calls[name] += 1
            return method(self, *a)
        return counted

    for name in calls:
        monkeypatch.setattr(TableSink, name, counting(name))
    batched = acomms_sim.run(s).estimates()
    # batched: the recorder hands the table sink each sample's parts, without a Sample
    assert calls == {"sample": 0, "sample_parts": 201}
    monkeypatch.setattr(PaperAgent, "batch_estimates", classmethod(lambda cls, agents: None))
    single = acomms_sim.run(s).estimates()
    assert calls == {"sample": 201, "sample_parts": 402}  # (sample calls sample_parts)
    assert len(batched) == 20 * 10 * 6 + 6  # 10 Hz from 0 to 20 s, 3 observers x 2 subjects
    assert batched.equals(single)


def test_level_banks_alike_are_predicted_in_one_call(monkeypatch: pytest.MonkeyPatch) -> None:
    # alike: constant velocity, the same step and noise; level: at the same step. A run
    # records through both paths (level after a record, not after one agent's plan), and
    # test_recorded_the_same_without_the_batch has its rows equal either way
    from acomms_sim.agent.estimation.bank import EstimatorBank

    def bank(q: float = 0.05, model: str = "constant_velocity") -> EstimatorBank:
        return EstimatorBank("a", ["b"], {"b": (0.0, 0.0, 0.0)}, process_noise=q,
                             motion_model=model)

    assert EstimatorBank.alike([bank(), bank()])
    assert not EstimatorBank.alike([bank(), bank(q=0.1)])
    assert not EstimatorBank.alike([bank(), bank(model="closed_loop")])
    one, two = bank(), bank()
    assert EstimatorBank.level([one, two])
    one.predict_to(0.5)  # 10 steps of 0.05 s
    assert one._steps == 10 and not EstimatorBank.level([one, two])
    seen: list[bool] = []
    level = EstimatorBank.level

    def counted(banks):  # type: ignore[no-untyped-def]
        seen.append(level(banks))
        return seen[-1]

    monkeypatch.setattr(EstimatorBank, "level", staticmethod(counted))
    # the paper agents plan at whole seconds, at a record's tick and before it: every record
    # finds the banks level (51 a run, 0 to 5 s at 10 Hz)
    worlds = [_world("constant_velocity", duration=5.0) for _ in range(2)]
    for w in worlds:
        w.run()
    assert worlds[0].fleet._estimate_batch._alike
    assert len(seen) == 2 * 51 and all(seen)
    # one bank ahead of the others: the walk, with the same bits as agent by agent
    for w in worlds:
        w.fleet.behaviours[1].bank.predict_to(5.3)
    positions, cov6 = worlds[0].fleet._estimate_batch(5.5)
    assert seen[-1] is False
    alone = [b.estimates(5.5) for b in worlds[1].fleet.behaviours]
    assert np.array_equal(positions, np.concatenate([e[1] for e in alone]))
    assert np.array_equal(cov6, np.concatenate([e[2] for e in alone]))
    # level again: one call, the same bits
    positions, cov6 = worlds[0].fleet._estimate_batch(6.0)
    assert seen[-1] is True
    alone = [b.estimates(6.0) for b in worlds[1].fleet.behaviours]
    assert np.array_equal(positions, np.concatenate([e[1] for e in alone]))
    assert np.array_equal(cov6, np.concatenate([e[2] for e in alone]))


def test_consecutive_views() -> None:
    X, P = np.zeros((5, 12, 1)), np.zeros((5, 12, 12))
    assert _consecutive_views([X[0:2], X[2:5]], [P[0:2], P[2:5]]) == (X, P)
    assert _consecutive_views([X[0:0], X[0:5]], [P[0:0], P[0:5]]) == (X, P)  # an empty bank
    assert _consecutive_views([X[0:2], X[3:5]], [P[0:2], P[3:5]]) is None  # a gap
    assert _consecutive_views([X[2:5], X[0:2]], [P[2:5], P[0:2]]) is None  # out of order
    assert _consecutive_views([X[0:2], X[2:4]], [P[0:2], P[2:4]]) is None  # not all of it
    assert _consecutive_views([X[0:2], np.zeros((3, 12, 1))], [P[0:2], P[2:5]]) is None
    assert _consecutive_views([X[::2]], [P[::2]]) is None  # strided


def test_a_memory_sink_gets_the_estimates_observer_by_observer(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # the memory sink takes the stacked block and splits it when read: the blocks one
    # recorded agent by agent gives
    w = _world("closed_loop", duration=3.0)
    w.run()
    sink = w.fleet.recorder.sink
    assert sink.takes_stacked and len(sink._unsplit) == 31
    batched = w.fleet.estimate_blocks
    assert not sink._unsplit and w.fleet.estimate_blocks is batched  # split once
    monkeypatch.setattr(PaperAgent, "batch_estimates", classmethod(lambda cls, agents: None))
    w2 = _world("closed_loop", duration=3.0)
    w2.run()
    single = w2.fleet.estimate_blocks
    assert len(batched) == len(single) == 31 * 3  # 10 Hz from 0 to 3 s, three observers
    for a, b in zip(batched, single, strict=True):
        assert a[:3] == b[:3]  # t, observer, subjects
        for x, y in zip(a[3:], b[3:], strict=True):
            np.testing.assert_array_equal(x, y)


def test_a_sink_that_does_not_take_stacked_gets_blocks() -> None:
    # the recorder splits the stacked block for a sink that does not declare takes_stacked
    class Blocks:
        def __init__(self) -> None:
            self.samples: list = []

        def sample(self, s) -> None:  # type: ignore[no-untyped-def]
            self.samples.append(s)

        def formation(self, t: float, agreed: bool) -> None:
            pass

    w = _world("constant_velocity", duration=1.0)
    w.fleet.recorder.sink = sink = Blocks()
    w.run()
    assert len(sink.samples) == 11  # 10 Hz from 0 to 1 s
    for smp in sink.samples:
        assert smp.stacked is None
        assert [(b[0], b[1]) for b in smp.estimates] == [
            ("auv1", ["auv2", "auv3"]), ("auv2", ["auv1", "auv3"]), ("auv3", ["auv1", "auv2"])]
        # each observer's truths are its subjects' true positions
        x = smp.x
        np.testing.assert_array_equal(smp.estimates[0][4], x[[1, 2], :3])
        np.testing.assert_array_equal(smp.estimates[2][4], x[[0, 1], :3])


def test_the_stacked_frame_is_the_frame_of_its_blocks() -> None:
    from acomms_sim.agent.recorder import EstimateLayout
    from acomms_sim.trace import tables

    rng = np.random.default_rng(3)
    names = ["auv1", "auv2", "auv3", "auv4"]
    layout = EstimateLayout(tuple((o, tuple(s for s in names if s != o), 3 * j, 3 * j + 3)
                                  for j, o in enumerate(names)))
    assert layout.rows == 12 and layout.observers[:4] == ["auv1"] * 3 + ["auv2"]
    entries = []
    for k in range(5):
        cov = np.abs(rng.normal(size=(12, 6)))
        cov[:, :3] += 3.0
        entries.append((0.1 * k, layout, rng.normal(size=(12, 3)), cov,
                        rng.normal(size=(12, 3))))
    blocks = [(e[0], *b) for e in entries for b in layout.split(*e[2:])]
    dtype = tables._categories(names)
    pd.testing.assert_frame_equal(tables.stacked_frame(entries, dtype),
                                  tables.estimate_frame(blocks, dtype), check_exact=True)


def test_a_samples_rows_by_hand() -> None:
    # two vehicles and a target cruising at 0.5 m/s heading north (compass 0: +y) from
    # (1, 2, -10): at t = 4 s it is at (1, 4, -10), its velocity (0, 0.5, 0), so the yaw of
    # its velocity (from +x) is pi/2 and its speed 0.5. Each vehicle's row is its state, then
    # its set-point's x y z and yaw (columns 0, 1, 2 and 5); the target's set-point is NaN
    from acomms_sim.agent.recorder import Recorder
    from acomms_sim.target import segments_path

    target = segments_path((1.0, 2.0, -10.0), [(10.0, 0.5, 0.0, 0.0)])
    r = Recorder(["a", "b"], target, 0.1)
    x = np.arange(24, dtype=float).reshape(2, 12)
    ref = 100 + np.arange(24, dtype=float).reshape(2, 12)
    r.states(4.0, x, ref)
    s = r._pending
    assert s is not None and s.rows is not None
    assert s.rows[0].tolist() == [*range(12), 100.0, 101.0, 102.0, 105.0]
    assert s.rows[1].tolist() == [*range(12, 24), 112.0, 113.0, 114.0, 117.0]
    np.testing.assert_allclose(s.rows[2, :12], [1, 4, -10, 0, 0, np.pi / 2, 0.5, 0, 0, 0, 0, 0],
                               rtol=0, atol=1e-12)
    assert np.isnan(s.rows[2, 12:]).all()
    # the sample's arrays are views of its rows
    assert np.shares_memory(s.x, s.rows) and np.shares_memory(s.target, s.rows)
    np.testing.assert_array_equal(s.ref, s.rows[:2, 12:])


@pytest.mark.parametrize("model", ["closed_loop", "constant_velocity"])
def test_the_record_in_one_call_is_the_stacked_record(model: str,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    # the fleet's record through Recorder.record_batch (the prediction, the gathering and the
    # rows in one compiled call) against the same run through stacked then record_stacked:
    # the same bits in both tables
    from acomms_sim.agent.recorder import Recorder

    s = acomms_sim.load_scenario("paper-fig6", overrides=[
        f"estimation.motion_model={model}", "duration=20"])
    used: list[bool] = []
    record_batch = Recorder.record_batch

    def counted(self, *a):  # type: ignore[no-untyped-def]
        used.append(record_batch(self, *a))
        return used[-1]

    monkeypatch.setattr(Recorder, "record_batch", counted)
    one_call = acomms_sim.run(s)
    assert len(used) == 201 and all(used)  # 10 Hz from 0 to 20 s
    monkeypatch.delattr(PaperEstimates, "pending")
    used.clear()
    stacked = acomms_sim.run(s)
    assert used == []
    for a, b in ((one_call.states(), stacked.states()),
                 (one_call.estimates(), stacked.estimates())):
        assert a.equals(b)
        for c in a.columns:
            if a[c].dtype.kind == "f":
                assert a[c].to_numpy().tobytes() == b[c].to_numpy().tobytes(), c


def test_pending_moves_the_banks_to_the_record_and_predicts_once() -> None:
    # constant velocity at 0.05 s a step: a record at 5.0 s after the run's last step at
    # 5.0 s has nothing to predict; at 5.5 s, 10 steps, all banks moved to step 110, with
    # F's tau = 10 x 0.05 = 0.5 s
    w = _world("constant_velocity", duration=5.0)
    w.run()
    batch = w.fleet._estimate_batch
    banks = [b.bank for b in w.fleet.behaviours]
    assert [b._steps for b in banks] == [100] * 3
    X, P, F, Q, predict = batch.pending(5.0)
    assert not predict and X is batch._shared[0] and P is batch._shared[1]
    X, P, F, Q, predict = batch.pending(5.5)
    assert predict and [b._steps for b in banks] == [110] * 3
    assert F[0, 3] == 0.5 and F[0, 0] == 1.0 and F[3, 0] == 0.0

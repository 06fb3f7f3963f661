"""``EstimatorBank.predict_together``: banks bound to one pair of arrays, predicted to a time
in calls over runs of neighbours at the same step, give the same bits as each bank's own
``predict_to``; the constant-velocity prediction itself checked by hand."""

from __future__ import annotations

import numpy as np

from acomms_sim.agent.estimation.bank import EstimatorBank


def _banks() -> list[EstimatorBank]:
    starts = {"a": (0.0, 0.0, -5.0), "b": (10.0, 0.0, -5.0), "c": (0.0, 10.0, -5.0),
              "d": (5.0, 5.0, -5.0)}
    out = []
    for owner in starts:
        bank = EstimatorBank(owner, [s for s in starts if s != owner], starts, dt=0.05)
        bank.X[:, 3:, 0] = [[0.5, -0.25, 0.0]]  # moving: 0.5 m/s along x, -0.25 along y
        out.append(bank)
    return out


def test_the_same_bits_as_one_bank_at_a_time() -> None:
    together, alone = _banks(), _banks()
    X, P = EstimatorBank.bind_together(together)
    EstimatorBank.bind_together(alone)
    # the banks at different steps: 0, 3, 3, 7 (runs: [a], [b, c], [d])
    for group in (together, alone):
        group[1].predict_to(0.15)
        group[2].predict_to(0.15)
        group[3].predict_to(0.35)
    EstimatorBank.predict_together(together, 1.0, X, P)
    for b in alone:
        b.predict_to(1.0)
    for b, ref in zip(together, alone, strict=True):
        assert b.t == ref.t == 1.0
        np.testing.assert_array_equal(b.X, ref.X)
        np.testing.assert_array_equal(b.P, ref.P)
    # by hand: constant velocity over 1 s from the start
    np.testing.assert_allclose(together[0].X[0, :3, 0], [10.5, -0.25, -5.0], rtol=0,
                               atol=1e-12)


def test_nothing_to_do_at_or_before_the_banks_time() -> None:
    banks = _banks()
    X, P = EstimatorBank.bind_together(banks)
    for b in banks:
        b.predict_to(0.5)
    before = X.copy(), P.copy()
    EstimatorBank.predict_together(banks, 0.5, X, P)
    EstimatorBank.predict_together(banks, 0.2, X, P)
    np.testing.assert_array_equal(X, before[0])
    np.testing.assert_array_equal(P, before[1])
    assert all(b.t == 0.5 for b in banks)

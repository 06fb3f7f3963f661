"""``estimate_frame``: with a categorical dtype the names are coded name by name and the table
made in one go; the result is the table that converting the names from strings gives, exactly
(random blocks); a name outside the dtype is missing; the error and the NEES by hand."""

from __future__ import annotations

import numpy as np
import pandas as pd

from acomms_sim.trace import tables


def _blocks(names: list[str], samples: int) -> list[tuple]:  # type: ignore[type-arg]
    rng = np.random.default_rng(4)
    out = []
    for k in range(samples):
        for o in names:
            subj = [s for s in names if s != o]
            est = rng.normal(size=(len(subj), 3))
            cov = np.abs(rng.normal(size=(len(subj), 6)))
            cov[:, :3] += 3.0  # positive definite
            out.append((k * 0.1, o, subj, est, cov, est + 0.1 * rng.normal(size=est.shape)))
    return out


def test_coded_names_give_the_same_table_as_strings() -> None:
    names = [f"auv{i}" for i in range(1, 8)]
    dtype = tables._categories(names)
    blocks = _blocks(names, 20)
    fast = tables.estimate_frame(blocks, dtype)
    pd.testing.assert_frame_equal(fast, tables._estimate_frame_of_strings(blocks, dtype),
                                  check_exact=True)
    assert list(fast.columns) == tables.ESTIMATE_COLUMNS and len(fast) == 20 * 7 * 6
    # a name outside the dtype is missing (as converting it would make it, which pandas
    # now deprecates)
    odd = [(0.0, "buoy", ["auv1"], *(a[:1] for a in blocks[0][3:]))]
    frame = tables.estimate_frame(odd, dtype)
    assert frame["observer"].isna().all() and frame["subject"].tolist() == ["auv1"]


def test_the_error_and_the_nees_by_hand() -> None:
    # e = (1, 0, 0) with P = diag(4, 1, 1): |e| = 1, e' P^-1 e = 1/4; e = (0, 2, 0): 4
    est = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    cov = np.array([[4.0, 1.0, 1.0, 0.0, 0.0, 0.0]] * 2)
    frame = tables.estimate_frame([(1.5, "auv1", ["auv2", "auv3"], est, cov, np.zeros((2, 3)))],
                                  tables._categories(["auv1", "auv2", "auv3"]))
    assert frame["err_m"].tolist() == [1.0, 2.0]
    assert frame["nees"].tolist() == [0.25, 4.0]
    assert frame["t"].tolist() == [1.5, 1.5] and frame["subject"].tolist() == ["auv2", "auv3"]


def test_the_compiled_nees_is_numpys() -> None:
    # by hand, with a pivot: P = [[1, 2, 0], [2, 1, 0], [0, 0, 2]] (det -3 on the first two
    # axes), e = (1, 1, 2): P^-1 e = (1/3, 1/3, 1), e' P^-1 e = 2/3 + 2 = 8/3
    e = np.array([[1.0, 1.0, 2.0]])
    cov = np.array([[1.0, 1.0, 2.0, 2.0, 0.0, 0.0]])
    assert abs(tables._nees(e, cov)[0] - 8.0 / 3.0) < 1e-15
    # against np.linalg.solve and np.einsum on random covariances over twelve decades: the
    # same to rounding everywhere (and bit for bit with numpy's wheel on x86-64, the machines
    # the outputs are checked on)
    rng = np.random.default_rng(0)
    n = 20_000
    L = rng.normal(size=(n, 3, 3)) * rng.lognormal(0, 2, (n, 1, 1))
    S = L @ L.transpose(0, 2, 1) + np.eye(3) * rng.lognormal(-3, 2, (n, 1, 1))
    cov = np.stack([S[:, 0, 0], S[:, 1, 1], S[:, 2, 2], S[:, 0, 1], S[:, 0, 2], S[:, 1, 2]],
                   axis=1)
    e = rng.normal(size=(n, 3)) * rng.lognormal(0, 2, (n, 1))
    np.testing.assert_allclose(tables._nees(e, cov), tables._nees_numpy(e, cov), rtol=1e-9)
    assert len(tables._nees(np.zeros((0, 3)), np.zeros((0, 6)))) == 0

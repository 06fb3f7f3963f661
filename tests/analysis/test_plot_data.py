"""The run figures' data read a batch at a time and thinned: the thinning keeps, per time bin,
the rows worked out by hand (first, last, each column's minimum and maximum, the rows on
either side of a kept time); thinning batch after batch keeps the same rows as thinning the
whole series; a settling time, an unwrapped angle and the comms figure's windows come out the
same read in pieces; and the figures drawn from a table of tiny row groups, read a few rows
at a time, hold the same data as from the table read whole."""

from __future__ import annotations

import shutil

import matplotlib
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from acomms_sim.analysis import plot_data, plots
from acomms_sim.analysis.plot_data import (
    CommsWindows,
    SettlingTime,
    Thinner,
    Unwrap,
    thin_indices,
    whole_times,
)
from acomms_sim.analysis.trace_summary import receptions
from acomms_sim.trace import read
from tests.analysis.test_plots import Saved  # captures each figure at savefig

matplotlib.use("Agg")

# 12 samples, one a second, in 3 bins of 4 s: [0, 4), [4, 8), [8, 12]
T = np.arange(12.0)
Y = np.array([5.0, 1.0, 7.0, 3.0, 2.0, 2.0, 9.0, 0.0, 4.0, 8.0, 6.0, 6.0])


def test_thinning_keeps_first_last_min_and_max_of_each_bin():
    # bin 0: all four (first 0, min 1 at 1, max 7 at 2, last 3); bin 1: first 4, max 9 at
    # 6, min 0 at 7 = last (5 goes); bin 2: first 8 (4, the min too), max 8 at 9, last 11
    # (10 goes)
    keep = thin_indices(T, Y, span=(0.0, 12.0), bins=3)
    assert keep.tolist() == [0, 1, 2, 3, 4, 6, 7, 8, 9, 11]


def test_thinning_keeps_the_rows_around_a_kept_time():
    # 5.5 s cuts bin 1 in two: [4, 5.5) keeps 4 and 5 (first and last), [5.5, 8) 6 and 7;
    # an interpolation at 5.5 s then reads between samples 5 and 6, as on the whole series
    keep = thin_indices(T, Y, span=(0.0, 12.0), bins=3, keep_at=[5.5])
    assert keep.tolist() == [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11]
    np.testing.assert_allclose(np.interp(5.5, T[keep], Y[keep]), 5.5)  # (2 + 9) / 2


def test_thinning_ties_keep_the_first_and_nan_is_never_the_extreme():
    # one bin: 3, 1, 1, 3: the min is the first 1 (index 1), the max the first 3 (index 0)
    assert thin_indices(np.arange(4.0), [3.0, 1.0, 1.0, 3.0], span=(0, 4), bins=1).tolist() \
        == [0, 1, 3]
    # NaN, 2, 5, 4, NaN: min 2 at 1, max 5 at 2, plus first (0) and last (4)
    y = [np.nan, 2.0, 5.0, 4.0, np.nan]
    assert thin_indices(np.arange(5.0), y, span=(0, 5), bins=1).tolist() == [0, 1, 2, 4]


def test_thinning_several_columns_and_keys():
    # two series interleaved (keys 0 and 1), each one bin: the second column's extremes
    # count too. Key 0 rows 0, 2, 4, 6: a = 1, 3, 2, 0 -> max at 2; b = 0, 0, 9, 0 -> max at 4
    t = np.repeat(np.arange(4.0), 2)
    keys = np.tile([0, 1], 4)
    a = np.array([1, 5, 3, 5, 2, 5, 0, 5], dtype=float)
    b = np.array([0, 1, 0, 1, 9, 1, 0, 1], dtype=float)
    keep = thin_indices(t, np.column_stack([a, b]), span=(0, 4), bins=1, keys=keys)
    # key 0: first 0, last 6, a min 6 / max 2, b min 0 / max 4; key 1: all ties: first 1 and
    # last 7
    assert keep.tolist() == [0, 1, 2, 4, 6, 7]


@pytest.mark.parametrize("batch", [1, 3, 7, 50])
def test_thinning_batch_after_batch_keeps_what_the_whole_series_keeps(batch):
    rng = np.random.default_rng(4)
    n = 400
    t = np.repeat(np.arange(n // 4) * 0.1, 4)  # 4 series sampled together, in time order
    keys = np.tile([0, 1, 2, 3], n // 4)
    values = rng.normal(size=(n, 2)).cumsum(axis=0)
    extra = rng.normal(size=n)
    span, marks = (0.0, float(t[-1])), [1.05, 3.3, 7.0]
    whole = thin_indices(t, values, span=span, bins=16, keep_at=marks, keys=keys)
    thin = Thinner(span, bins=16, keep_at=marks, columns=2)
    for k in range(0, n, batch):
        thin.add(t[k:k + batch], np.column_stack([values, extra])[k:k + batch],
                 keys[k:k + batch])
    got_keys, got = thin.result()
    expected = np.column_stack([t, values, extra])[whole]
    order = np.lexsort((got[:, 0], got_keys))  # both by key, then time
    ref = np.lexsort((expected[:, 0], keys[whole]))
    np.testing.assert_array_equal(got[order], expected[ref])
    series = thin.series()
    assert sorted(series) == [0, 1, 2, 3]
    np.testing.assert_array_equal(series[2], expected[keys[whole] == 2])


def test_codes_number_names_across_batches():
    names: dict[str, int] = {}
    # a batch's categories are its own (sorted: a, b): a -> 0, b -> 1
    assert plot_data.codes(pd.Series(["b", "a", "b"], dtype="category"), names).tolist() \
        == [1, 0, 1]
    # the next batch adds c -> 2; a keeps its number; a missing value is -1
    assert plot_data.codes(pd.Series(["c", "a", None]), names).tolist() == [2, 0, -1]
    assert names == {"a": 0, "b": 1, "c": 2}


def test_whole_times_never_splits_a_time():
    frames = [pd.DataFrame({"t": [0.0, 0.0, 1.0]}), pd.DataFrame({"t": [1.0, 1.0]}),
              pd.DataFrame({"t": [1.0, 2.0, 2.0]}), pd.DataFrame({"t": [3.0]})]
    out = [f["t"].tolist() for f in whole_times(frames)]
    assert out == [[0.0, 0.0], [1.0, 1.0, 1.0, 1.0], [2.0, 2.0], [3.0]]


def test_settling_time_in_pieces_by_hand():
    # x0 = 0, set-point 10, band 10 %: within 1 m of 10. Samples 0, 5, 9.5, 11.5, 10.2 at
    # 0..4 s: outside at 0, 1 and 3 s, so settled at the sample after the last outside: 4 s
    t, x = np.arange(5.0), np.array([0.0, 5.0, 9.5, 11.5, 10.2])
    for cut in range(6):
        s = SettlingTime([0.0], [10.0], 0.1)
        s.add(t[:cut], x[:cut, None])
        s.add(t[cut:], x[cut:, None])
        assert s.value() == 4.0
    s = SettlingTime([0.0], [10.0], 0.1)
    s.add(t, np.array([0.0, 5.0, 9.5, 10.0, 12.0])[:, None])  # outside at the end
    assert s.value() == np.inf
    s = SettlingTime([0.0], [10.0], 0.1)
    s.add(t[:2], np.array([[9.5], [10.5]]))
    s.add(t[2:3], np.array([[11.5]]))  # the last sample of a batch outside: the next decides
    assert s.value() == np.inf
    s.add(t[3:], np.array([[10.0], [10.0]]))
    assert s.value() == 3.0


def test_unwrap_in_pieces():
    # 3.0 rad then -3.0: a step of -6 rad is +0.283 rad once unwrapped (2 pi - 6)
    x = np.array([3.0, -3.0, -2.0, 3.1, -3.1])
    whole = np.unwrap(x)
    np.testing.assert_allclose(whole[1], 2 * np.pi - 3.0)
    u = Unwrap()
    np.testing.assert_allclose(np.concatenate([u(x[:2]), u(x[2:3]), u(x[3:])]), whole)


def _records(rows):
    cols = ["t", "ev", "pkt", "src", "dst", "t_gen", "msg", "outcome"]
    return pd.DataFrame([dict(zip(cols, r, strict=True)) for r in rows], columns=cols)


def test_comms_windows_by_hand():
    # b sends pkt 1 generated at 0.5 s, delivered to a at 1.0; pkt 2 generated at 2.0,
    # delivered at 2.6; pkt 3 (at 3.0) lost. Windows [0, 2), [2, 4]; 2 age samples each:
    # the grid 0, 1, 2, 3, 4. a's age of b: 1 - 0.5, 2 - 0.5, 3 - 2, 4 - 2 = 0.5, 1.5, 1, 2:
    # the peaks 1.5 and 2. One delivery generated in each window: 0.5 per s.
    acc = CommsWindows(["a", "b"], [0.0, 2.0, 4.0], per_window=2)
    acc.add(_records([(0.5, "tx", 1, "b", None, 0.5, None, None),
                      (1.0, "rx", 1, "b", "a", None, None, "delivered")]))
    acc.add(_records([(2.0, "tx", 2, "b", None, 2.0, None, None),
                      (2.6, "rx", 2, "b", "a", None, None, "delivered"),
                      (3.0, "tx", 3, "b", None, 3.0, None, None),
                      (3.4, "rx", 3, "b", "a", None, None, "lost")]))
    acc.finish()
    np.testing.assert_allclose(acc.age_peak("a", "b"), [1.5, 2.0])
    np.testing.assert_allclose(acc.rate("a", "b"), [0.5, 0.5])
    assert acc.receivers() == ["a"]
    assert acc.any_reception("a", "b") and not acc.any_reception("b")


def test_comms_windows_leave_out_other_kinds():
    # an ack (msg "ack") delivered is not a position broadcast: no lane, no age
    acc = CommsWindows(["a", "b"], [0.0, 2.0], per_window=2)
    acc.add(_records([(0.5, "tx", 1, "b", None, 0.5, "ack", None),
                      (1.0, "rx", 1, "b", "a", None, None, "delivered")]))
    acc.finish()
    assert acc.receivers() == []
    np.testing.assert_allclose(acc.rate("a", "b"), [0.0])


def test_comms_windows_read_in_small_batches_equal_the_whole_trace(fig6_run):
    header = read(fig6_run).attrs["header"]
    nodes = list(header["nodes"])
    edges = plots.window_edges(120.0, 10.0)
    acc = plot_data.comms_windows(fig6_run, nodes, edges, batch_bytes=4096)
    rx = receptions(read(fig6_run))
    grid = np.linspace(0.0, edges[-1], 20 * (len(edges) - 1) + 1)
    for dst in nodes:
        for src in nodes:
            if src == dst:
                continue
            mine = rx[(rx["dst"] == dst) & (rx["src"] == src)]
            ok = mine[mine["outcome"] == "delivered"]
            np.testing.assert_array_equal(
                acc.rate(dst, src), plots.delivered_per_s(ok["t_gen"].to_numpy(), edges))
            age = plots.age_of_information(ok["t"].to_numpy(), ok["t_gen"].to_numpy(), grid)
            np.testing.assert_allclose(acc.age_peak(dst, src),
                                       age[1:].reshape(-1, 20).max(axis=1))


def _lines(fig):
    return [(ax_i, line.get_label(), np.asarray(line.get_xdata(), float),
             np.asarray(line.get_ydata(), float))
            for ax_i, ax in enumerate(fig.axes) for line in ax.lines]


def _tiny_row_groups(run, dest, rows):
    """A copy of a run whose tables are written in row groups of ``rows`` rows."""
    shutil.copytree(run, dest)
    for name in ("states.parquet", "estimates.parquet"):
        table = pq.read_table(run / name)
        pq.write_table(table, dest / name, row_group_size=rows)
        assert pq.ParquetFile(dest / name).metadata.num_row_groups > 100
    return dest


@pytest.mark.parametrize("figure", ["plot_trajectories", "plot_errors"])
def test_a_figure_from_tiny_row_groups_read_a_few_rows_at_a_time_is_the_same(
        fig6_run, tmp_path, monkeypatch, figure):
    saved = Saved(monkeypatch)
    getattr(plots, figure)(fig6_run, tmp_path / "whole.png")
    # row groups of 29 rows read 23 at a time (more than a hundred groups, and batches that
    # straddle them: 29 and 23 have no common factor); 7 and 5 took seconds more per figure
    tiny = _tiny_row_groups(fig6_run, tmp_path / "tiny", rows=29)
    batches = plot_data.table_batches
    monkeypatch.setattr(plots, "table_batches",
                        lambda path, columns=None, **_: batches(path, columns, batch_rows=23))
    getattr(plots, figure)(tiny, tmp_path / "tiny.png")
    a, b = (_lines(f) for f in saved.figures)
    assert len(a) == len(b) > 3
    for (ax1, label1, x1, y1), (ax2, label2, x2, y2) in zip(a, b, strict=True):
        assert (ax1, label1) == (ax2, label2)
        np.testing.assert_array_equal(x1, x2)
        np.testing.assert_array_equal(y1, y2)


def test_errors_lines_keep_the_whole_series_extremes(fig6_run, tmp_path, monkeypatch):
    # each radial error line against the whole table worked with pandas: the same first and
    # last points and the same largest error; each estimation line the same largest error
    saved = Saved(monkeypatch)
    plots.plot_errors(fig6_run, tmp_path / "e.png")
    radial, estimation = saved.figures[0].axes[:2]
    states = pd.read_parquet(fig6_run / "states.parquet")
    tgt = states[states["id"] == "target"].set_index("t")[["x", "y", "z"]]
    lines = {line.get_label(): line for line in radial.lines if line.get_label()[:3] == "auv"}
    assert sorted(lines) == ["auv1", "auv2", "auv3"]
    for a, line in lines.items():
        s = states[states["id"] == a].set_index("t")[["x", "y", "z"]]
        d = np.abs(np.linalg.norm(s.to_numpy() - tgt.loc[s.index].to_numpy(), axis=1) - 10.0)
        x, y = line.get_xdata(), line.get_ydata()
        assert (x[0], x[-1]) == (s.index[0], s.index[-1])
        np.testing.assert_allclose([y[0], y[-1], y.max(), y.min()],
                                   [d[0], d[-1], d.max(), d.min()])
    est = pd.read_parquet(fig6_run / "estimates.parquet")
    worst = est.groupby(["observer", "subject"], observed=True)["err_m"].max()
    for line in estimation.lines:
        label = line.get_label()
        if "'s estimate of " in label:
            obs, subj = label.split("'s estimate of ")
            assert line.get_ydata().max() == pytest.approx(max(worst[(obs, subj)], 0.05))


def test_thinned_to_a_fixed_number_of_points_per_line(tmp_path):
    # a long run's states: 2 agents and the target at 10 Hz for 3 hours (108,000 samples
    # each), written in row groups: each path keeps at most 6 points per bin (first, last,
    # the min and max of x and of y) and the samples around the 2 kept times
    n = 108_000
    t = np.repeat(np.arange(n) * 0.1, 3)
    ids = np.tile(["auv1", "auv2", "target"], n)
    rng = np.random.default_rng(0)
    frame = pd.DataFrame({"t": t, "id": pd.Categorical(ids), "x": rng.normal(size=3 * n),
                          "y": rng.normal(size=3 * n)})
    pq.write_table(pa.Table.from_pandas(frame, preserve_index=False), tmp_path / "s.parquet",
                   row_group_size=1 << 16)
    paths = plots._thinned_states(tmp_path / "s.parquet", ["x", "y"], span=(0.0, t[-1]),
                                  keep_at=[100.05, 5000.0])
    assert sorted(paths) == ["auv1", "auv2", "target"]
    for a, p in paths.items():
        assert len(p) <= 6 * plot_data.BINS + 2 * 2
        mine = frame[frame["id"] == a]
        assert p["x"].max() == mine["x"].max() and p["y"].min() == mine["y"].min()
        assert p["t"].iloc[0] == 0.0 and p["t"].iloc[-1] == t[-1]
        assert np.all(np.diff(p["t"]) > 0)
        for k in (100.05, 5000.0):  # the samples on either side of each kept time
            assert {round(k - 0.05, 6), round(k + 0.05, 6)} <= set(np.round(p["t"], 6)) \
                or round(k, 6) in set(np.round(p["t"], 6))


def test_graph_positions_read_a_few_rows_at_a_time(fig6_run, monkeypatch):
    # trace graph's node positions: the mean over the window, or (a window after the run)
    # each node's last sample, the one nearest the window's middle
    from acomms_sim.analysis import trace_plots

    batches = plot_data.table_batches
    monkeypatch.setattr(plot_data, "table_batches",
                        lambda path, columns=None, **_: batches(path, columns, batch_rows=9))
    states = pd.read_parquet(fig6_run / "states.parquet")
    states["id"] = states["id"].astype(str)
    nodes = ["auv1", "auv2", "auv3"]
    got = trace_plots._mean_positions(fig6_run, nodes, 30.0, 60.0)
    inside = states[(states["t"] >= 30.0) & (states["t"] <= 60.0)]
    for name, g in inside.groupby("id"):
        np.testing.assert_allclose(got[name], (g["x"].mean(), g["y"].mean()), rtol=1e-12)
    late = trace_plots._mean_positions(fig6_run, nodes, 500.0, 600.0)
    for name, g in states.groupby("id"):
        assert late[name] == (g["x"].iloc[-1], g["y"].iloc[-1])
    assert trace_plots._mean_positions(fig6_run, ["auv9"], 0.0, 1.0) is None

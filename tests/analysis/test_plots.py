"""The run figures read as they should: distinct agent colours, time marks, numbered axes, the
lost threshold labelled with its value, one comms row per receiver, rates that a periodic
sender cannot exceed. Checked on the figures' artists (captured at savefig) and on helpers
against numbers worked out by hand."""

from __future__ import annotations

import itertools
import warnings

import matplotlib
import matplotlib.axes
import matplotlib.figure
import numpy as np
import pytest
from matplotlib.colors import to_rgb

import acomms_sim
from acomms_sim.analysis import plots
from acomms_sim.analysis.trace_summary import receptions
from acomms_sim.trace import read

matplotlib.use("Agg")


@pytest.mark.parametrize(("duration", "step"), [(400, 50), (40, 5), (120, 20), (1000, 100),
                                                (7, 1), (60, 10)])
def test_time_marks_at_most_ten_on_a_1_2_5_grid(duration, step):
    assert plots.time_step(duration) == step


def test_agent_colours_are_distinct_and_neither_the_targets_nor_the_silences():
    colours = plots.agent_colours([f"auv{k}" for k in range(1, 9)])
    rgb = [np.array(to_rgb(c)) for c in colours.values()]
    # every pair at least 0.25 apart in RGB (five shades of blue were 0.05-0.2 apart)
    assert min(np.linalg.norm(a - b) for a, b in itertools.combinations(rgb, 2)) > 0.25
    for special in (plots.TARGET_GREEN, plots.SILENT_RED):
        assert min(np.linalg.norm(c - np.array(to_rgb(special))) for c in rgb) > 0.25


def test_age_of_information_by_hand():
    # deliveries at 1.5, 2.5, 4.0 s of positions generated at 1.0, 2.0, 0.5 (a late straggler)
    age = plots.age_of_information(np.array([1.5, 2.5, 4.0]), np.array([1.0, 2.0, 0.5]),
                                   np.array([0.0, 1.0, 1.5, 2.0, 3.0, 5.0]))
    np.testing.assert_allclose(age, [0.0, 1.0, 0.5, 1.0, 1.0, 3.0])


def test_window_edges_cut_the_last_window():
    np.testing.assert_allclose(plots.window_edges(45, 10), [0, 10, 20, 30, 40, 45])
    np.testing.assert_allclose(plots.window_edges(40, 10), [0, 10, 20, 30, 40])


def test_delivered_per_second_never_beats_one_broadcast_per_second(fig6_run):
    # paper-fig6: TDMA, one broadcast a second. Binned by generation time, a 10 s window
    # holds 10 broadcasts at most: 1.0 per s per sender, exactly, while no one is silent.
    rx = receptions(read(fig6_run))
    ok = rx[rx["outcome"] == "delivered"]
    edges = plots.window_edges(120, 10)
    by_gen, by_tx = [], []
    for _, g in ok.groupby(["src", "dst"], observed=True):
        by_gen.append(plots.delivered_per_s(g["t_gen"].to_numpy(), edges))
        by_tx.append(np.histogram(g["t_tx"], bins=edges)[0] / 10.0)
    assert max(r.max() for r in by_gen) == 1.0
    assert all(r[1] == 1.0 for r in by_gen)  # 10-20 s: everyone talks, every packet arrives
    # what the old binning showed: the TDMA wait varies, 11 in some window of time on air
    assert max(r.max() for r in by_tx) > 1.0


class Saved:
    """Captures each figure at savefig, so that a test can read its artists."""

    def __init__(self, monkeypatch):
        self.figures = []
        original = matplotlib.figure.Figure.savefig

        def savefig(fig, *args, **kwargs):
            self.figures.append(fig)
            return original(fig, *args, **kwargs)

        monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)


def _texts(fig):
    return [t.get_text() for ax in fig.axes for t in ax.texts]


def test_errors_axes_are_numbered_and_the_threshold_carries_its_value(fig6_run, tmp_path,
                                                                    monkeypatch):
    saved = Saved(monkeypatch)
    plots.plot_errors(fig6_run, tmp_path / "e.png")
    fig = saved.figures[0]
    radial, estimation = fig.axes[:2]
    fig.canvas.draw()
    assert radial.get_yscale() == "linear"
    assert len([t for t in radial.get_yticklabels() if t.get_text()]) >= 4
    assert estimation.get_yscale() == "log"
    labels = {t.get_text() for t in estimation.get_yticklabels()}
    assert {"0.1", "1", "10", "100"} <= labels  # numbered decades, not 0 and 10^0 only
    # radius 10 m: lost above 0.5 x 10 = 5 m
    assert any("5 m" in t and "lost" in t for t in _texts(fig))
    assert any(list(line.get_ydata()) == [5.0, 5.0] for line in radial.lines)
    names = [t.get_text() for t in estimation.get_legend().get_texts()]
    assert "auv2's estimate of auv1" in names  # the observer first, then whom it estimates


class Drawn:
    """Captures each axes as it is drawn (comms.png's rows are made, drawn and let go one at a
    time, so the figure holds no axes once saved)."""

    def __init__(self, monkeypatch):
        self.axes = []
        original = matplotlib.axes.Axes.draw

        def draw(ax, renderer):
            self.axes.append(ax)
            return original(ax, renderer)

        monkeypatch.setattr(matplotlib.axes.Axes, "draw", draw)


def test_comms_has_a_row_per_receiver_and_a_lane_per_sender(fig6_run, tmp_path, monkeypatch):
    drawn = Drawn(monkeypatch)
    plots.plot_comms(fig6_run, tmp_path / "c.png")
    lanes = drawn.axes[0::2]
    assert len(lanes) == 3  # auv1, auv2, auv3 receive
    assert [ax.get_ylabel().splitlines()[0] for ax in lanes] == [
        "received by auv1", "received by auv2", "received by auv3"]
    assert [t.get_text() for t in lanes[0].get_yticklabels()] == ["auv2", "auv3"]


@pytest.fixture(scope="module")
def many_receivers_run(tmp_path_factory):
    # 22 agents: comms.png's legends of 21 senders are taller than its rows leave room for,
    # so tight_layout does not apply (it warns and leaves the layout), as for 24 agents (it
    # does for 20)
    out = tmp_path_factory.mktemp("many")
    s = acomms_sim.load_scenario("paper-fig4", ["agents.count=22", "duration=10",
                                                "estimation.motion_model=constant_velocity"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        acomms_sim.run(s, out, plots=False)  # (the test draws comms.png itself)
    return out


@pytest.mark.parametrize("which", ["fig6_run", "many_receivers_run"])
def test_comms_drawn_a_row_at_a_time_is_the_whole_figure_byte_for_byte(which, request,
                                                                       tmp_path, monkeypatch):
    # paper-fig6's 3 rows (tight_layout applies) and 22 rows (it does not): the PNG of the
    # rows made, measured and drawn one at a time is the one of the whole figure laid out by
    # Figure.tight_layout and saved
    run = request.getfixturevalue(which)
    with warnings.catch_warnings(record=True) as by_rows:
        warnings.simplefilter("always")
        plots.plot_comms(run, tmp_path / "rows.png")
    monkeypatch.setattr(plots, "ROW_BY_ROW", False)
    with warnings.catch_warnings(record=True) as whole:
        warnings.simplefilter("always")
        plots.plot_comms(run, tmp_path / "whole.png")
    assert (tmp_path / "rows.png").read_bytes() == (tmp_path / "whole.png").read_bytes()
    not_applied = [str(w.message).startswith("Tight layout not applied") for w in whole]
    assert any(not_applied) == (which == "many_receivers_run")
    assert [str(w.message) for w in by_rows] == [str(w.message) for w in whole]


def test_trajectories_mark_times_and_silences(fig6_run, tmp_path, monkeypatch):
    saved = Saved(monkeypatch)
    plots.plot_trajectories(fig6_run, tmp_path / "t.png")
    texts = _texts(saved.figures[0])
    # 120 s: marks every 20 s on the target's path; auv1 goes silent at 50 s, auv3 at 100 s
    assert {"20 s", "40 s", "60 s", "80 s", "100 s", "120 s"} <= set(texts)
    assert "auv1 silent 50 s" in texts and "auv3 silent 100 s" in texts
    colours = {line.get_label(): line.get_color() for line in saved.figures[0].axes[0].lines
               if line.get_label().startswith("auv")}
    assert len(set(colours.values())) == 3

"""Formation and estimation metrics on hand-made tracks with known answers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from acomms_sim.analysis.metrics import estimation_metrics, formation_metrics

COLS = ["t", "id", "x", "y", "z", "roll", "pitch", "yaw", "u", "v", "w", "p", "q", "r"]


def table(tracks: dict[str, np.ndarray], t: np.ndarray) -> pd.DataFrame:
    rows = []
    for name, xyz in tracks.items():
        for k, tk in enumerate(t):
            rows.append((tk, name, *xyz[k], *[0.0] * 9))
    return pd.DataFrame(rows, columns=COLS)


def ring(t, radius, phases, centre=None):
    centre = np.zeros((len(t), 3)) if centre is None else centre
    return {f"auv{i + 1}": centre + np.stack([radius * np.cos(np.full(len(t), p)),
                                              radius * np.sin(np.full(len(t), p)),
                                              np.zeros(len(t))], axis=1)
            for i, p in enumerate(phases)}


def test_perfect_ring():
    t = np.arange(0, 200, 0.1)
    tracks = ring(t, 10.0, np.radians([0, 120, 240]))
    tracks["target"] = np.zeros((len(t), 3))
    m = formation_metrics(table(tracks, t), ["auv1", "auv2", "auv3"], 10.0, [(0, True)] * 4)
    assert m["radial_error_mean_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["spacing_error_mean_deg"] == pytest.approx(0.0, abs=1e-9)
    assert m["min_separation_m"] == pytest.approx(10 * math.sqrt(3))  # chord of 120 degrees
    assert m["min_target_distance_m"] == pytest.approx(10.0)
    assert m["lost"] is False and m["collisions"] == 0 and m["agreement_fraction"] == 1.0


def test_radial_spacing_and_agreement_by_hand():
    # agents at radius 12 (radial error 2), at 0, 90, 180 degrees: gaps 90, 90, 180 against
    # 120: mean |gap - 120| = (30 + 30 + 60) / 3 = 40 degrees; agreement 3 of 4
    t = np.arange(0, 100, 0.5)
    tracks = ring(t, 12.0, np.radians([0, 90, 180]))
    tracks["target"] = np.zeros((len(t), 3))
    log = [(0, True), (1, False), (2, True), (3, True)]
    m = formation_metrics(table(tracks, t), ["auv1", "auv2", "auv3"], 10.0, log)
    assert m["radial_error_mean_m"] == pytest.approx(2.0)
    assert m["radial_error_p95_m"] == pytest.approx(2.0)
    assert m["spacing_error_mean_deg"] == pytest.approx(40.0)
    assert m["agreement_fraction"] == pytest.approx(0.75)


def test_lost_needs_ten_seconds_in_a_row_after_settling():
    # auv1 drifts to 20 m (radial error 10 > 0.5 x 10) over [100, 109.9) (9.9 s: not lost)
    # and over [150, 165) (15 s: lost, 15 s of lost time at 0.1 s samples)
    t = np.round(np.arange(0, 200, 0.1), 10)
    tracks = ring(t, 10.0, np.radians([0, 120, 240]))
    tracks["target"] = np.zeros((len(t), 3))
    far = ((t >= 100) & (t < 109.9)) | ((t >= 150) & (t < 165))
    tracks["auv1"][far, 0] = 20.0
    m = formation_metrics(table(tracks, t), ["auv1", "auv2", "auv3"], 10.0, [])
    assert m["lost"] is True
    assert m["lost_time_s"] == pytest.approx(15.0, abs=0.11)
    far_short = (t >= 100) & (t < 109.9)
    tracks["auv1"][:] = ring(t, 10.0, [0.0])["auv1"]
    tracks["auv1"][far_short, 0] = 20.0
    m = formation_metrics(table(tracks, t), ["auv1", "auv2", "auv3"], 10.0, [])
    assert m["lost"] is False and m["lost_time_s"] == 0.0


def two_approaches(t):
    """auv2 passes within 0.5 m of auv1 twice, at 70 s and 80 s, staying close 1 s each time."""
    tracks = ring(t, 10.0, np.radians([0, 180]))
    tracks["target"] = np.zeros((len(t), 3))
    for t0 in (70.0, 80.0):
        near = (t >= t0) & (t < t0 + 1.0)
        tracks["auv2"][near] = tracks["auv1"][near] + [0.5, 0.0, 0.0]
    return tracks


def test_collisions_counted_once_per_approach():
    t = np.round(np.arange(0, 100, 0.1), 10)
    tracks = two_approaches(t)
    m = formation_metrics(table(tracks, t), ["auv1", "auv2"], 10.0, [])
    assert m["collisions"] == 2
    assert m["min_separation_m"] == pytest.approx(0.5)


def test_estimation_metrics():
    est = pd.DataFrame({"err_m": [3.0, 4.0], "nees": [2.0, 4.0]})
    m = estimation_metrics(est)
    assert m["position_rmse_m"] == pytest.approx(math.sqrt(12.5)) and m["nees_mean"] == 3.0


def test_two_of_four_agents_on_one_slot_lose_the_coverage():
    # four agents on the 10 m circle at 0, 0, 90 and 180 degrees: sorted gaps 0, 90, 90, 180,
    # the largest 180 against the ideal 360/4 = 90, an error of 90 > 45 degrees all the time:
    # the ring itself is perfect (radial error 0) but one side of the target is unwatched
    t = np.round(np.arange(0, 100, 0.1), 10)
    tracks = ring(t, 10.0, np.radians([0, 0, 90, 180]))
    tracks["target"] = np.zeros((len(t), 3))
    m = formation_metrics(table(tracks, t), list(tracks)[:4], 10.0, [])
    assert m["radial_error_mean_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["gap_error_deg_mean"] == pytest.approx(90.0)
    # lost from the settle time, 60 s, to the end: the 400 samples 60.0 .. 99.9 at 0.1 s
    assert m["coverage_lost_time_s"] == pytest.approx(40.0)
    assert m["lost"] is True and m["lost_time_s"] == pytest.approx(40.0)


def test_an_even_ring_and_a_gap_within_the_tolerance_keep_the_coverage():
    t = np.round(np.arange(0, 100, 0.5), 10)
    even = ring(t, 10.0, np.radians([0, 90, 180, 270]))
    even["target"] = np.zeros((len(t), 3))
    m = formation_metrics(table(even, t), list(even)[:4], 10.0, [])
    assert m["gap_error_deg_mean"] == pytest.approx(0.0, abs=1e-9)
    assert m["coverage_lost_time_s"] == 0.0 and m["lost"] is False
    # three agents at 0, 100 and 200 degrees: gaps 100, 100, 160, largest 160 - 120 = 40,
    # inside the default 45; a tolerance of 30 makes the same run lost
    three = ring(t, 10.0, np.radians([0, 100, 200]))
    three["target"] = np.zeros((len(t), 3))
    m = formation_metrics(table(three, t), list(three)[:3], 10.0, [])
    assert m["gap_error_deg_mean"] == pytest.approx(40.0)
    assert m["lost"] is False
    m = formation_metrics(table(three, t), list(three)[:3], 10.0, [], gap_tolerance_deg=30.0)
    assert m["lost"] is True and m["coverage_lost_time_s"] == pytest.approx(40.0)


def test_coverage_is_lost_only_after_ten_seconds_in_a_row():
    # four agents evenly spread, auv2 moved onto auv1's slot at the samples 70.0 .. 79.8
    # (99 samples, 9.8 s from first to last: kept) and 85.0 .. 95.9 (110 samples, 10.9 s:
    # lost, 110 x 0.1 = 11 s of lost time); the gap error (90 on those samples, 0 elsewhere)
    # averages 90 x (99 + 110) / 400 over the 400 samples after 60 s
    t = np.round(np.arange(0, 100, 0.1), 10)
    tracks = ring(t, 10.0, np.radians([0, 90, 180, 270]))
    tracks["target"] = np.zeros((len(t), 3))
    short = (t >= 70) & (t < 79.9)
    long_ = (t >= 85) & (t < 96)
    tracks["auv2"][short | long_] = tracks["auv1"][short | long_]
    m = formation_metrics(table(tracks, t), list(tracks)[:4], 10.0, [])
    assert m["coverage_lost_time_s"] == pytest.approx(11.0)
    assert m["lost"] is True and m["lost_time_s"] == pytest.approx(11.0)
    assert m["gap_error_deg_mean"] == pytest.approx(90.0 * (99 + 110) / 400)


def _fed_in_pieces(tracks, t, agents, radius, cuts, log=()):
    from acomms_sim.analysis.metrics import FormationAccumulator

    acc = FormationAccumulator(len(agents), radius)
    pos = np.stack([tracks[a] for a in agents], axis=1)
    for a, b in zip([0, *cuts], [*cuts, len(t)], strict=True):
        acc.add(t[a:b], pos[a:b], tracks["target"][a:b])
    for tk, ok in log:
        acc.formation(tk, ok)
    return acc.result()


def test_an_approach_across_two_pieces_is_one_collision_and_pieces_change_nothing():
    # the two approaches, the first cut in two at 70.5 s (the middle of its 1 s): fed in four
    # pieces, still 2 collisions, and every figure is the one computed from the whole table,
    # to the last bit
    t = np.round(np.arange(0, 200, 0.1), 10)
    tracks = two_approaches(t)
    tracks["auv1"][(t >= 150) & (t < 165), 0] = 20.0  # and lost for 15 s
    log = [(0, True), (1, False), (2, True)]
    whole = formation_metrics(table(tracks, t), ["auv1", "auv2"], 10.0, log)
    pieces = _fed_in_pieces(tracks, t, ["auv1", "auv2"], 10.0, [705, 706, 1555], log)
    assert pieces["collisions"] == 2 and pieces["lost"] and pieces == whole
    # one sample at a time
    assert _fed_in_pieces(tracks, t, ["auv1", "auv2"], 10.0, list(range(1, len(t))), log) == whole


def test_one_add_of_many_samples_is_taken_in_steps_with_the_same_figures(monkeypatch):
    # add() works on ADD_SAMPLES samples at a time (bounded memory for a large row group):
    # 2000 samples in one call, taken 7 at a time (the approach at 70-71 s cut mid-way),
    # give every figure of the whole table, to the last bit
    from acomms_sim.analysis import metrics

    monkeypatch.setattr(metrics, "ADD_SAMPLES", 7)
    t = np.round(np.arange(0, 200, 0.1), 10)
    tracks = two_approaches(t)
    log = [(0, True), (1, False)]
    whole = formation_metrics(table(tracks, t), ["auv1", "auv2"], 10.0, log)
    stepped = _fed_in_pieces(tracks, t, ["auv1", "auv2"], 10.0, [], log)
    assert stepped["collisions"] == 2 and stepped == whole


def test_an_agent_starting_on_the_target_is_a_collision_in_the_first_piece():
    # auv1 starts 0.5 m from the target and leaves after 1 s: one collision, counted in the
    # first sample of the first piece; no formation update: agreement undefined
    t = np.round(np.arange(0, 10, 0.1), 10)
    tracks = ring(t, 10.0, np.radians([0, 180]))
    tracks["target"] = np.zeros((len(t), 3))
    tracks["auv1"][t < 1.0] = [0.5, 0.0, 0.0]
    m = _fed_in_pieces(tracks, t, ["auv1", "auv2"], 10.0, [5])
    assert m["collisions"] == 1 and m["min_target_distance_m"] == pytest.approx(0.5)
    assert m["agreement_fraction"] is None


def test_estimation_accumulator_sums_exactly_and_skips_undefined_nees():
    from acomms_sim.analysis.metrics import EstimationAccumulator

    # rows 3, 4 | 0 m: RMSE sqrt((9 + 16 + 0) / 3); NEES 2, NaN | 4: mean (2 + 4) / 2 = 3,
    # as pandas' mean (which skips NaN) of the whole column
    acc = EstimationAccumulator()
    acc.add(np.array([3.0, 4.0]), np.array([2.0, np.nan]))
    acc.add(np.array([0.0]), np.array([4.0]))
    assert acc.result() == {"position_rmse_m": math.sqrt(25.0 / 3), "nees_mean": 3.0}
    # 1e16 + 1 + 1 - 1e16 = 2 exactly (a running float sum gives 0)
    acc = EstimationAccumulator()
    for v in (1e16, 1.0, 1.0, -1e16):
        acc.add(np.zeros(1), np.array([v]))
    assert acc.result()["nees_mean"] == 0.5
    assert EstimationAccumulator().result() == {"position_rmse_m": None, "nees_mean": None}

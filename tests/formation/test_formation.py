"""Formation strategies and target paths, against geometry worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acomms_sim.agent.formation import assign_slots, paper_score
from acomms_sim.target import Still, random_path, segments_path, waypoints_path


def spacing_deg(angles):
    a = np.sort(np.mod(np.degrees(angles), 360.0))
    gaps = np.diff(np.concatenate([a, [a[0] + 360.0]]))
    return gaps


def test_assignment_keeps_agents_at_their_nearest_slots():
    # three agents 2 degrees off the slots at 10, 130, 250 degrees: the best rotation is 10
    # degrees (rotation grid of 24 steps over 120 degrees = 5-degree steps: 10 is on it)
    ang = np.radians([12.0, 128.0, 252.0])
    pos = np.stack([10 * np.cos(ang), 10 * np.sin(ang)], axis=1)
    a = assign_slots(pos, [0, 0], 10.0)
    assert np.degrees(a.angles) == pytest.approx([10.0, 130.0, 250.0])
    assert a == assign_slots(pos.copy(), [0.0, 0.0, -10.0], 10.0)  # same info, same answer


def test_assignment_swaps_to_minimise_travel():
    # agents listed in an order opposite to their positions get the slots they stand at
    ang = np.radians([240.0, 120.0, 0.0])
    pos = np.stack([10 * np.cos(ang), 10 * np.sin(ang)], axis=1)
    a = assign_slots(pos, [0, 0], 10.0)
    assert np.degrees(a.angles) == pytest.approx([240.0, 120.0, 0.0])


@pytest.mark.parametrize("strategy", [paper_score, assign_slots])
@pytest.mark.parametrize("n", [3, 5])
def test_strategies_spread_agents_evenly(strategy, n):
    # kinematic agents that step halfway to their slot each round end up 360/n apart (within
    # one 5-degree candidate step), whatever the (clustered) start
    rng = np.random.default_rng(n)
    ang = np.radians(rng.uniform(0, 40, n))
    pos = np.stack([12 * np.cos(ang), 12 * np.sin(ang)], axis=1)
    for _ in range(60):
        a = strategy(pos, [0, 0], 10.0)
        pos = pos + 0.5 * (a.points(np.zeros(3), 10.0)[:, :2] - pos)
    gaps = spacing_deg(np.arctan2(pos[:, 1], pos[:, 0]))
    assert gaps == pytest.approx([360.0 / n] * n, abs=5.1)
    assert np.linalg.norm(pos, axis=1) == pytest.approx([10.0] * n, abs=1e-6)


def test_paper_score_single_agent_goes_to_nearest_point():
    a = paper_score([[0.0, 20.0]], [0.0, 0.0], 10.0)
    assert math.degrees(a.angles[0]) == pytest.approx(90.0)  # straight north of the target


def test_segments_arc_closed_form():
    # 10 s at 1 m/s heading east, then a clockwise quarter circle at 9 deg/s for 10 s:
    # radius v/w = 1/(pi/20) = 6.366 m; from (10, 0) heading east (90) to heading south (180):
    # the centre is at (10, -6.366), the end at (16.366, -6.366)
    path = segments_path((0.0, 0.0, -10.0), [(10, 1.0, 90.0, 0.0), (10, 1.0, None, 9.0)])
    p, v = path.state(10.0)
    assert p == pytest.approx([10.0, 0.0, -10.0]) and v == pytest.approx([1.0, 0.0, 0.0])
    r = 20 / math.pi
    p, v = path.state(20.0)
    assert p == pytest.approx([10 + r, -r, -10.0]) and v == pytest.approx([0.0, -1.0, 0.0],
                                                                           abs=1e-12)
    p, v = path.state(100.0)  # after the last segment it holds still
    assert p == pytest.approx([10 + r, -r, -10.0]) and v == pytest.approx([0, 0, 0])


def test_waypoints_and_still():
    path = waypoints_path((0.0, 0.0, -10.0), [(30.0, 40.0, -10.0), (30.0, 0.0, -10.0)], 2.0)
    assert path.state(25.0)[0] == pytest.approx([30.0, 40.0, -10.0])  # 50 m at 2 m/s
    assert path.state(30.0)[0] == pytest.approx([30.0, 30.0, -10.0])
    assert path.state(30.0)[1] == pytest.approx([0.0, -2.0, 0.0], abs=1e-12)
    assert Still((1.0, 2.0, 3.0)).state(5.0)[0] == pytest.approx([1, 2, 3])


def test_a_paths_floats_are_its_state():
    # state_floats(t) (the recorder's) is state(t) as floats: the same numbers, before,
    # along and after the path, on each kind of path; by hand at 5 s into the first
    # segment (1 m/s east from the origin): (5, 0, -10) moving (1, 0, 0)
    kw = dict(mean_speed=1.0, max_speed=2.0, max_turn_rate_deg_s=10.0, reversion_s=20.0)
    paths = [segments_path((0.0, 0.0, -10.0), [(10, 1.0, 90.0, 0.0), (10, 1.0, None, 9.0)]),
             waypoints_path((0.0, 0.0, -10.0), [(30.0, 40.0, -12.0)], 2.0),
             random_path((1.0, 2.0, -10.0), 50.0, np.random.default_rng(3), **kw)]
    for path in paths:
        for t in (-1.0, 0.0, 0.05, 5.0, 10.0, 12.3, 25.0, 49.95, 50.0, 400.0):
            p, v = path.state(t)
            assert list(path.state_floats(t)) == [*p.tolist(), *v.tolist()]
    x, y, z, vx, vy, vz = paths[0].state_floats(5.0)
    assert (z, vz) == (-10.0, 0.0)
    assert [x, y, vx, vy] == pytest.approx([5.0, 0.0, 1.0, 0.0], abs=1e-12)


def test_random_path_bounded_and_seeded():
    kw = dict(mean_speed=1.0, max_speed=2.0, max_turn_rate_deg_s=10.0, reversion_s=20.0)
    a = random_path((0.0, 0.0, -10.0), 500.0, np.random.default_rng(1), **kw)
    b = random_path((0.0, 0.0, -10.0), 500.0, np.random.default_rng(1), **kw)
    speeds = [np.linalg.norm(a.state(t)[1]) for t in np.arange(0, 500, 0.5)]
    assert max(speeds) <= 2.0 + 1e-9 and np.mean(speeds) == pytest.approx(1.0, abs=0.25)
    assert a.state(321.0)[0] == pytest.approx(b.state(321.0)[0])


def test_agreement_at_exactly_the_tolerance_does_not_depend_on_round_off():
    # 72 candidates are 360/72 = 5 degrees apart, so two candidates two steps apart differ by
    # exactly 10 degrees, the default tolerance: they agree (|d| <= tolerance), for every pair.
    # Before the slack, np.angle put 33 of the 72 pairs (e.g. candidates 3 and 5) a few 1e-16
    # rad above math.radians(10), and those views disagreed.
    from acomms_sim.agent.formation.base import Assignment, candidates_on_circle

    grid = candidates_on_circle(72)
    tol = math.radians(10.0)
    a3, a5 = Assignment(grid[[3]]), Assignment(grid[[5]])
    assert abs(np.angle(np.exp(1j * (grid[3] - grid[5])))) > tol  # the round-off case
    assert a3.agrees_with(a5, tol) and a5.agrees_with(a3, tol)
    for k in range(72):
        two, three = Assignment(grid[[(k + 2) % 72]]), Assignment(grid[[(k + 3) % 72]])
        here = Assignment(grid[[k]])
        assert here.agrees_with(two, tol) and two.agrees_with(here, tol)
        assert not here.agrees_with(three, tol)  # 15 degrees: beyond the tolerance
    # across the wrap: candidates 71 (355 deg) and 1 (5 deg) are 10 degrees apart
    assert Assignment(grid[[71, 0]]).agrees_with(Assignment(grid[[1, 2]]), tol)


def _paper_score_numpy(positions, target, radius, candidates=72, w=2.0):
    """The readable numpy form the compiled greedy loop replaced (the specification)."""
    p = np.asarray(positions, dtype=float)[:, :2]
    c0 = np.asarray(target, dtype=float)[:2]
    angles = 2.0 * np.pi * np.arange(candidates) / candidates
    pts = c0 + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    rel = p - c0
    own = np.arctan2(rel[:, 1], rel[:, 0])
    slots = c0 + radius * np.stack([np.cos(own), np.sin(own)], axis=1)
    chosen = []
    for k in range(len(p)):
        travel = np.linalg.norm(pts - p[k], axis=1)
        others = np.delete(slots, k, axis=0)
        clearance = (np.min(np.linalg.norm(pts[:, None] - others[None], axis=2), axis=1)
                     if len(others) else np.zeros(len(pts)))
        chosen.append(int(np.argmin(travel - w * clearance)))
        slots[k] = pts[chosen[-1]]
    return tuple(chosen)


def _paper_score_running_min(positions, target, radius, candidates=72, w=2.0):
    """The compiled loop as it was before its minima were split before / after the robot:
    for each robot, each candidate's nearest other slot as a running ``min`` over j in agent
    order, in plain Python (the reference for NaN positions, where numpy's ``min`` differs)."""
    p = np.asarray(positions, dtype=float)
    cx, cy = float(target[0]), float(target[1])
    angles = 2.0 * np.pi * np.arange(candidates) / candidates
    # the candidates from numpy's cos and sin, as paper_score takes them
    pts = [(cx + radius * c, cy + radius * s)
           for c, s in zip(np.cos(angles).tolist(), np.sin(angles).tolist(), strict=True)]
    slots = []
    for k in range(len(p)):
        a = math.atan2(p[k, 1] - cy, p[k, 0] - cx)
        slots.append((cx + radius * math.cos(a), cy + radius * math.sin(a)))
    chosen = []
    for k in range(len(p)):
        best, best_i = math.inf, 0
        for i, (x, y) in enumerate(pts):
            travel = math.sqrt((x - p[k, 0]) ** 2 + (y - p[k, 1]) ** 2)
            nearest = math.inf if len(p) > 1 else 0.0
            for j, (sx, sy) in enumerate(slots):
                if j != k:
                    nearest = min(nearest, (x - sx) ** 2 + (y - sy) ** 2)
            score = travel - w * math.sqrt(nearest)
            if score < best or i == 0 or (score != score and best == best):
                best, best_i = score, i
        chosen.append(best_i)
        slots[k] = pts[best_i]
    return tuple(chosen)


def test_paper_score_nearest_slot_is_the_running_minimum_with_nan_and_ties():
    # a NaN estimate (a diverged filter) never becomes the nearest slot, in either form; robots
    # on top of each other tie, the lowest candidate wins
    rng = np.random.default_rng(11)
    cases = [np.array([[0.0, 20.0], [np.nan, 1.0], [20.0, 0.0]]),
             np.array([[np.nan, np.nan]] * 3),
             np.array([[5.0, 5.0]] * 4), np.array([[0.0, 20.0], [0.0, 20.0]])]
    for _ in range(100):
        n = int(rng.integers(2, 14))
        p = rng.normal(0, 15, (n, 2))
        p[rng.random(n) < 0.2] = np.nan
        cases.append(p)
    for p in cases:
        for m in (4, 72):
            assert (paper_score(p, [0.0, 0.0], 10.0, candidates=m).key
                    == _paper_score_running_min(p, [0.0, 0.0], 10.0, candidates=m))
    # by hand: with robot 1 NaN (its slot too), robot 0 (at 90 deg, 20 m out) weighs 4
    # candidates against robot 2's slot at 0 deg only: 0 deg: travel sqrt(500) = 22.4,
    # clearance 0 -> 22.4; 90 deg: 10 - 2 sqrt(200) = -18.3; 180 deg: 22.4 - 2 * 20 = -17.6;
    # 270 deg: 30 - 2 sqrt(200) = 1.7. The lowest is 90 deg (index 1)
    assert paper_score(cases[0], [0.0, 0.0], 10.0, candidates=4).key[0] == 1


def test_paper_score_compiled_is_the_numpy_reading_bit_for_bit():
    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.integers(1, 26))  # up to 25 robots
        p, c = rng.normal(0, 15, (n, 3)), rng.normal(0, 3, 3)
        assert paper_score(p, c, 10.0).key == _paper_score_numpy(p, c, 10.0)
    # by hand: three robots at 0, 90 and 180 deg on the 10 m circle about the origin, 4
    # candidates (0, 90, 180, 270 deg): each is already on a candidate and the clearance
    # term (w = 2) keeps them there (robot 0: travel 0, clearance 10 sqrt 2 -> -28.3; the
    # empty 270 deg point: travel 14.1, clearance 14.1 -> -14.1)
    three = [[10.0, 0.0], [0.0, 10.0], [-10.0, 0.0]]
    assert paper_score(three, [0.0, 0.0], 10.0, candidates=4).key == (0, 1, 2)

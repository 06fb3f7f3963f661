"""The scripts behind docs/paper-figures.md's events and robots trend, on short runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs"))

import paper_events  # noqa: E402


def test_stretches_are_the_runs_of_true():
    import numpy as np

    t = np.arange(10.0)
    mask = np.array([0, 1, 1, 0, 1, 1, 1, 1, 0, 1], dtype=bool)
    assert paper_events.stretches(t, mask) == [(1.0, 2.0), (4.0, 7.0), (9.0, 9.0)]
    assert paper_events.stretches(t, mask, 2.0) == [(4.0, 7.0)]


def test_events_of_a_short_rejoin():
    # paper-fig6 for 40 s with auv3 silent over [10, 25): it rejoins at 25 s, and with the
    # closed-loop estimator the others' error about it stays near the 0.2 m navigation
    # error and the 0.1 m payload noise (measured: 0.57 m before, 1.02 m 3 s after, while the
    # agents still settle onto the ring), far below the 10 m radius; nothing else happens in
    # so short and gentle a run
    r = paper_events.analyse("paper-fig6", ["comms.dropouts.2.start=10",
                                            "comms.dropouts.2.end=25"], duration=40.0)
    (node, end, before, after), = r["rejoin"]
    assert (node, end) == ("auv3", 25.0)
    assert before < 2.0 and after < 2.0
    assert r["pairs_within_2m"] == {} and r["target_within_1m"] == {}
    assert "auv3 rejoins at 25 s" in paper_events.report(r)


def test_robots_trend_script(tmp_path):
    out = tmp_path / "trend.png"
    proc = subprocess.run([sys.executable, str(ROOT / "docs" / "make_robots_trend.py"),
                           "--counts", "3", "4", "--seeds", "1", "--duration", "15",
                           "-o", str(out)], capture_output=True, text=True, check=True,
                          timeout=600, env={"PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg",
                                            "PATH": "/usr/bin:/bin"})
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| ") and
            line[2].isdigit()]
    assert [r.split(" | ")[0] for r in rows] == ["| 3", "| 4"]
    assert out.stat().st_size > 20_000


def test_robots_ablation_script():
    # with every sensing noise off each agent's view is computed from the same noise-free
    # positions, so the views agree: agreement 1, no update in disagreement, none at 10 deg
    proc = subprocess.run([sys.executable, str(ROOT / "docs" / "robots_ablation.py"),
                           "--count", "3", "--seeds", "1", "--duration", "5",
                           "--set", "sensing.pinger_noise_m=0", "--set", "sensing.nav_error_m=0"],
                          capture_output=True, text=True, check=True, timeout=600,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    cells = proc.stdout.strip().split(" | ")
    assert cells[0] == "| 3" and cells[2].startswith("1.000")
    assert cells[4] == "0 (0)" and cells[6] == "0 0 0 |"


def test_ranging_study_script():
    # docs/ranging_study.py on 30 s runs of one model and seed: every figure is there, and the
    # ranges fused per agent and second are what the schedules give: one way, a range per
    # delivered packet; two way, a reply per 3 s ping (each agent pings every 3 s)
    import ranging_study

    table = ranging_study.study(seeds=1, duration=30.0, models=("constant_velocity",))
    assert set(table) == {("constant_velocity", v, w) for v in ranging_study.VARIANTS
                          for w in ranging_study.WAYS}
    assert all(r["ranges_per_agent_s"] == 0 for (_, _, w), r in table.items() if w == "none")
    assert all(r["estimation.position_rmse_m"] > 0 for r in table.values())
    two_way = table["constant_velocity", "sparse", "two_way"]["ranges_per_agent_s"]
    assert 0.25 < two_way <= 1 / 3 + 1e-9
    assert "| constant_velocity | noisy | one_way |" in ranging_study.markdown(table)

"""examples/leader-follower is a real plug-in package: pip-installed (into a folder put on
sys.path, so the test environment is left as it was), found through its entry points, and run
end to end on its scenario, with what the run must give worked out by hand.

The scenario: a still target at (12.34, -5.67, -10), no pinger or navigation noise, so the
leader's fixes are the target exactly. The leader shares x, y, z at 0.1 m and vx, vy at
0.01 m/s (DCCL: ceil(log2(1000 / 0.1 + 1)) = 14 bits for x and y, ceil(log2(100 / 0.1 + 1)) =
10 for z, ceil(log2(6 / 0.01 + 1)) = 10 for vx and vy: 58 bits, 8 bytes, 12 on air with the
4-byte header) every 2 s from t = 0: 30 messages in 60 s. A follower receives the track
rounded to the nearest 0.1 m: x = -500 + 0.1 * round(512.34 / 0.1) = 12.3, y = -5.7, z = -10.0,
and steers to its slot 10 m from that point at its bearing.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

import acomms_sim

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "leader-follower"


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory):
    """The example pip-installed into a folder of its own, on sys.path for this module."""
    target = tmp_path_factory.mktemp("site")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--disable-pip-version-check", "--target", str(target), str(EXAMPLE)],
                   check=True, capture_output=True, text=True)
    sys.path.insert(0, str(target))
    try:
        yield target
    finally:
        sys.path.remove(str(target))
        for name in [m for m in sys.modules if m.split(".")[0] == "leader_follower"]:
            del sys.modules[name]


def test_the_entry_points_are_listed(installed) -> None:
    from typer.testing import CliRunner

    from acomms_sim.cli.app import _register, app

    _register()
    res = CliRunner().invoke(app, ["plugins", "--json"])
    assert res.exit_code == 0, res.output
    agents = {e["name"]: e for e in json.loads(res.stdout)["agent"]}
    assert agents["leader"]["origin"] == "acomms-leader-follower"
    assert agents["leader"]["version"] == "0.1.0"
    assert agents["follower"]["value"] == "leader_follower:Follower"


def test_the_scenario_runs_as_worked_out(installed, tmp_path) -> None:
    scenario = acomms_sim.load_scenario(EXAMPLE / "scenario.yaml")
    results = acomms_sim.run(scenario, tmp_path / "run")
    tx = results.trace().query("ev == 'tx' and msg == 'target_track'")
    assert list(tx["src"].unique()) == ["auv1"]
    assert tx["t"].tolist() == pytest.approx([2.0 * k for k in range(30)], abs=1e-6)
    assert set(tx["bytes"]) == {12}

    refs = results.states().set_index(["t", "id"])
    end = refs.index.get_level_values("t").max()
    target = (12.34, -5.67, -10.0)
    shared = (12.3, -5.7, -10.0)
    for agent, bearing, centre in (("auv1", 0.0, target), ("auv2", 120.0, shared),
                                   ("auv3", 240.0, shared)):
        row = refs.loc[(end, agent)]
        b = math.radians(bearing)
        assert row["ref_x"] == pytest.approx(centre[0] + 10 * math.cos(b), abs=1e-9), agent
        assert row["ref_y"] == pytest.approx(centre[1] + 10 * math.sin(b), abs=1e-9), agent
        assert row["ref_z"] == pytest.approx(centre[2], abs=1e-9), agent
        # facing the point its slot is about
        facing = math.atan2(-math.sin(b), -math.cos(b))
        assert math.remainder(row["ref_yaw"] - facing, 2 * math.pi) == pytest.approx(
            0.0, abs=1e-9), agent
        # and after 60 s at rest on it (the LQR settles a 10 m step in about 20 s)
        assert math.hypot(row["x"] - row["ref_x"], row["y"] - row["ref_y"]) < 0.05, agent

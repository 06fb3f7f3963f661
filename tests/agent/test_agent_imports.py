"""The vehicle model stays pure: no SimPy, no outer layers, no matplotlib."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import acomms_sim

MINE = [Path(acomms_sim.__file__).parent / "agent" / sub for sub in ("dynamics", "control")]
MINE_FILES = [f for d in MINE for f in d.rglob("*.py")] + [
    Path(acomms_sim.__file__).parent / "agent" / "vehicle_info.py"]


def _imports(path: Path) -> list[str]:
    names: list[str] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
    return names


def test_dynamics_and_control_import_no_simpy_and_no_outer_layer():
    bad = [(f.name, n) for f in MINE_FILES for n in _imports(f)
           if n.split(".")[0] in ("simpy", "matplotlib")
           or n.startswith(("acomms_sim.scenario", "acomms_sim.cli", "acomms_sim.analysis",
                            "acomms_sim.trace"))]
    assert len(MINE_FILES) >= 8 and bad == []


def test_importing_the_model_does_not_import_matplotlib_or_simpy():
    code = ("import sys, acomms_sim.agent.dynamics, acomms_sim.agent.control, "
            "acomms_sim.agent.vehicle_info; "
            "print('matplotlib' in sys.modules, 'simpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False"]


def test_the_thruster_table_ships_inside_the_package():
    from importlib import resources

    data = resources.files("acomms_sim.agent.dynamics").joinpath("data/t200_16v.csv")
    assert data.is_file() and "1900" in data.read_text(encoding="utf-8")

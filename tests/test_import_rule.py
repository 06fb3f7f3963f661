"""The one-way import rule of STYLE.md: link/ and agent/ import nothing from the scenario
layer, the trace sinks, analysis or the CLI (only scenario/build.py knows concrete classes)."""

from __future__ import annotations

import ast
from pathlib import Path

import acomms_sim

ROOT = Path(acomms_sim.__file__).parent
FORBIDDEN = ("acomms_sim.scenario", "acomms_sim.trace.sinks", "acomms_sim.analysis",
             "acomms_sim.cli", "acomms_sim.runner")


def imports_of(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
            names += [f"{node.module}.{a.name}" for a in node.names]
    return names


def test_link_and_agent_do_not_import_the_outer_layers():
    files = [*(ROOT / "link").rglob("*.py"), *(ROOT / "agent").rglob("*.py")]
    assert len(files) > 10
    bad = [(f.relative_to(ROOT), name) for f in files for name in imports_of(f)
           if name.startswith(FORBIDDEN)]
    assert bad == []


def test_the_rule_would_catch_a_violation(tmp_path):
    f = tmp_path / "x.py"
    f.write_text("from acomms_sim.scenario.schema import Scenario\nimport acomms_sim.cli\n")
    assert [n for n in imports_of(f) if n.startswith(FORBIDDEN)] == [
        "acomms_sim.scenario.schema", "acomms_sim.scenario.schema.Scenario", "acomms_sim.cli"]


def test_import_acomms_sim_does_not_import_matplotlib():
    import subprocess
    import sys

    code = "import acomms_sim, sys; acomms_sim.load_scenario; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"


HEAVY = ("pandas", "pyarrow", "matplotlib", "typer", "rich")


def _heavy_loaded_after(code: str) -> list[str]:
    import json
    import subprocess
    import sys

    probe = (f"{code}\nimport json, sys\n"
             f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    return list(json.loads(out))


def test_importing_link_and_agent_loads_no_heavy_dependency():
    # A fresh interpreter: what the test process already imported must not hide a leak.
    assert _heavy_loaded_after("import acomms_sim.link\nimport acomms_sim.agent") == []


def test_importing_every_module_of_link_and_agent_loads_no_heavy_dependency():
    code = ("import importlib, pkgutil, acomms_sim.link, acomms_sim.agent\n"
            "for pkg in (acomms_sim.link, acomms_sim.agent):\n"
            "    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
            "        importlib.import_module(m.name)")
    assert _heavy_loaded_after(code) == []


def test_the_run_time_check_would_catch_a_leak():
    assert _heavy_loaded_after("import acomms_sim.trace") == ["pandas", "pyarrow"]


def test_the_old_record_module_is_the_link_records():
    from acomms_sim.link import records
    from acomms_sim.trace import records as old

    assert old.RxRecord is records.RxRecord and old.CAUSES is records.CAUSES


def test_importing_the_agent_package_does_not_load_numba():
    # the compiled kernels (control/compiled.py, the scoring's loop) load numba when first
    # used, not when imported: importing it takes a moment
    import subprocess
    import sys

    code = ("import sys, acomms_sim, acomms_sim.agent, acomms_sim.agent.formation, "
            "acomms_sim.agent.planner, acomms_sim.agent.fleet; print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"

"""Docs that cannot rot: every python block in README and docs runs, every YAML example is a
valid scenario, and the scenario reference mentions every key of the schema."""

from __future__ import annotations

import os
import re
import textwrap
from pathlib import Path

import pytest
import yaml
from pydantic import BaseModel

from acomms_sim.scenario.load import _fields_of
from acomms_sim.scenario.schema import Scenario

ROOT = Path(__file__).resolve().parents[1]
# a script in docs/ imports the package under test, as the tests do (run as a script, its
# own folder is first on sys.path, and an installed copy would be found: a second numba
# cache to compile)
_SOURCE_ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# the trace tutorial's blocks need its bundled run first: tests/trace/test_docs.py runs them
OWN_TESTS = {"inspecting-traces.md", "dropouts.md",  # dropouts.md: tests/test_dropouts_docs.py
             "extending.md"}  # a walk-through in one folder: tests/test_extending_docs.py


def blocks(lang: str) -> list[tuple[str, str]]:
    out = []
    for doc in DOCS:
        if doc.name in OWN_TESTS:
            continue
        for i, code in enumerate(re.findall(rf"```{lang}\n(.*?)```", doc.read_text(), re.S)):
            out.append((f"{doc.name}#{i}", code))
    return out


@pytest.mark.parametrize(("where", "code"), blocks("python"), ids=lambda x: x[:40])
def test_python_examples_run(where, code, tmp_path, monkeypatch):
    # the examples read runs by these names: give them small synthetic ones
    import shutil

    from acomms_sim.trace.synth import synthetic_run

    monkeypatch.chdir(tmp_path)
    if "runs/" in code or "big/" in code:
        for name in ("demo", "paper-fig5"):
            synthetic_run(f"runs/{name}")
        Path("big").mkdir()
        shutil.copy("runs/demo/trace.jsonl", "big/trace.jsonl")
    exec(compile(textwrap.dedent(code), where, "exec"), {"__name__": "__docs__"})


def _is_scenario(text: str) -> bool:
    data = yaml.safe_load(text)
    return isinstance(data, dict) and "version" in data and "agents" in data


@pytest.mark.parametrize(("where", "code"), [b for b in blocks("yaml") if _is_scenario(b[1])],
                         ids=lambda x: x[:40])
def test_yaml_scenario_examples_validate(where, code, tmp_path):
    from acomms_sim.scenario import load

    p = tmp_path / "example.yaml"
    p.write_text(textwrap.dedent(code))
    load(p)


def _keys(model: type[BaseModel]) -> set[str]:
    names = set()
    for name, field in model.model_fields.items():
        names.add(name)
        for sub in _fields_of(field.annotation):
            names |= _keys(sub)
    return names


def test_scenario_reference_mentions_every_key():
    text = (ROOT / "docs" / "scenario-format.md").read_text()
    text += (ROOT / "docs" / "vehicle-model.md").read_text() if (
        ROOT / "docs" / "vehicle-model.md").exists() else ""
    from acomms_sim.scenario.schema import ControlConfig, VehicleConfig

    keys = _keys(Scenario) - _keys(VehicleConfig) - _keys(ControlConfig) - {"vehicle",
                                                                               "control"}
    missing = sorted(k for k in keys if f"`{k}`" not in text and f"{k}" not in text)
    assert missing == []


def test_paper_figures_script_refuses_no_jobs(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / "docs" / "make_paper_figures.py"),
                           "--out", str(tmp_path), "--jobs", "0"],
                          capture_output=True, text=True, timeout=120, env=_SOURCE_ENV)
    assert proc.returncode == 2
    assert "--jobs must be at least 1, got 0" in proc.stderr
    assert list(tmp_path.iterdir()) == []  # nothing made


def test_paper_figures_script_runs(tmp_path):
    """docs/figures/paper/ is made by one script from the bundled scenarios: run it on every
    paper scenario, shortened to 10 s, and check it makes every figure the docs show and
    nothing else is in that folder."""
    import re
    import subprocess
    import sys

    import matplotlib.image

    out = tmp_path / "figs"
    # two at a time (each in its own process): the same figures and rows, in order
    proc = subprocess.run([sys.executable, str(ROOT / "docs" / "make_paper_figures.py"),
                           "--out", str(out), "--duration", "10", "--jobs", "2"],
                          capture_output=True, text=True, check=True, timeout=600,
                          env=_SOURCE_ENV)
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| paper-fig")]
    from acomms_sim.scenario.load import bundled_scenarios

    names = [r.split(" | ")[0][2:] for r in rows]
    assert set(names) == {n for n in bundled_scenarios() if n.startswith("paper-fig")}
    assert names[:2] == ["paper-fig3", "paper-fig4"] and names[-1].startswith("paper-fig9")
    # each figure number's scenario, then its variants: the order of the names, kept by --jobs
    assert names == sorted(names, key=lambda n: (int(n[9:].split("-")[0]), n))
    shown = set(re.findall(r"figures/paper/([\w.-]+\.png)",
                           (ROOT / "docs" / "paper-figures.md").read_text()))
    made = {p.name for p in out.iterdir()}
    assert shown and shown <= made
    assert made == {p.name for p in (ROOT / "docs" / "figures" / "paper").iterdir()}
    assert (out / "paper-fig5.png").stat().st_size > 20_000
    # Fig. 3 is the states against time (states.png, 11 x 7.5 in at 120 dpi), not a path
    assert matplotlib.image.imread(out / "paper-fig3.png").shape[:2] == (900, 1320)

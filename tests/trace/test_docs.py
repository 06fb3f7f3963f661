"""The commands of docs/trace-format.md and docs/inspecting-traces.md run, and print what the
docs say they print (for JSON-lines output, exactly), so the docs cannot rot."""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ["docs/trace-format.md", "docs/inspecting-traces.md"]


def console_blocks(text: str) -> list[tuple[str, list[str]]]:
    """(command, expected output lines) for each ``$ `` line of the ```console blocks."""
    out: list[tuple[str, list[str]]] = []
    for block in re.findall(r"```console\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            if line.startswith("$ "):
                out.append((line[2:], []))
            elif out:
                out[-1][1].append(line)
    return out


@pytest.mark.parametrize("doc", DOCS)
def test_doc_commands(doc: str, cli, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from acomms_sim.trace.synth import synthetic_run

    runner, app = cli
    shutil.copytree(ROOT / "tests" / "trace" / "data", tmp_path / "tests" / "trace" / "data")
    (tmp_path / "docs" / "figures").mkdir(parents=True)
    monkeypatch.chdir(tmp_path)
    synthetic_run("runs/demo")
    commands = console_blocks((ROOT / doc).read_text())
    assert commands, f"no console blocks in {doc}"
    for command, expected in commands:
        argv = shlex.split(command)
        if argv[:3] == ["python", "-m", "acomms_sim.trace.synth"]:
            continue  # done above
        assert argv[0] == "acomms-sim", command
        res = runner.invoke(app, argv[1:])
        assert res.exit_code == 0, f"{command}\n{res.output}"
        if "--format" in argv and argv[argv.index("--format") + 1] == "jsonl":
            assert res.stdout.splitlines() == expected, command
        for name in re.findall(r"-o (\S+\.png)", command):
            assert Path(name).stat().st_size > 10_000, name


def test_tutorial_python(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from acomms_sim.trace.synth import synthetic_run

    monkeypatch.chdir(tmp_path)
    synthetic_run("runs/demo")
    text = (ROOT / "docs" / "inspecting-traces.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "inspecting-traces.md", "exec"), {})
    assert Path("timeline.png").stat().st_size > 10_000

"""The commands of docs/trace-format.md and docs/inspecting-traces.md run, and print what the
docs say they print, so the docs cannot rot.

docs/inspecting-traces.md is a tutorial on the bundled run ``lossy-tracking``: its ``acomms-sim
run`` commands run once per module (in a temporary folder), then every other command of the
```console blocks runs there through typer's CliRunner. The output shown under a command must
be what the command prints: record by record for JSON lines (floats to 1e-9), line by line
(trailing blanks ignored) for the rest. A line ``...`` in the docs stands for any number of
lines, and a run's ``runtime:`` line (wall time) is not compared. docs/trace-format.md uses
the hand-made trace of tests/trace/data.
"""

from __future__ import annotations

import json
import math
import re
import shlex
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ["docs/trace-format.md", "docs/inspecting-traces.md"]
TUTORIAL = ROOT / "docs" / "inspecting-traces.md"
BUNDLED_RUN = "acomms-sim run lossy-tracking -o runs/lossy"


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


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def shown_lines(lines: list[str], argv: list[str]) -> list[str]:
    """Lines as compared: trailing blanks dropped; for ``run``, without the wall-time line."""
    out = [line.rstrip() for line in lines]
    if argv[1:2] == ["run"]:
        out = [line for line in out if not line.startswith("runtime:")]
    return out


def matches(expected: list[str], actual: list[str]) -> bool:
    """Whether ``actual`` is ``expected`` with each ``...`` line standing for any lines."""
    if not expected:
        return not actual
    if expected[0] == "...":
        return any(matches(expected[1:], actual[i:]) for i in range(len(actual) + 1))
    return bool(actual) and actual[0] == expected[0] and matches(expected[1:], actual[1:])


def same_records(got: list[str], want: list[str]) -> bool:
    """Whether two lists of JSON lines hold the same records: the same keys and values, floats
    equal to 1e-9 relative (the last digits of a simulated position depend on the machine's
    libm and on scipy's Riccati solver, so the docs cannot pin them)."""
    if len(got) != len(want):
        return False
    for g, w in zip(got, want, strict=True):
        a, b = json.loads(g), json.loads(w)
        if list(a) != list(b):
            return False
        for key, x in a.items():
            y = b[key]
            if isinstance(x, float) or isinstance(y, float):
                if x is None or y is None or not math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12):
                    return False
            elif x != y:
                return False
    return True


def test_same_records() -> None:
    assert same_records(['{"t": 1.0, "ev": "tx"}'], ['{"t": 1.0000000000000002, "ev": "tx"}'])
    assert not same_records(['{"t": 1.0, "ev": "tx"}'], ['{"t": 1.001, "ev": "tx"}'])
    assert not same_records(['{"t": 1.0, "ev": "tx"}'], ['{"t": 1.0, "ev": "rx"}'])
    assert not same_records(['{"t": 1.0}'], ['{"t": null}'])


def test_matches() -> None:
    assert matches(["a", "b"], ["a", "b"])
    assert not matches(["a", "b"], ["a", "b", "c"])
    assert matches(["a", "..."], ["a", "b", "c"])
    assert matches(["a", "...", "c"], ["a", "b", "b", "c"])
    assert matches(["a", "...", "c"], ["a", "c"])
    assert not matches(["a", "...", "c"], ["a", "b"])


@pytest.fixture(scope="module")
def workdir(cli, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """A folder with the docs' inputs, and the tutorial's runs done in it (once per module).

    Returns the folder and, for each ``acomms-sim run`` command of the tutorial, its output.
    """
    runner, app = cli
    root = tmp_path_factory.mktemp("docs")
    shutil.copytree(ROOT / "tests" / "trace" / "data", root / "tests" / "trace" / "data")
    (root / "docs" / "figures").mkdir(parents=True)
    outputs: dict[str, str] = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        for command, _ in console_blocks(TUTORIAL.read_text()):
            argv = shlex.split(command)
            if argv[1:2] != ["run"]:
                continue
            extra = [] if "--no-plots" in argv else ["--no-plots"]  # same trace, faster
            res = runner.invoke(app, [*argv[1:], *extra])
            assert res.exit_code == 0, f"{command}\n{res.output}"
            outputs[command] = res.output
    assert BUNDLED_RUN in outputs, f"the tutorial does not start with `{BUNDLED_RUN}`"
    return root, outputs


@pytest.mark.parametrize("doc", DOCS)
def test_doc_commands(doc: str, cli, workdir: tuple[Path, dict[str, str]],
                      monkeypatch: pytest.MonkeyPatch) -> None:
    runner, app = cli
    root, run_outputs = workdir
    monkeypatch.chdir(root)
    commands = console_blocks((ROOT / doc).read_text())
    assert commands, f"no console blocks in {doc}"
    for command, expected in commands:
        argv = shlex.split(command)
        assert argv[0] == "acomms-sim", command
        if command in run_outputs:
            output = run_outputs[command]
        else:
            res = runner.invoke(app, argv[1:])
            assert res.exit_code == 0, f"{command}\n{res.output}"
            output = res.output
            if "--format" in argv and argv[argv.index("--format") + 1] == "jsonl":
                assert same_records(res.stdout.splitlines(), expected), command
                continue
        for name in re.findall(r"-o (\S+\.png)", command):
            assert Path(name).stat().st_size > 10_000, name
        if expected:
            want, got = shown_lines(expected, argv), shown_lines(output.splitlines(), argv)
            assert matches(want, got), f"{command}\nexpected:\n" + "\n".join(want) + \
                "\ngot:\n" + "\n".join(got)


def test_tutorial_python(workdir: tuple[Path, dict[str, str]],
                         monkeypatch: pytest.MonkeyPatch) -> None:
    root, _ = workdir
    monkeypatch.chdir(root)
    blocks = python_blocks(TUTORIAL.read_text())
    assert blocks
    for code in blocks:
        exec(compile(code, "inspecting-traces.md", "exec"), {})
    for code in blocks:
        for name in re.findall(r"\"([^\"]+\.png)\"", code):
            assert Path(name).stat().st_size > 10_000, name


def test_tutorial_figures() -> None:
    """The tutorial's pictures are committed, made by its own commands, and small; no
    docs/figures/trace_*.png is left that no page shows."""
    text = TUTORIAL.read_text()
    shown = set(re.findall(r"\]\(figures/(trace_[^)]+)\)", text))
    assert shown
    made = set(re.findall(r"-o docs/figures/(trace_\S+)", "\n".join(
        c for c, _ in console_blocks(text))))
    made |= set(re.findall(r"\"docs/figures/(trace_[^\"]+)\"", "\n".join(python_blocks(text))))
    assert shown <= made, f"pictures no command of the tutorial makes: {sorted(shown - made)}"
    figures = ROOT / "docs" / "figures"
    for name in shown:
        assert (figures / name).is_file(), name
        assert (figures / name).stat().st_size < 300_000, name
    pages = "\n".join(p.read_text() for p in (ROOT / "docs").glob("*.md"))
    unused = [p.name for p in figures.glob("trace_*") if f"figures/{p.name}" not in pages]
    assert not unused, f"docs/figures files no page shows: {unused}"

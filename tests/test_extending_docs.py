"""docs/extending.md runs: its blocks in order, in one folder and one namespace, as a reader
would (a block starting ``# file: NAME`` is written to that file; a Python block followed by
"prints" and a plain block must print exactly that; a block starting ``# example: PATH`` must
be that file of the repository, as it is)."""

from __future__ import annotations

import contextlib
import io
import re
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "extending.md"
BLOCK = re.compile(r"```(\w*)\n(.*?)```(?:\s*prints\s*```\n(.*?)```)?", re.S)


def test_extending_walkthrough_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))
    before = set(sys.modules)
    namespace: dict[str, object] = {"__name__": "__docs__"}
    ran = written = shown = 0
    try:
        for lang, code, expected in BLOCK.findall(DOC.read_text()):
            first, _, rest = code.partition("\n")
            if first.startswith("# example: "):  # a file of examples/, shown as it is
                path = DOC.parents[1] / first[len("# example: "):].strip()
                assert rest == path.read_text(), f"{path} differs from its block in the docs"
                shown += 1
            elif first.startswith("# file: "):
                (tmp_path / first[len("# file: "):].strip()).write_text(rest)
                written += 1
            elif lang == "python":
                out = io.StringIO()
                with contextlib.redirect_stdout(out):
                    exec(compile(code, f"extending.md#{ran}", "exec"), namespace)
                if expected:
                    assert out.getvalue() == expected, out.getvalue()
                ran += 1
    finally:
        for name in set(sys.modules) - before:
            if name.startswith("mylab_"):
                del sys.modules[name]
    assert (written, ran, shown) == (7, 7, 3)

"""docs/make_lqr_step.py still runs and draws the Fig. 3 step response."""

from __future__ import annotations

import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_docs_script_writes_the_png(tmp_path):
    script = runpy.run_path(str(ROOT / "docs" / "make_lqr_step.py"))
    out = script["main"](tmp_path / "lqr_step.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000

"""Shared fixtures of the trace-tool tests: the hand-made trace, a synthetic run, the CLI."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture
def small_trace() -> Path:
    """tests/trace/data/small_trace.jsonl: 3 nodes, 13 tx, 26 rx, 3 drops (see test_summary)."""
    return DATA / "small_trace.jsonl"


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A synthetic 4-node, 60 s run folder with trace, states and estimates."""
    from acomms_sim.trace.synth import synthetic_run

    return synthetic_run(tmp_path_factory.mktemp("demo") / "run", duration=60.0,
                         drift_last=5.0)


@pytest.fixture(scope="session")
def cli():
    """(runner, app) with every command registered."""
    from typer.testing import CliRunner

    from acomms_sim.cli import animate as _animate  # noqa: F401
    from acomms_sim.cli.app import _register, app

    _register()
    return CliRunner(), app

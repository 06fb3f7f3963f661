"""What the analysis tests share: one paper-fig6 run's output folder (read only)."""

from __future__ import annotations

import pytest

import acomms_sim


@pytest.fixture(scope="session")
def fig6_run(tmp_path_factory):
    """paper-fig6 for 120 s, every output written (the plots' tests read it, never write)."""
    out = tmp_path_factory.mktemp("fig6")
    with pytest.warns(UserWarning, match="after the run ends"):  # auv2's silence, at 200 s
        acomms_sim.run(acomms_sim.load_scenario("paper-fig6", ["duration=120"]), out)
    return out

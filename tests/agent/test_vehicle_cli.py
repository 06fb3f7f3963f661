"""``acomms-sim vehicle info``."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from acomms_sim.cli.app import _register, app

_register()
runner = CliRunner()


@pytest.fixture(scope="module")
def info_json():
    res = runner.invoke(app, ["vehicle", "info", "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_json_has_the_contract_keys(info_json):
    assert set(info_json["top_speed_mps"]) == {"surge", "sway", "heave"}
    assert info_json["top_speed_mps"]["surge"] == pytest.approx(1.096, abs=0.001)
    assert 15 <= info_json["settling_time_s"] <= 25
    assert len(info_json["poles"]) == 12


def test_table_output():
    res = runner.invoke(app, ["vehicle", "info"])
    assert res.exit_code == 0, res.output
    for word in ("surge", "sway", "heave", "settling", "poles", "122.5"):
        assert word in res.stdout


def test_set_without_a_scenario_is_bad_input():
    res = runner.invoke(app, ["vehicle", "info", "--set", "vehicle.mass_kg=30"])
    assert res.exit_code == 2

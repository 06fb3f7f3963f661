"""`plot`, `dropouts` and random outage generators."""

from __future__ import annotations

import math

import numpy as np
from typer.testing import CliRunner

from acomms_sim.cli.app import _register, app
from acomms_sim.scenario import load_scenario
from acomms_sim.scenario.build import expand_outages

_register()
runner = CliRunner()


def test_dropouts_table_lists_the_resolved_windows():
    res = runner.invoke(app, ["dropouts", "paper-fig9"])
    assert res.exit_code == 0, res.output
    lines = res.output.strip().splitlines()
    assert lines[0].split("\t") == ["node", "mode", "start", "end", "length"]
    assert [line.split("\t") for line in lines[1:]] == [
        ["auv1", "tx", "50", "300", "250"], ["auv2", "tx", "100", "end", "300"],
        ["auv3", "tx", "200", "end", "200"], ["auv4", "tx", "300", "end", "100"]]


def test_dropouts_png_and_bad_folder(tmp_path):
    out = tmp_path / "d.png"
    assert runner.invoke(app, ["dropouts", "paper-fig6", "-o", str(out)]).exit_code == 0
    assert out.stat().st_size > 10_000
    res = runner.invoke(app, ["dropouts", "paper-fig6", "-o", str(tmp_path / "no" / "d.png")])
    assert res.exit_code == 2 and "no such folder" in res.output


def test_outages_expand_into_exponential_windows():
    # each node alternates talking ~Exp(mean 50 s) and silent ~Exp(mean 20 s) over 200,000 s:
    # about 200000 / 70 = 2857 silences per node; their mean length is 20 s within 3 SE
    s = load_scenario("aloha-ring", ["duration=80000", "comms.message_encoding=float64",
                                     "comms.outages=[{nodes: [auv1, auv2], mean_on_s: 50, "
                                     "mean_off_s: 20, mode: both}]"])
    r = expand_outages(s)
    assert r.comms.outages == [] and expand_outages(s) == r  # deterministic from the seed
    w = r.comms.dropouts
    assert {d.node for d in w} == {"auv1", "auv2"} and {d.mode for d in w} == {"both"}
    lengths = np.array([d.end - d.start for d in w if d.end < 80000])
    assert abs(lengths.mean() - 20.0) < 3 * 20.0 / math.sqrt(len(lengths))
    # windows of one node never overlap, and stay inside the run
    for node in ("auv1", "auv2"):
        mine = sorted((d.start, d.end) for d in w if d.node == node)
        assert all(a[1] <= b[0] for a, b in zip(mine, mine[1:], strict=False))
        assert mine[-1][1] <= 80000


def test_run_writes_plots_and_plot_redraws_them(tmp_path):
    out = tmp_path / "run"
    res = runner.invoke(app, ["run", "paper-fig4", "-o", str(out), "--duration", "30", "-q"])
    assert res.exit_code == 0, res.output
    for name in ("trajectories.png", "errors.png", "comms.png"):
        assert (out / name).stat().st_size > 20_000
    res = runner.invoke(app, ["plot", str(out), "-o", str(tmp_path / "again")])
    assert res.exit_code == 0 and (tmp_path / "again" / "trajectories.png").is_file()
    assert runner.invoke(app, ["plot", str(tmp_path)]).exit_code == 2
    out2 = tmp_path / "noplots"
    assert runner.invoke(app, ["run", "tdma-ring", "-o", str(out2), "--duration", "4",
                               "--no-plots", "-q"]).exit_code == 0
    assert not list(out2.glob("*.png"))

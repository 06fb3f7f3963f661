"""Plug-ins without editing the package: a loss model, a MAC and a strategy named as
``module:attr`` from a module on a temporary path, and the same registered as entry points by
a tiny distribution in a temporary site directory; each runs a short scenario whose outcome is
worked out by hand. Bad names and bad parameters are located errors, exit 2, no traceback."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import acomms_sim
from acomms_sim.scenario import ScenarioError, dump_resolved, load
from acomms_sim.scenario.plugins import available, resolve

ROOT = Path(__file__).resolve().parents[2]

PLUGIN = '''\
"""A test plug-in module: a loss model, a MAC and a strategy."""
from pydantic import BaseModel, ConfigDict, Field

from acomms_sim.agent.behaviour.base import Behaviour
from acomms_sim.agent.formation import assign_slots
from acomms_sim.link.loss.base import Verdict

CALLS = []


class EveryOther:
    """Loses every other reception on its link, the first one included (or not)."""

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        first_lost: bool = True
        cause: str = "random_loss"

    def __init__(self, params, rng):
        self.lost, self.cause = params.first_lost, params.cause

    def evaluate(self, dist_m):
        verdict = Verdict(self.cause if self.lost else None)
        self.lost = not self.lost
        return verdict


class Late:
    """Sends each packet delay_s after the modem asks."""

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        delay_s: float = Field(gt=0, le=10)

    def __init__(self, params, context):
        self.delay_s = params.delay_s

    def next_tx_time(self, node_index, now, airtime_s):
        return now + self.delay_s


def counted_assignment(positions, target, radius, **options):
    CALLS.append(len(positions))
    return assign_slots(positions, target, radius, **options)


class Idle(Behaviour):
    """An agent that decides nothing: its vehicle holds its start."""


NOT_A_MODEL = 42
'''

HEAD = """\
version: 1
name: t
duration: 10
agents:
  count: 3
  vehicle: static
comms:
  byte_rate: 100
  broadcast_period: 1.0
  broadcast_phase: 0.0
  collisions: false
  half_duplex: false
"""


def _module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str) -> Path:
    site = tmp_path / "site"
    site.mkdir(exist_ok=True)
    (site / f"{name}.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, name, raising=False)
    importlib.invalidate_caches()
    return site


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


def _errors(path: Path) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load(path)
    return [str(i) for i in info.value.issues]


def test_a_loss_model_named_module_attr_runs(tmp_path, monkeypatch):
    # 3 static nodes, one packet each per second at t = 0..9: 10 receptions per directed link,
    # nothing else loses (no collisions, full duplex); EveryOther loses receptions 1, 3, ..., 9
    # of each of the 6 links: 30 lost (random_loss), 30 delivered.
    _module(tmp_path, monkeypatch, "pl_loss")
    p = _write(tmp_path, HEAD + '  loss: {kind: "pl_loss:EveryOther"}\n')
    res = acomms_sim.run(load(p).scenario)
    c = res.metrics["comms"]
    assert c["packets_sent"] == 30 and c["receptions"] == 60
    assert c["delivered"] == 30 and c["lost_by_cause"] == {"random_loss": 30}
    rx = res.trace().query("ev == 'rx'")
    first = rx.sort_values("t").groupby(["src", "dst"]).head(1)
    assert (first["outcome"] == "lost").all()  # first_lost: true on every link
    # parameters reach the model: first_lost false delivers the first of each link
    p = _write(tmp_path, HEAD + '  loss: {kind: "pl_loss:EveryOther", first_lost: false, '
               'cause: burst_loss}\n')
    c = acomms_sim.run(load(p).scenario).metrics["comms"]
    assert c["delivered"] == 30 and c["lost_by_cause"] == {"burst_loss": 30}


def test_a_mac_named_module_attr_delays_every_transmission(tmp_path, monkeypatch):
    _module(tmp_path, monkeypatch, "pl_mac")
    p = _write(tmp_path, HEAD + '  mac: {kind: "pl_mac:Late", delay_s: 0.25}\n')
    tx = acomms_sim.run(load(p).scenario).trace().query("ev == 'tx'")
    assert len(tx) == 30
    assert (tx["t"] - tx["t_gen"]).round(9).eq(0.25).all()  # generated at k s, sent at k + 0.25


def test_a_strategy_named_module_attr_equals_the_built_in_it_wraps(tmp_path, monkeypatch):
    site = _module(tmp_path, monkeypatch, "pl_strategy")
    base = {"version": 1, "name": "t", "seed": 3, "duration": 10.0, "agents": {"count": 3},
            "target": {"start": [0, 0, -10], "motion": {"kind": "segments", "segments": [
                {"duration": 10.0, "speed": 0.3, "heading_deg": 90.0}]}},
            "comms": {"broadcast_phase": "random", "header_bytes": 12}}
    runs = {}
    for name in ("assignment", "pl_strategy:counted_assignment"):
        p = tmp_path / f"{name.replace(':', '_')}.yaml"
        p.write_text(json.dumps({**base, "formation": {"strategy": name}}))
        runs[name] = acomms_sim.run(load(p).scenario, tmp_path / name.replace(":", "_"))
    mod = sys.modules["pl_strategy"]
    assert mod.CALLS == [3] * 33  # three agents plan at t = 0, 1, ..., 10 s
    a, b = ((r.out / "trace.jsonl").read_bytes().split(b"\n", 1)[1] for r in runs.values())
    assert a == b  # the same function: the same packets, byte for byte after the header
    resolved = (runs["pl_strategy:counted_assignment"].out / "scenario.resolved.yaml").read_text()
    assert resolved.startswith("# plug-in formation.strategy: pl_strategy:counted_assignment "
                               "from module pl_strategy (no distribution)\n")
    assert "strategy: pl_strategy:counted_assignment" in resolved
    assert str(site) in sys.path


@pytest.mark.parametrize(("snippet", "path", "needle"), [
    ('  loss: {kind: "nowhere_at_all:X"}\n', "comms.loss.kind",
     "cannot import 'nowhere_at_all'"),
    ('  loss: {kind: "pl_bad:Missing"}\n', "comms.loss.kind", "has no attribute 'Missing'"),
    ('  loss: {kind: "pl_bad:NOT_A_MODEL"}\n', "comms.loss.kind",
     "'pl_bad:NOT_A_MODEL' is not callable"),
    ('  loss: {kind: "pl_bad:Late"}\n', "comms.loss.kind", "has no method evaluate()"),
    ('  loss: {kind: "pl_bad:EveryOther", first_lost: maybe}\n', "comms.loss.first_lost",
     "is not true or false"),
    ('  loss: {kind: "pl_bad:EveryOther", frist_lost: true}\n', "comms.loss.frist_lost",
     "unknown key 'frist_lost'"),
    ('  mac: {kind: "pl_bad:Late", delay_s: 0}\n', "comms.mac.delay_s", "greater than 0"),
    ('  mac: {kind: "pl_bad:Late"}\n', "comms.mac.delay_s", "missing required key 'delay_s'"),
    ('  mac: {kind: wobbly}\n', "comms.mac.kind",
     "unknown kind 'wobbly' (expected one of: aloha, slotted_aloha, tdma, csma"),
    ('  loss: {kind: bernouli}\n', "comms.loss.kind", "did you mean 'bernoulli'?"),
    ('  phy: {path_loss: "pl_bad:NOT_A_MODEL"}\n', "comms.phy.path_loss", "is not callable"),
])
def test_bad_plugins_are_located_errors(tmp_path, monkeypatch, snippet, path, needle):
    _module(tmp_path, monkeypatch, "pl_bad")
    lines = _errors(_write(tmp_path, HEAD + snippet))
    assert any(f": {path}: " in line and needle in line for line in lines), lines
    assert all(line.startswith(str(tmp_path / "s.yaml") + ":13:") for line in lines), lines


def test_a_bad_plugin_is_exit_2_without_a_traceback(tmp_path):
    p = _write(tmp_path, HEAD + '  loss: {kind: "nowhere_at_all:X"}\n')
    out = subprocess.run([sys.executable, "-m", "acomms_sim", "validate", str(p)],
                         capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 2
    assert "Traceback" not in out.stderr + out.stdout
    assert f"{p}:13:16: comms.loss.kind: cannot import 'nowhere_at_all'" in out.stderr + out.stdout


# --- entry points of an installed distribution ---------------------------------------------
def _distribution(tmp_path: Path) -> Path:
    """A tiny distribution "mylab-acomms" 0.3 installed into a site directory: its module and
    its .dist-info (METADATA, entry_points.txt, top_level.txt), as pip would leave them."""
    site = tmp_path / "dist-site"
    site.mkdir()
    (site / "mylab_acomms.py").write_text(PLUGIN)
    info = site / "mylab_acomms-0.3.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mylab-acomms\nVersion: 0.3\n")
    (info / "top_level.txt").write_text("mylab_acomms\n")
    (info / "entry_points.txt").write_text(textwrap.dedent("""\
        [acomms_sim.loss_models]
        every_other = mylab_acomms:EveryOther
        [acomms_sim.macs]
        late = mylab_acomms:Late
        [acomms_sim.strategies]
        counted = mylab_acomms:counted_assignment
        [acomms_sim.agents]
        idle = mylab_acomms:Idle
        """))
    return site


def test_entry_points_of_an_installed_distribution_run_a_scenario(tmp_path, monkeypatch):
    site = _distribution(tmp_path)
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "mylab_acomms", raising=False)
    importlib.invalidate_caches()
    listing = available()
    assert "mylab_acomms" not in sys.modules  # listing imports nothing
    assert {"name": "every_other", "origin": "mylab-acomms", "version": "0.3",
            "value": "mylab_acomms:EveryOther"} in listing["loss"]
    assert [r["name"] for r in listing["mac"]][-1] == "late"
    p = _write(tmp_path, HEAD + "  loss: {kind: every_other}\n  mac: {kind: late, delay_s: 0.5}\n")
    res = acomms_sim.run(load(p).scenario, tmp_path / "run")
    c = res.metrics["comms"]
    assert c["delivered"] == 30 and c["lost_by_cause"] == {"random_loss": 30}
    tx = res.trace().query("ev == 'tx'")
    assert (tx["t"] - tx["t_gen"]).round(9).eq(0.5).all()
    head = (res.out / "scenario.resolved.yaml").read_text().splitlines()[:2]
    assert head == ["# plug-in comms.loss.0.kind: every_other from distribution mylab-acomms 0.3",
                    "# plug-in comms.mac.kind: late from distribution mylab-acomms 0.3"]
    assert resolve("strategy", "counted").origin == "mylab-acomms"
    assert resolve("agent", "idle").origin == "mylab-acomms"
    # the resolved scenario loads back (the plug-in lines are comments)
    again = load(res.out / "scenario.resolved.yaml").scenario
    assert dump_resolved(again) == (res.out / "scenario.resolved.yaml").read_text()


def test_plugins_command_lists_names_and_origins(tmp_path):
    site = _distribution(tmp_path)
    env = {"PYTHONPATH": f"{ROOT}:{site}", "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-m", "acomms_sim", "plugins", "--json"],
                         capture_output=True, text=True, check=True, env=env).stdout
    listing = json.loads(out)
    assert set(listing) == {"strategy", "loss", "mac", "path_loss", "noise", "agent",
                            "motion_model", "encoding", "traffic"}
    assert listing["agent"] == [
        {"name": "paper", "origin": "built-in", "version": None, "value": None},
        {"name": "idle", "origin": "mylab-acomms", "version": "0.3", "value": "mylab_acomms:Idle"}]
    assert {"name": "tdma", "origin": "built-in", "version": None, "value": None} in listing["mac"]
    assert {"name": "counted", "origin": "mylab-acomms", "version": "0.3",
            "value": "mylab_acomms:counted_assignment"} in listing["strategy"]
    text = subprocess.run([sys.executable, "-m", "acomms_sim", "plugins"], capture_output=True,
                          text=True, check=True, env=env).stdout
    assert "  late                 mylab-acomms 0.3  (mylab_acomms:Late)" in text
    assert "  bernoulli            built-in" in text


def test_nothing_in_a_run_folder_causes_an_import(tmp_path, monkeypatch):
    # a trace read back and its summary name plug-ins only as text
    _module(tmp_path, monkeypatch, "pl_trace")
    p = _write(tmp_path, HEAD + '  loss: {kind: "pl_trace:EveryOther"}\n')
    out = acomms_sim.run(load(p).scenario, tmp_path / "run").out
    code = ("import sys, acomms_sim.trace as t\n"
            f"t.read({str(out)!r}); t.summary({str(out)!r})\n"
            "print('pl_trace' in sys.modules)")
    env = {"PYTHONPATH": f"{ROOT}:{tmp_path / 'site'}", "PATH": "/usr/bin:/bin"}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)
    assert res.stdout.strip() == "False"


def test_the_built_in_names_are_the_registries():
    from acomms_sim.agent.formation import STRATEGIES
    from acomms_sim.scenario.build import (
        BEHAVIOURS,
        LOSS_MODELS,
        MACS,
        MOTION_MODELS,
        NOISE,
        PATH_LOSS,
    )
    from acomms_sim.scenario.plugins import KINDS

    for kind, registry in (("strategy", STRATEGIES), ("loss", LOSS_MODELS), ("mac", MACS),
                           ("path_loss", PATH_LOSS), ("noise", NOISE),
                           ("agent", BEHAVIOURS), ("motion_model", MOTION_MODELS)):
        assert list(KINDS[kind].names) == list(registry), kind
        assert all(resolve(kind, n).obj is registry[n] for n in registry)

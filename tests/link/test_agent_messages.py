"""Agents and user messages: a behaviour's ``ctx.send`` of a kind of ``messages:`` goes through
the node's endpoint (its queue, its ARQ), and what another agent receives reaches its
behaviour's ``on_message`` with the decoded, quantised fields."""

from __future__ import annotations

import importlib
import sys

import pytest

from acomms_sim.scenario import load_scenario
from acomms_sim.scenario.build import build_world
from acomms_sim.trace.sinks import MemorySink

BEHAVIOUR = '''\
"""A behaviour that reports its depth to auv2 once, at t = 1 s."""
from acomms_sim.agent.behaviour.base import Behaviour

GOT = []


class Reporter(Behaviour):
    def run(self, ctx):
        yield ctx.sleep(1.0)
        if ctx.id == "auv1":
            ctx.send("depth", {"z": 12.34}, dst="auv2")
        yield ctx.sleep(5.0)
        GOT.extend((ctx.id, r.kind, r.src, dict(r.fields), r.t_sent) for r in ctx.take_inbox()
                   if r.kind != "position")
'''

SCENARIO = """\
version: 1
name: talk
duration: 8
agents:
  count: 2
  behaviour: "pl_talk:Reporter"
comms:
  broadcast_period: 100
  broadcast_phase: 50
messages:
  - name: depth
    fields: [{name: z, min: 0, max: 100, resolution: 0.1}]
    from: auv1
    on_demand: true
    ack: true
    dst: auv2
"""


def test_a_behaviour_sends_and_receives_user_messages(tmp_path, monkeypatch):
    (tmp_path / "pl_talk.py").write_text(BEHAVIOUR)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "pl_talk", raising=False)
    importlib.invalidate_caches()
    p = tmp_path / "s.yaml"
    p.write_text(SCENARIO)
    w = build_world(load_scenario(p))
    sink = MemorySink()
    w.hooks.subscribe(sink)
    w.run()
    import pl_talk

    assert pl_talk.GOT == [("auv2", "depth", "auv1", {"z": 12.3}, 1.0)]
    data = [r for r in sink.txs if r.msg == "depth"]
    assert [(r.src, r.dst, r.attempt) for r in data] == [("auv1", "auv2", 1)]
    assert [r.src for r in sink.txs if r.msg == "ack"] == ["auv2"]


def test_an_undeclared_kind_is_an_error_for_the_behaviour(tmp_path):
    from acomms_sim.link.messages import MessageError

    p = tmp_path / "s.yaml"
    p.write_text(SCENARIO.replace('  behaviour: "pl_talk:Reporter"\n', ""))
    w = build_world(load_scenario(p))
    with pytest.raises(MessageError, match="unknown message kind 'nope'"):
        w.fleet.contexts[0].send("nope", {})

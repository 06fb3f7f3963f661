"""The link graph: the scenario's directed links as a networkx DiGraph.

Lives here: ``link_graph`` (every ordered pair of nodes an edge, holding its loss model) and
``links_up`` (the subgraph of links the dropout schedule lets through at a time). Not here:
connectivity statistics from a trace (``analysis/trace_summary.py``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import networkx as nx

from acomms_sim.link.loss.base import LossModel
from acomms_sim.link.loss.schedule import DropoutSchedule


def link_graph(nodes: Sequence[str], losses: Mapping[tuple[str, str], LossModel],
               configs: Mapping[tuple[str, str], object] | None = None) -> nx.DiGraph:
    """A DiGraph with one edge per directed link; edge attributes ``loss`` (the model) and
    ``config`` (the scenario's loss settings for it, if given)."""
    g = nx.DiGraph()
    g.add_nodes_from(nodes)
    for (src, dst), model in losses.items():
        g.add_edge(src, dst, loss=model, config=(configs or {}).get((src, dst)))
    return g


def links_up(graph: nx.DiGraph, schedule: DropoutSchedule, t: float) -> nx.DiGraph:
    """The links on which a packet sent at ``t`` is not stopped by the schedule: the sender is
    not under a tx dropout, the receiver not under an rx dropout, the link not down."""
    up = nx.DiGraph()
    up.add_nodes_from(graph.nodes)
    for src, dst, data in graph.edges(data=True):
        if not (schedule.tx_blocked(src, t) or schedule.rx_blocked(dst, t, t)
                or schedule.link_blocked(src, dst, t, t)):
            up.add_edge(src, dst, **data)
    return up

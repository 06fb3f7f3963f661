"""Analysis of a run's outputs: run metrics, packet-trace figures, their cost, and plots.

Modules (imported on demand, so ``import acomms_sim`` stays light and never imports
matplotlib): ``metrics`` (the formation and estimation figures of metrics.json),
``trace_summary`` (per-link / per-node packet figures, AoI, connectivity; pure functions of
trace frames), ``impact`` (estimation error against age of information), ``trace_plots``
(timeline, link graph, impact plot and the replay animation; it imports matplotlib inside its
functions), ``plots`` (the run figures), ``plot_data`` (their data read a batch at a time and
thinned to what a figure shows).
"""

from __future__ import annotations

__all__: list[str] = []

"""What ranges from the comms buy the EKF bank: estimation and formation with and without them.

Run: ``python docs/ranging_study.py [--seeds N] [--duration S] [--model M] [--markdown]``

Two lossy variants of ``paper-fig4`` (three AUVs about a target at 0.5 m/s), both on TDMA slots
of 0.5 s (a cycle of 1.5 s; a slot holds a ping, its 0.1 s turnaround and the reply; a
position broadcast every 3 s leaves every other slot for a ping):

- ``noisy``: every position value a receiver reads carries 2 m of noise per axis
  (``payload_noise_var: 4``), an own-position broadcast every 3 s;
- ``sparse``: a position broadcast every 15 s only (``broadcast_period: 15``), exact.

and three ways of ranging, each with ``estimation.use_ranges: true``:

- ``none``: no ranges (the baseline);
- ``one_way``: synchronised clocks (``comms.clocks``: 0.1 ms offset and 1 ppm drift per node,
  standard deviations), a one-way range on every delivered packet;
- ``two_way``: pings (``comms.ranging.two_way``: each agent pings one of its two peers every
  3 s, in turn, turnaround 0.1 s), a range on each reply at its pinger.

each for both motion models (``closed_loop``, ``constant_velocity``).

Every ranging variant has 0.1 ms of jitter on each travel time (``travel_time_std_s``: 15 cm
one way, 11 cm two way). It prints, per variant and way, the mean over seeds of
``metrics.json``'s figures: the estimates' RMSE and mean NEES, the mean radial and largest-gap
errors, the time the formation was lost, and the ranges fused per agent-second. The table in
docs/agents.md ("What ranges buy") comes from this script.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

import acomms_sim

COMMON = ["comms.mac={kind: tdma, slot_s: 0.5}", "comms.broadcast_period=3"]
VARIANTS = {
    "noisy": ["comms.payload_noise_var=4"],
    "sparse": ["comms.broadcast_period=15"],
}
JITTER = "comms.ranging.travel_time_std_s=0.0001"
WAYS = {
    "none": [],
    "one_way": ["comms.clocks={offset_s_std: 0.0001, drift_ppm_std: 1}", JITTER,
                "estimation.use_ranges=true"],
    "two_way": ["comms.ranging.two_way={period_s: 3, turnaround_s: 0.1, phase: 0.0}",
                JITTER, "estimation.use_ranges=true"],
}
FIGURES = (("estimation", "position_rmse_m"), ("estimation", "nees_mean"),
           ("formation", "radial_error_mean_m"), ("formation", "gap_error_deg_mean"),
           ("formation", "lost_time_s"))


def one(variant: str, way: str, seed: int, duration: float,
        model: str = "closed_loop") -> dict[str, float]:
    """One run's figures, and the ranges its agents fused per agent and second."""
    sets = [*COMMON, *VARIANTS[variant], *WAYS[way], f"seed={seed}",
            f"estimation.motion_model={model}"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = acomms_sim.load_scenario("paper-fig4", sets, duration=duration)
    res = acomms_sim.run(s)
    # every delivered rx record with a range is one range fused by its receiver (all the
    # agents are vehicles, each with a filter of every other)
    trace = res.trace()
    fused = int(trace["range_m"].notna().sum()) if "range_m" in trace.columns else 0
    # (formation figures are taken after the first 60 s: none in a shorter run, NaN here)
    out = {f"{sec}.{key}": float("nan") if res.metrics[sec][key] is None
           else float(res.metrics[sec][key]) for sec, key in FIGURES}
    out["ranges_per_agent_s"] = fused / (len(s.agents.ids()) * s.duration)
    return out


MODELS = ("closed_loop", "constant_velocity")


def study(seeds: int = 3, duration: float = 400.0, models: tuple[str, ...] = MODELS
          ) -> dict[tuple[str, str, str], dict[str, float]]:
    """Mean figures over ``seeds`` seeds (1, 2, ...) per (motion model, variant, way)."""
    table = {}
    for model in models:
        for variant in VARIANTS:
            for way in WAYS:
                runs = [one(variant, way, seed, duration, model) for seed in range(1, seeds + 1)]
                table[model, variant, way] = {k: float(np.mean([r[k] for r in runs]))
                                              for k in runs[0]}
    return table


def markdown(table: dict[tuple[str, str, str], dict[str, float]]) -> str:
    lines = ["| motion model | variant | ranges | position RMSE (m) | NEES | radial error (m) | "
             "largest-gap error (deg) | lost (s) | ranges / agent / s |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (model, variant, way), r in table.items():
        lines.append(
            f"| {model} | {variant} | {way} | {r['estimation.position_rmse_m']:.2f} | "
            f"{r['estimation.nees_mean']:.2f} | {r['formation.radial_error_mean_m']:.3f} | "
            f"{r['formation.gap_error_deg_mean']:.2f} | {r['formation.lost_time_s']:.0f} | "
            f"{r['ranges_per_agent_s']:.2f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--duration", type=float, default=400.0)
    ap.add_argument("--model", choices=MODELS, action="append",
                    help="a motion model (repeatable; default both)")
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    table = study(a.seeds, a.duration, tuple(a.model or MODELS))
    if a.markdown:
        print(markdown(table))
    else:
        for key, r in table.items():
            print(*key, " ".join(f"{k}={v:.3g}" for k, v in r.items()))


if __name__ == "__main__":
    main()

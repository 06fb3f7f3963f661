"""Reproduce the paper's Figs. 3-9: run each bundled paper scenario and keep its figures.

Run: ``python docs/make_paper_figures.py [--out docs/figures/paper] [--duration S] [--jobs N]``

For each bundled paper scenario (paper-fig3 .. paper-fig9 and their variants, such as
paper-fig5-fast) it runs the scenario into a temporary folder, copies
``trajectories.png`` (for the one-vehicle LQR step, ``states.png``) to ``OUT/<name>.png`` and
``errors.png`` to ``OUT/<name>-errors.png``, and prints one markdown table row of metrics per
scenario (the table in docs/paper-figures.md). ``--duration`` shortens every run (the tests use
it); the published figures are made without it. ``--jobs N`` runs N scenarios at a time, each
in a process of its own (the same figures and rows, in the same order: each run depends only
on its scenario and seed).
"""

from __future__ import annotations

import argparse
import multiprocessing
import shutil
import tempfile
import warnings
from concurrent.futures import ProcessPoolExecutor
from itertools import repeat
from pathlib import Path

import acomms_sim
from acomms_sim.analysis.plots import plot_run
from acomms_sim.scenario.load import bundled_scenarios

NAMES = sorted((n for n in bundled_scenarios() if n.startswith("paper-fig")),
               key=lambda n: (int(n[9:].split("-")[0]), n))
"""Every bundled paper scenario: paper-fig3 .. paper-fig9, each followed by its variants
(paper-fig4-fast, ...)."""


def row(name: str, m: dict) -> str:
    f = m["formation"] or {}
    e = m["estimation"] or {}

    def n(x: float | None, fmt: str = ".2f") -> str:
        return "-" if x is None else format(x, fmt)

    lost = f"yes ({f['lost_time_s']:.0f} s)" if f.get("lost") else "no"
    return (f"| {name} | {n(f.get('radial_error_mean_m'))} | "
            f"{n(f.get('spacing_error_mean_deg'), '.1f')} | {lost} | {f.get('collisions', '-')} | "
            f"{n(f.get('agreement_fraction'))} | {n(e.get('position_rmse_m'), '.1f')} | "
            f"{n(m['comms']['pdr']) if m['comms']['receptions'] else '-'} |")


def make(name: str, duration: float | None, out: Path) -> str:
    """Run the bundled scenario ``name`` (shortened to ``duration`` s, if given), copy its
    figures to ``out`` and return its table row."""
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_dir = Path(tmp) / name
        s = acomms_sim.load_scenario(name, duration=duration)
        res = acomms_sim.run(s, run_dir)
        plot_run(run_dir)
        main_figure = "states.png" if (run_dir / "states.png").is_file() else \
            "trajectories.png"  # one vehicle (Fig. 3): the states against time
        shutil.copy(run_dir / main_figure, out / f"{name}.png")
        if (run_dir / "errors.png").is_file():
            shutil.copy(run_dir / "errors.png", out / f"{name}-errors.png")
        return row(name, res.metrics)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "figures" / "paper",
                    help="folder for the PNGs (default: docs/figures/paper, the published ones)")
    ap.add_argument("--duration", type=float, default=None,
                    help="shorten every run to this many simulated seconds (default: each "
                    "scenario's own)")
    ap.add_argument("--jobs", type=int, default=1,
                    help="scenarios run at a time, each in its own process (default 1)")
    ap.add_argument("names", nargs="*", default=NAMES,
                    help="bundled scenarios to run (default: every paper-fig scenario)")
    args = ap.parse_args()
    if args.jobs < 1:
        ap.error(f"--jobs must be at least 1, got {args.jobs}")
    args.out.mkdir(parents=True, exist_ok=True)
    print("| scenario | radial error (m) | spacing error (deg) | lost | collisions | "
          "agreement | estimation RMSE (m) | PDR |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |", flush=True)
    if args.jobs == 1:
        for name in args.names:
            print(make(name, args.duration, args.out), flush=True)
        return
    # fresh interpreters (spawn), not forks of this one: nothing shared but the arguments
    with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        for line in pool.map(make, args.names, repeat(args.duration), repeat(args.out)):
            print(line, flush=True)  # in the order of the names, as each is ready


if __name__ == "__main__":
    main()

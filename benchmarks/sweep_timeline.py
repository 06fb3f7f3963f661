"""Where one ``acomms-sim sweep`` command's time goes: a timeline of its processes.

Run: ``python benchmarks/sweep_timeline.py [--workers 2] [--duration 20] [--base paper-fig5]
[--against DIR]``

Runs the sweep of ``bench_sweep.py`` (40 runs) once, as a user would (``python -m acomms_sim
sweep FILE --out DIR --workers N``), with a ``sitecustomize`` module on ``PYTHONPATH`` that
every Python process of the command loads at start: the command, the workers' fork server,
multiprocessing's resource tracker and each worker (a fork of the server). Nothing of
acomms_sim is changed: the tracer appends a line to a log (wall clock, process, that process's
CPU seconds so far) when an interpreter starts, when a process is forked, when some modules
are imported (begin and end), on entry and exit of the sweep's functions (``run_sweep``,
``_local_cluster``, ``_check_on``, ``_run_sweep``, ``_write_results``, ``run_one`` ...) and at
exit. It then prints the events in order, seconds since the command started, with each
process's CPU, and a summary: when the fork server was spawned and finished its imports, when
the cluster was up, the validation, the first and last runs, each worker's first run against
its others, and the CPU of each process before, during and after the runs.

The tracer costs a few milliseconds; the timings are one command's, under whatever load the
machine has (printed). ``--against DIR`` traces DIR's checkout instead of this one.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sweep import HERE, sweep_file  # noqa: E402

TRACER = r'''
import os, sys, time
_log_path = os.environ.get("ACOMMS_TIMELINE")
if _log_path:
    import atexit, functools, importlib.abc

    def _log(event):
        with open(_log_path, "a", encoding="utf-8") as fh:
            fh.write(f"{time.time():.4f} {os.getpid()} {time.process_time():.3f} {event}\n")

    _log("start " + ("server" if "forkserver" in " ".join(sys.orig_argv) else
                     "tracker" if "resource_tracker" in " ".join(sys.orig_argv) else "main"))
    atexit.register(lambda: _log("atexit"))
    os.register_at_fork(after_in_child=lambda: _log("forked"))
    _WATCH = {"typer", "pydantic", "numpy", "scipy", "pandas", "pyarrow", "distributed",
              "acomms_sim.sweep", "acomms_sim.runner", "acomms_sim.scenario.load",
              "acomms_sim.scenario.build", "filterpy", "numba", "scipy.stats",
              "acomms_sim.cli.sweep", "rich.progress"}
    _WRAP = {"acomms_sim.sweep": ("run_sweep", "read_sweep", "load_sweep", "_local_cluster",
                                  "_check_on", "check_runs", "_run_sweep", "_write_results",
                                  "run_one"),
             "acomms_sim.worker_server": ("start_worker_server",)}

    def _wrap(module, name):
        fn = getattr(module, name, None)
        if fn is None:
            return

        @functools.wraps(fn)
        def traced(*a, **k):
            _log("enter " + name)
            try:
                return fn(*a, **k)
            finally:
                _log("exit " + name)

        setattr(module, name, traced)

    class _Finder(importlib.abc.MetaPathFinder):
        def find_spec(self, fullname, path, target=None):
            if fullname not in _WATCH and fullname not in _WRAP:
                return None
            for finder in sys.meta_path:
                if finder is not self and hasattr(finder, "find_spec"):
                    spec = finder.find_spec(fullname, path, target)
                    if spec is not None:
                        break
            else:
                return None
            loader, run = spec.loader, spec.loader.exec_module

            def exec_module(module):
                _log("import " + fullname)
                run(module)
                _log("imported " + fullname)
                for name in _WRAP.get(fullname, ()):
                    _wrap(module, name)

            loader.exec_module = exec_module
            return spec

    sys.meta_path.insert(0, _Finder())
'''


def trace(path: Path, out: Path, workers: int, root: Path, tracer_dir: Path
          ) -> tuple[float, list[tuple[float, int, float, str]]]:
    """Run the command once with the tracer; its wall time and the log's events."""
    log = tracer_dir / "timeline.log"
    log.unlink(missing_ok=True)
    env = {**os.environ, "ACOMMS_TIMELINE": str(log), "PYTHONPATH": os.pathsep.join(
        [str(tracer_dir), str(root), os.environ.get("PYTHONPATH", "")])}
    t0 = time.time()
    subprocess.run([sys.executable, "-m", "acomms_sim", "sweep", str(path), "--out", str(out),
                    "--workers", str(workers)], check=True, env=env, stdout=subprocess.DEVNULL)
    wall = time.time() - t0
    time.sleep(0.5)  # the fork server and the resource tracker exit after the command
    events = []
    for line in log.read_text(encoding="utf-8").splitlines():
        t, pid, cpu, event = line.split(" ", 3)
        events.append((float(t) - t0, int(pid), float(cpu), event))
    return wall, sorted(events)


def summary(wall: float, events: list[tuple[float, int, float, str]]) -> list[str]:
    """The timeline's landmarks and each process's CPU, as lines."""
    role: dict[int, str] = {}
    n_workers = 0
    for _, pid, _, ev in events:
        if ev.startswith("start "):
            role[pid] = ev.split()[1]
        elif ev == "forked" and pid not in role:
            n_workers += 1
            role[pid] = f"worker{n_workers}"
    main = next(p for p, r in role.items() if r == "main")

    def at(event: str, who: int | None = None, last: bool = False) -> tuple[float, float]:
        hits = [(t, c) for t, p, c, e in events if e == event and (who is None or p == who)]
        return hits[-1] if last else hits[0] if hits else (float("nan"), float("nan"))

    server = next((p for p, r in role.items() if r == "server"), None)
    out = [f"command: {wall:.2f} s wall"]
    rows = [("main: interpreter up", at("start main", main)),
            ("main: fork server asked for", at("exit start_worker_server", main)),
            ("main: acomms_sim.sweep imported", at("imported acomms_sim.sweep", main)),
            ("main: distributed imported", at("imported distributed", main)),
            ("main: cluster up", at("exit _local_cluster", main)),
            ("main: validation on the workers done", at("exit _check_on", main)),
            ("main: results written", at("exit _write_results", main)),
            ("main: exit", at("atexit", main))]
    first_fork = min((t for t, p, _, e in events if e == "forked" and role.get(p, "")
                      .startswith("worker")), default=float("inf"))
    ready = [(t, c) for t, p, c, e in events
             if p == server and e.startswith("imported ") and t < first_fork]
    if server is not None:
        rows[2:2] = [("server: interpreter up", at("start server", server)),
                     ("server: distributed imported", at("imported distributed", server)),
                     ("server: ready (its preload's last import done)",
                      ready[-1] if ready else (float("nan"), float("nan")))]
    for label, (t, c) in sorted(rows, key=lambda r: r[1][0]):
        out.append(f"  {t:6.2f} s  {label}  (that process's CPU so far {c:.2f} s)")
    for pid, r in sorted(role.items(), key=lambda x: x[1]):
        if not r.startswith("worker"):
            continue
        runs = [(t, c, e) for t, p, c, e in events if p == pid and e.endswith(" run_one")]
        enter = [x for x in runs if x[2] == "enter run_one"]
        leave = [x for x in runs if x[2] == "exit run_one"]
        forked = at("forked", pid)
        if not enter:
            out.append(f"  {r}: forked at {forked[0]:.2f} s, no runs")
            continue
        cpu = [b[1] - a[1] for a, b in zip(enter, leave, strict=False)]
        rest = statistics.mean(cpu[1:]) if len(cpu) > 1 else float("nan")
        out.append(f"  {r}: forked at {forked[0]:.2f} s; {len(enter)} runs from {enter[0][0]:.2f}"
                   f" to {leave[-1][0]:.2f} s; first run {cpu[0]:.3f} s CPU, the others "
                   f"{rest:.3f} s each; CPU before the first run {enter[0][1]:.2f} s, at its "
                   f"last run's end {leave[-1][1]:.2f} s")
    before = at("enter _run_sweep", main)[1]
    after = at("enter _write_results", main)[1]
    end = at("atexit", main)[1]
    out.append(f"  main CPU: {before:.2f} s before the runs, {after - before:.2f} s during them, "
               f"{end - after:.2f} s after")
    if server is not None and ready:
        out.append(f"  server CPU: {ready[-1][1]:.2f} s when ready, "
                   f"{at('atexit', server, last=True)[1]:.2f} s at exit")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="paper-fig5")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--against", type=Path, default=None, metavar="DIR")
    ap.add_argument("--events", action="store_true", help="print every event too")
    args = ap.parse_args()
    root = args.against.resolve() if args.against is not None else HERE
    print(f"{root}: {args.workers} worker(s), load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory(prefix="sweep-timeline-",
                                     ignore_cleanup_errors=True) as tmp:
        folder = Path(tmp)
        (folder / "sitecustomize.py").write_text(TRACER, encoding="utf-8")
        path = sweep_file(folder, args.base, args.duration)
        wall, events = trace(path, folder / "out", args.workers, root, folder)
    if args.events:
        for t, pid, cpu, ev in events:
            if not ev.endswith(" run_one"):
                print(f"{t:7.3f} {pid:>7d} cpu {cpu:6.3f}  {ev}")
    print("\n".join(summary(wall, events)))
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()

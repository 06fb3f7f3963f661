"""The typer application and the entry point; sub-command modules are attached here."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="acomms-sim",
    help=(
        "Discrete-event simulator of acoustic communication between cooperating AUVs.\n\n"
        "Run a scenario (a YAML file or a bundled name), then inspect its packet trace."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # markdown: a docstring's paragraphs are rewrapped to the terminal's width (the default
    # "rich" mode keeps each source line break, which wraps badly in a narrow terminal)
    rich_markup_mode="markdown",
)


def _register() -> None:
    # Imported for their side effect of adding commands to ``app``; each module owns its commands.
    from acomms_sim.cli import animate as _animate  # noqa: F401
    from acomms_sim.cli import dropouts as _dropouts  # noqa: F401
    from acomms_sim.cli import emulate as _emulate  # noqa: F401
    from acomms_sim.cli import modems as _modems  # noqa: F401
    from acomms_sim.cli import plugins as _plugins  # noqa: F401
    from acomms_sim.cli import run as _run  # noqa: F401
    from acomms_sim.cli import sweep as _sweep  # noqa: F401
    from acomms_sim.cli import trace as _trace  # noqa: F401
    from acomms_sim.cli import vehicle as _vehicle  # noqa: F401


def starts_local_workers(args: list[str]) -> bool:
    """Whether a command line (without the program's name) looks like ``sweep SWEEP`` on a
    local cluster: not ``sweep plot``, not ``--scheduler``, not ``--help``. A guess made before
    typer parses anything, for a head start only (the command decides again)."""
    if len(args) < 2 or args[0] != "sweep" or args[1] == "plot":
        return False
    return not any(a in ("--help", "--scheduler") or a.startswith("--scheduler=")
                   for a in args[1:])


def main() -> None:
    """Console-script entry point (``acomms-sim`` and ``python -m acomms_sim``).

    SIGINT and SIGTERM are handled from the first line: whenever they arrive the exit code is
    130 (CONTRACT.md), during start-up as during a run.

    ``acomms-sim sweep SWEEP`` on local workers starts their fork server before anything else
    (:func:`acomms_sim.worker_server.start_worker_server`), so that the seconds of imports the
    workers need run on another core while this process imports typer, pydantic and the
    scenario schema and validates the sweep. When a sweep ends, the objects alive are frozen
    out of the cyclic collector's reach (``gc.freeze``): the interpreter's last collections
    then do not walk the millions of objects that Dask, numpy, pandas and scipy made at import
    (about 0.5 s, a serial cost a second worker cannot share).
    """
    import os
    import sys

    # Arrow's allocations from the C heap, not its default pool (mimalloc), for this process
    # (and the sweep's workers): mimalloc keeps what the Parquet writer frees, some 25 MB more
    # resident memory at the peak of a 24-agent run (docs/performance.md, "Memory"). Read by
    # arrow when it loads, so set before anything imports pyarrow; a value already set wins.
    os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")

    from acomms_sim.cli.common import EXIT_INTERRUPTED, Interrupted, install_interrupt_handlers

    install_interrupt_handlers()
    sweep = sys.argv[1:2] == ["sweep"]
    try:
        if starts_local_workers(sys.argv[1:]):
            from acomms_sim.worker_server import start_worker_server

            start_worker_server()
        _register()
        app()
    except Interrupted as exc:
        print(f"interrupted ({exc})", file=sys.stderr)
        sys.exit(EXIT_INTERRUPTED)
    finally:
        if sweep:
            import gc

            gc.freeze()  # the process ends here (typer's app() exits): see above

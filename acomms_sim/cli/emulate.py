"""``acomms-sim emulate``: the link layer in real time, a UDP port per node for real programs."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Annotated, Any

import typer

from acomms_sim.cli.app import app
from acomms_sim.cli.common import (
    Progress,
    StopFlag,
    fail,
    is_terminal,
    print_warnings,
    user_errors,
)
from acomms_sim.cli.run import finish


@app.command("emulate")
def emulate_command(
    scenario: Annotated[str, typer.Argument(help="A scenario file, or a bundled scenario's "
                                                 "name (see `acomms-sim scenarios`).")],
    speedup: Annotated[float, typer.Option(help="Simulated seconds per wall second (1: real "
                                                "time).", min=0.001)] = 1.0,
    port_base: Annotated[int, typer.Option(
        "--port-base", help="UDP port of the first node on 127.0.0.1; the k-th node gets "
                            "PORT_BASE + k (0: free ports chosen by the system).")] = 47001,
    ports_file: Annotated[Path | None, typer.Option(
        "--ports-file", help='Where to write {"nodes": {"auv1": PORT, ...}} for the programs '
                             "(default: OUT/ports.json); removed when the emulator ends.")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Output folder "
                                             "(default: runs/<scenario name>-emulate).")
                   ] = None,
    seed: Annotated[int | None, typer.Option(help="Override the scenario's seed.")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="Override a key: --set comms.loss.p=0.2 (repeatable; VALUE is YAML).")
    ] = None,
    duration: Annotated[float | None, typer.Option(help="Override the duration (s).")] = None,
    broadcasts: Annotated[bool, typer.Option(
        "--broadcasts", help="Keep the scenario's own-position broadcasts as background "
                             "traffic (default: the programs are all the traffic).")] = False,
    wait_for: Annotated[str | None, typer.Option(
        "--wait-for", help="Hold simulated time at 0 until a program has said hello for each "
                           "of these nodes: 'all', or ids separated by commas.")] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite a non-empty output "
                                                        "folder.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No ports table, progress bar "
                                                              "or summary.")] = False,
) -> None:
    """Run a scenario's link layer in real time; each node is a UDP endpoint on 127.0.0.1.

    A datagram sent to a node's port is a packet from that node (its length plus
    comms.header_bytes go on air); every delivery at the node goes to the address that last
    sent to the port, as a JSON line and the payload (docs/emulation.md: the wire format;
    acomms_sim.emulate.Client in Python). The channel is a run's: airtime, queues,
    half-duplex, propagation delay, collisions, loss models, dropouts. Positions are the
    scenario's (static nodes, simulated vehicles) until a program reports its own.

    Writes trace.jsonl and metrics.json as `acomms-sim run` does, and emulation.json (the
    delivery lag, how far behind real time it fell). Exit codes: 0 done; 2 bad input; 130
    interrupted (Ctrl-C; what was emulated is flushed); 1 internal error.
    """
    from acomms_sim.emulate import EmulateError, emulate
    from acomms_sim.runner import OutputError
    from acomms_sim.scenario import load

    with user_errors():
        loaded = load(scenario, set_ or [], seed=seed, duration=duration)
    print_warnings(loaded.warnings)
    s = loaded.scenario
    ids = s.agents.ids()
    waits = (ids if wait_for == "all" else [n.strip() for n in wait_for.split(",") if n.strip()]
             if wait_for else None)
    from acomms_sim.scenario.schema import default_out_dir  # never outside runs/

    out_dir = out if out is not None else default_out_dir(f"{s.name}-emulate")
    progress = Progress(s.duration, enabled=not quiet and is_terminal())

    def ready(emu: Any) -> None:
        if quiet:
            return
        typer.echo(f"emulating {s.name} at {speedup:g}x real time for {s.duration:g} s "
                   "(Ctrl-C ends it)")
        for node, port in emu.ports.items():
            typer.echo(f"  {node}\t127.0.0.1:{port}")
        if emu.ports_file is not None:
            typer.echo(f"ports file: {emu.ports_file}")
        if emu.wait_for:
            typer.echo(f"waiting for a hello from {', '.join(emu.wait_for)}")
        sys.stdout.flush()

    def warn(text: str) -> None:
        typer.echo(f"warning: {text}", err=True)

    with StopFlag() as stop, user_errors(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            results = emulate(s, out_dir, speedup=speedup, port_base=port_base,
                              ports_file=ports_file, force=force, broadcasts=broadcasts,
                              wait_for=waits, should_stop=lambda: stop.set, on_progress=progress,
                              on_ready=ready, on_warning=warn)
        except (OutputError, EmulateError) as exc:
            raise fail(f"error: {exc}") from None
        finally:
            progress.close()
    m = results.metrics
    finish(m, out_dir, quiet)

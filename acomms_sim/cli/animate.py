"""``acomms-sim animate``: replay a run's formation with its packets as a GIF or MP4."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from acomms_sim.cli.app import app


@app.command("animate")
def animate_cmd(
    run: Annotated[Path, typer.Argument(help="A run's output folder (trace.jsonl and "
                                             "states.parquet).", show_default=False)],
    out: Annotated[Path, typer.Option("-o", "--output", help="replay.gif, or .mp4 (needs "
                                                             "ffmpeg).")],
    speed: Annotated[float, typer.Option("--speed", help="Simulated seconds per second of "
                                                         "video.", min=0.001)] = 10.0,
    fps: Annotated[int, typer.Option("--fps", help="Frames per second.", min=1)] = 10,
    t_from: Annotated[float | None, typer.Option("--from", help="s, replay from here.")] = None,
    t_to: Annotated[float | None, typer.Option("--to", help="s, replay up to here.")] = None,
) -> None:
    """Replay the formation with its packets, as a GIF or MP4.

    The formation moves as in states.parquet; links flash green when a packet is delivered
    and red when lost; silent agents are drawn hollow.
    """
    from acomms_sim.analysis.trace_plots import animate
    from acomms_sim.cli.trace import UserError, user_errors

    with user_errors():
        try:
            path = animate(run, out, speed=speed, fps=fps, t0=t_from, t1=t_to)
        except ValueError as err:
            raise UserError(str(err)) from None
    typer.echo(str(path))

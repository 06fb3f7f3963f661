"""``acomms-sim plugins [--json]``: every model name a scenario may use, per kind, and where
it comes from (``built-in`` or the installed distribution that registered it).

Reads the distributions' entry-point metadata only: listing imports no plug-in
(``acomms_sim.scenario.plugins.available``).
"""

from __future__ import annotations

import json
from typing import Annotated

import typer

from acomms_sim.cli.app import app


@app.command("plugins")
def plugins(
    as_json: Annotated[bool, typer.Option("--json", help="Print the listing as JSON: "
                                          "{kind: [{name, origin, version, value}, ...]}.")
                       ] = False,
) -> None:
    """List every model name per kind (strategy, loss, mac, path_loss, noise, encoding,
    traffic) with where it
    comes from: built-in, or the distribution whose entry point registered it. Any kind also
    takes MODULE:ATTR in a scenario (docs/extending.md)."""
    from acomms_sim.scenario.plugins import KINDS, available

    listing = available()
    if as_json:
        typer.echo(json.dumps(listing, indent=2))
        return
    for kind, rows in listing.items():
        k = KINDS[kind]
        group = f", entry points {k.group}" if k.group else ""
        typer.echo(f"{kind} ({k.key}{group}; or MODULE:ATTR)")
        for r in rows:
            where = r["origin"] if r["version"] is None else f"{r['origin']} {r['version']}"
            value = f"  ({r['value']})" if r["value"] else ""
            typer.echo(f"  {r['name']:<20} {where}{value}")

"""``acomms-sim trace ...``: packet-trace inspection commands.

Lives here: the typer commands ``summary``, ``list``, ``timeline``, ``graph``, ``export`` and
``impact`` and their text output (rich tables on a terminal, plain text, JSON, JSON lines or
CSV otherwise). Each command parses, calls :mod:`acomms_sim.trace` or :mod:`acomms_sim.analysis`
and writes; bad input (a missing file, a file that is not a trace, a bad filter value) is one
line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import contextlib
import csv
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any

import typer

from acomms_sim.cli.app import app
from acomms_sim.outdir import dumps_strict

trace_app = typer.Typer(help="Inspect a run's packet trace (trace.jsonl).", no_args_is_help=True)
app.add_typer(trace_app, name="trace")

RunArg = Annotated[Path, typer.Argument(help="A run's output folder, or its trace.jsonl.",
                                        show_default=False)]
Strict = Annotated[bool, typer.Option(
    "--strict", help="Exit 2 at the first record a well-formed trace does not have (out of "
                     "time order, a node id not in the header, an unknown ev, a reception "
                     "without an outcome); without it each kind is one warning with its line.")]
KPeriods = Annotated[float, typer.Option(
    "--k-periods", help="A node is disconnected after this many broadcast periods without a "
                        "delivered packet in or out.", min=0.0)]


class UserError(Exception):
    """Bad input from the user: printed as one line, exit code 2."""


@contextlib.contextmanager
def user_errors(strict: bool = False) -> Iterator[None]:
    """Turn bad-input exceptions into one line on stderr and exit 2; warnings into one line.

    With ``strict``, a record a well-formed trace does not have (``TraceIntegrityWarning``:
    out of time order, an unknown node id or ``ev``, a reception without an outcome) is an
    error too.
    """
    from acomms_sim.analysis.impact import RunFilesError
    from acomms_sim.trace import TraceError, TraceIntegrityWarning

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: Any = None, line: str | None = None) -> None:
        typer.echo(f"warning: {message}", err=True)

    with warnings.catch_warnings():
        warnings.showwarning = show
        if strict:
            warnings.simplefilter("error", TraceIntegrityWarning)
        try:
            yield
        except (UserError, TraceError, TraceIntegrityWarning, RunFilesError, FileNotFoundError,
                FileExistsError, NotADirectoryError, IsADirectoryError, PermissionError) as err:
            typer.echo(f"error: {err}", err=True)
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            raise typer.Exit(130) from None


def _console(width: int = 160) -> Any:
    from rich.console import Console

    if sys.stdout.isatty():
        return Console()
    return Console(file=sys.stdout, width=width, no_color=True, highlight=False,
                   soft_wrap=False)


def _fmt(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _fmt_counts(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items()) or "-"


def render_summary(s: dict[str, Any]) -> None:
    """Print a summary dict (:func:`acomms_sim.trace.summary`) as rich tables."""
    from rich.table import Table

    con = _console()
    title = f"{s.get('scenario') or 'trace'} (seed {s.get('seed')}, {s['duration_s']:g} s)"
    links = Table(title=f"Links of {title}", title_justify="left")
    for name, just in [("link", "left"), ("sent", "right"), ("receptions", "right"),
                       ("delivered", "right"), ("PDR", "right"), ("lost by cause", "left"),
                       ("latency mean s", "right"), ("p95 s", "right"),
                       ("AoI mean s", "right"), ("AoI max s", "right")]:
        links.add_column(name, justify=just)  # type: ignore[arg-type]
    for lk in s["links"]:
        pdr = lk["pdr"]
        style = "red" if lk["receptions"] and pdr < 0.5 else None
        links.add_row(f"{lk['src']} -> {lk['dst']}", str(lk["sent"]), str(lk["receptions"]),
                      str(lk["delivered"]), f"{pdr:.3f}", _fmt_counts(lk["lost"]),
                      _fmt(lk["latency_mean_s"]), _fmt(lk["latency_p95_s"]),
                      _fmt(lk["aoi_mean_s"], 2), _fmt(lk["aoi_max_s"], 2), style=style)
    con.print(links)
    nodes = Table(title="Nodes", title_justify="left")
    for name in ("node", "tx", "airtime s", "utilisation", "drops", "disconnected s",
                 "receptions", "delivered"):
        nodes.add_column(name, justify="left" if name in ("node", "drops") else "right")
    for nd in s["nodes"]:
        nodes.add_row(nd["id"], str(nd["tx"]), _fmt(nd["airtime_s"], 2),
                      f"{100 * nd['utilization']:.1f} %", _fmt_counts(nd["drops"]),
                      _fmt(nd.get("disconnected_s"), 1), str(nd.get("receptions", "")),
                      str(nd.get("delivered", "")))
    con.print(nodes)
    kinds = s.get("kinds") or []
    if [k["msg"] for k in kinds] not in ([], ["position"]):  # user messages, ACKs
        table = Table(title="Message kinds", title_justify="left")
        for name in ("msg", "tx", "retransmissions", "receptions", "delivered", "PDR",
                     "messages delivered", "latency mean s", "p95 s", "goodput bit/s",
                     "drops"):
            table.add_column(name, justify="left" if name in ("msg", "drops") else "right")
        for k in kinds:
            table.add_row(k["msg"], str(k["tx"]), str(k["retransmissions"]),
                          str(k["receptions"]), str(k["delivered"]), f"{k['pdr']:.3f}",
                          str(k["messages_delivered"]), _fmt(k["latency_mean_s"]),
                          _fmt(k["latency_p95_s"]), _fmt(k["goodput_bps"], 1),
                          _fmt_counts(k["drops"]))
        con.print(table)
    tot = s["totals"]
    con.print(f"Totals: {tot['tx']} packets on air, {tot['receptions']} receptions, "
              f"{tot['delivered']} delivered (PDR {tot['pdr']:.3f}); lost: "
              f"{_fmt_counts(tot['lost'])}; drops: {_fmt_counts(tot.get('drops', {}))}")
    con.print(f"Channel utilisation {100 * tot.get('channel_utilization', 0.0):.1f} %, "
              f"latency mean {_fmt(tot.get('latency_mean_s'))} s / p95 "
              f"{_fmt(tot.get('latency_p95_s'))} s, AoI mean {_fmt(tot.get('aoi_mean_s'), 2)} s"
              f" / max {_fmt(tot.get('aoi_max_s'), 2)} s")
    conn = s.get("connectivity") or {}
    if conn.get("connected_share") is not None:
        con.print(f"Connectivity (window {conn['window_s']:g} s = {conn['k_periods']:g} "
                  f"broadcast periods): connected {100 * conn['connected_share']:.1f} % of the "
                  f"time, strongly connected {100 * conn['strongly_connected_share']:.1f} %")


@trace_app.command("summary")
def summary_cmd(
    run: RunArg,
    as_json: Annotated[bool, typer.Option("--json", help="Print the JSON of CONTRACT.md.")] = False,
    k_periods: KPeriods = 3.0,
    strict: Strict = False,
) -> None:
    """Per-link and per-node figures: PDR, losses by cause, latency, age of information.

    Per directed link: sent, receptions, delivered, lost by cause, PDR, mean and p95 latency,
    mean and max age of information. Per node: airtime, utilisation, drops, time
    disconnected. Then totals and the share of time the network was connected.
    """
    from acomms_sim.trace import summary

    with user_errors(strict):
        s = summary(run, k_periods=k_periods)
    if as_json:
        typer.echo(dumps_strict(s, indent=2))
    else:
        render_summary(s)


LIST_COLUMNS = ("t", "ev", "pkt", "src", "dst", "msg", "bytes", "t_start", "dist_m", "outcome",
                "cause", "snr_db")
RANGE_COLUMN = "range_m"
"""Shown after LIST_COLUMNS when a record in the table has a measured range (clocks, two-way
ranging); not in ``--follow``'s fixed columns."""
_WIDTHS = {"t": 11, "ev": 4, "pkt": 7, "src": 8, "dst": 8, "msg": 9, "bytes": 5, "t_start": 11,
           "dist_m": 8, "outcome": 9, "cause": 11, "snr_db": 6, RANGE_COLUMN: 8}
_STYLES = {"delivered": "green", "lost": "red", "drop": "yellow"}


def _cell(name: str, value: Any) -> str:
    import pandas as pd

    if value is None or bool(pd.isna(value)):
        return ""
    if name in ("t", "t_start"):
        return f"{float(value):.4f}"
    if name in ("dist_m", "snr_db"):
        return f"{float(value):.1f}"
    if name == RANGE_COLUMN:
        return f"{float(value):.2f}"
    if name in ("pkt", "bytes"):
        return str(int(value))
    return str(value)


def _rows(frame: Any, msg_of: dict[int, str]) -> Iterator[tuple[list[str], str | None]]:
    cols = list(frame.columns)
    for row in frame.itertuples(index=False, name=None):
        rec = dict(zip(cols, row, strict=True))
        if rec.get("ev") != "tx":  # show the kind of the packet an rx or drop is about
            rec["msg"] = msg_of.get(int(rec["pkt"]))
        style = _STYLES.get(str(rec.get("outcome"))) if rec.get("ev") == "rx" else \
            _STYLES.get(str(rec.get("ev")))
        yield [_cell(c, rec.get(c)) for c in (*LIST_COLUMNS, RANGE_COLUMN)], style


def _check_choice(option: str, values: Sequence[str] | None, allowed: Sequence[str],
                  what: str) -> None:
    for v in values or ():
        if v not in allowed:
            raise UserError(f"{option}: unknown {what} {v!r} (expected one of "
                            f"{', '.join(allowed)})")


@trace_app.command("list")
def list_cmd(
    run: RunArg,
    src: Annotated[list[str] | None, typer.Option("--src", help="Sender id (repeatable).")] = None,
    dst: Annotated[list[str] | None, typer.Option(
        "--dst", help="Receiver id (repeatable); keeps receptions only.")] = None,
    outcome: Annotated[str | None, typer.Option(
        "--outcome", help="delivered or lost; keeps receptions only.")] = None,
    cause: Annotated[list[str] | None, typer.Option(
        "--cause", help="Loss or drop cause (repeatable), e.g. collision.")] = None,
    t_from: Annotated[float | None, typer.Option("--from", help="s, records at t >= this.")] = None,
    t_to: Annotated[float | None, typer.Option("--to", help="s, records at t <= this.")] = None,
    msg: Annotated[list[str] | None, typer.Option(
        "--msg", help="Message kind (repeatable): its tx and the rx of its packets.")] = None,
    ev: Annotated[list[str] | None, typer.Option(
        "--ev", help="Record type: tx, rx or drop (repeatable).")] = None,
    pkt: Annotated[list[int] | None, typer.Option("--pkt", help="Packet number (repeatable).")]
    = None,
    fmt: Annotated[str, typer.Option("--format", help="table, jsonl or csv.")] = "table",
    limit: Annotated[int | None, typer.Option(
        "--limit", help="At most this many records (table default 1000).", min=0)] = None,
    follow: Annotated[bool, typer.Option(
        "--follow", "-f", help="Keep printing new records while the run writes them; ends when "
                               "the run folder gets metrics.json (or on Ctrl-C).")] = False,
    poll: Annotated[float, typer.Option("--poll", help="s between looks at the file with "
                                                       "--follow.", min=0.01, hidden=True)] = 0.5,
    strict: Strict = False,
) -> None:
    """The packet records matching the filters, as a table, JSON lines or CSV."""
    from acomms_sim import trace
    from acomms_sim.trace.read import CAUSES, EVENTS, OUTCOMES, packet_kinds, select, to_records

    with user_errors(strict):
        if fmt not in ("table", "jsonl", "csv"):
            raise UserError(f"--format: unknown format {fmt!r} (expected table, jsonl or csv)")
        header: dict[str, Any] = {}
        if not follow:
            path = trace.trace_path(run)
            header = trace.read_header(path)
        else:  # the run may not have written its trace (or header) yet: follow waits
            path = run
            try:
                header = trace.read_header(run)
            except (FileNotFoundError, trace.TraceError) as err:
                if isinstance(err, trace.TraceError) and "incomplete" not in str(err) \
                        and "empty file" not in str(err):
                    raise
        nodes = [str(n) for n in header.get("nodes", [])]
        if nodes:
            _check_choice("--src", src, nodes, "node")
            _check_choice("--dst", dst, nodes, "node")
        if outcome is not None:
            _check_choice("--outcome", [outcome], OUTCOMES, "outcome")
        _check_choice("--cause", cause, CAUSES, "cause")
        _check_choice("--ev", ev, EVENTS, "record type")
        if t_from is not None and t_to is not None and t_from > t_to:
            raise UserError(f"--from: {t_from:g} is after --to {t_to:g} (expected from <= to)")
        if limit is None and fmt == "table" and not follow:
            limit = 1000
        batches = (trace.follow(run, poll_s=poll) if follow else trace.read_batches(path))
        msg_of: dict[int, str] = {}
        shown = matched = 0
        out = sys.stdout
        writer = csv.writer(out) if fmt == "csv" else None
        table_rows: list[tuple[list[str], str | None]] = []
        con = _console()
        if follow and fmt == "table":
            con.print("  ".join(c.rjust(_WIDTHS[c]) for c in LIST_COLUMNS), style="bold")
        first_csv = True
        for frame in batches:
            packet_kinds(frame, into=msg_of)
            hit = select(frame, src=src, dst=dst, outcome=outcome, cause=cause, t0=t_from,
                         t1=t_to, msg=msg, ev=ev, pkt=pkt, msg_of=msg_of)
            matched += len(hit)
            room = None if limit is None else max(limit - shown, 0)
            part = hit if room is None else hit.iloc[:room]
            shown += len(part)
            if fmt == "jsonl":
                for rec in to_records(part):
                    out.write(dumps_strict(rec) + "\n")
            elif fmt == "csv":
                assert writer is not None
                if first_csv:
                    writer.writerow(list(part.columns))
                    first_csv = False
                part.to_csv(out, index=False, header=False, lineterminator="\n")
            elif follow:
                for cells, style in _rows(part, msg_of):
                    con.print("  ".join(c.rjust(_WIDTHS[n])
                                        for c, n in zip(cells, LIST_COLUMNS, strict=False)),
                              style=style)
            else:
                table_rows.extend(_rows(part, msg_of))
            if follow:
                out.flush()
        if fmt == "csv" and first_csv:
            writer.writerow(list(trace.COLUMNS))  # type: ignore[union-attr]
        if fmt == "table" and not follow:
            from rich.table import Table

            table = Table(show_edge=False, pad_edge=False)
            ranges = any(cells[-1] for cells, _ in table_rows)
            columns = (*LIST_COLUMNS, RANGE_COLUMN) if ranges else LIST_COLUMNS
            for c in columns:
                table.add_column(c, justify="left" if c in ("ev", "src", "dst", "msg", "outcome",
                                                            "cause") else "right")
            for cells, style in table_rows:
                table.add_row(*cells[:len(columns)], style=style)
            con.print(table)
            out.flush()  # the table before the note on stderr, in a terminal showing both
            note = f"{matched} matching record{'s' if matched != 1 else ''}"
            if matched > shown:
                note += f", first {shown} shown (--limit to change, --format jsonl for all)"
            typer.echo(note, err=True)
        if msg and not follow:
            unknown = sorted(set(msg) - set(msg_of.values()))
            if unknown:
                kinds = ", ".join(sorted(set(msg_of.values()))) or "none"
                typer.echo(f"warning: --msg: no packet of kind {', '.join(unknown)} in this "
                           f"trace (kinds: {kinds})", err=True)


@trace_app.command("timeline")
def timeline_cmd(
    run: RunArg,
    out: Annotated[Path, typer.Option("-o", "--output", help="The PNG (or PDF, SVG) to write.")],
    t_from: Annotated[float | None, typer.Option("--from", help="s, window start.")] = None,
    t_to: Annotated[float | None, typer.Option("--to", help="s, window end.")] = None,
    strict: Strict = False,
) -> None:
    """Draw the per-node timeline of transmissions, receptions and dropouts.

    One row per node: transmissions as bars of their airtime, each reception coloured by its
    fate, drops as crosses, dropout windows hatched.
    """
    from acomms_sim.analysis.trace_plots import timeline

    with user_errors(strict):
        if t_from is not None and t_to is not None and t_from >= t_to:
            raise UserError(f"--from: {t_from:g} is not before --to {t_to:g}")
        typer.echo(str(timeline(run, out, t0=t_from, t1=t_to)))


@trace_app.command("graph")
def graph_cmd(
    run: RunArg,
    out: Annotated[Path, typer.Option("-o", "--output", help="The PNG to write.")],
    at: Annotated[float | None, typer.Option(
        "--at", help="s: the links over the k broadcast periods up to this time.")] = None,
    window: Annotated[tuple[float, float] | None, typer.Option(
        "--window", help="A B: the links over [A, B] s.")] = None,
    k_periods: KPeriods = 3.0,
    layout: Annotated[str, typer.Option(
        "--layout", help="auto, positions (mean positions from states.parquet) or circle.")]
    = "auto",
    strict: Strict = False,
) -> None:
    """The link graph, edges weighted by PDR over a window (default: the whole run)."""
    from acomms_sim.analysis.trace_plots import graph_plot

    with user_errors(strict):
        if at is not None and window is not None:
            raise UserError("--at: give --at or --window, not both")
        if window is not None and window[0] >= window[1]:
            raise UserError(f"--window: {window[0]:g} is not before {window[1]:g}")
        if layout not in ("auto", "positions", "circle"):
            raise UserError(f"--layout: unknown layout {layout!r} (expected auto, positions or "
                            "circle)")
        path, g = graph_plot(run, out, at=at, window=window, k_periods=k_periods,
                             layout=layout)
    from acomms_sim.analysis.trace_summary import graph_connectivity

    conn, strong = graph_connectivity(g)
    con = _console()
    con.print(f"links over [{g.graph['t0']:g}, {g.graph['t1']:g}] s (counting links that "
              f"delivered): connected: {'yes' if conn else 'no'}, strongly connected: "
              f"{'yes' if strong else 'no'}")
    for s, d, data in g.edges(data=True):
        con.print(f"  {s} -> {d}: PDR {data['pdr']:.3f} ({data['delivered']}/"
                  f"{data['receptions']})")
    typer.echo(str(path))


@trace_app.command("export")
def export_cmd(
    run: RunArg,
    fmt: Annotated[str, typer.Option("--format", help="parquet or csv.")] = "parquet",
    out: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Default: trace.parquet / trace.csv beside the trace.")] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing file.")] = False,
    strict: Strict = False,
) -> None:
    """Write the trace as Parquet or CSV (one row per record, typed columns)."""
    from acomms_sim.trace import export

    with user_errors(strict):
        if fmt not in ("parquet", "csv"):
            raise UserError(f"--format: unknown format {fmt!r} (expected parquet or csv)")
        typer.echo(str(export(run, out, fmt=fmt, overwrite=force)))


@trace_app.command("impact")
def impact_cmd(
    run: RunArg,
    out: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Also plot estimation error against AoI to this PNG.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the impact summary as JSON.")]
    = False,
    strict: Strict = False,
) -> None:
    """What the comms cost the estimates: estimation error against age of information.

    Also the receiver's error just before and just after each delivered packet. Needs
    states.parquet and estimates.parquet in the run folder.
    """
    from acomms_sim.analysis.impact import impact_summary

    with user_errors(strict):
        s = impact_summary(run)
        if out is not None:
            from acomms_sim.analysis.trace_plots import impact_plot

            impact_plot(run, out)
    if as_json:
        typer.echo(dumps_strict(s, indent=2))
        return
    con = _console()
    con.print(f"{s['samples']} estimate samples over {s['pairs']} observer/subject pairs")
    con.print(f"estimation error vs age of information: Pearson r = {_fmt(s['pearson_r'])}, "
              f"Spearman rho = {_fmt(s['spearman_r'])}; error grows "
              f"{_fmt(s['error_growth_m_per_s'])} m per s of AoI")
    con.print(f"error mean {_fmt(s['error_mean_m'])} m, p95 {_fmt(s['error_p95_m'])} m; "
              f"AoI mean {_fmt(s['aoi_mean_s'], 2)} s")
    con.print(f"{s['updates']} delivered packets: error just before "
              f"{_fmt(s['error_before_mean_m'])} m, just after {_fmt(s['error_after_mean_m'])} m"
              f" (mean reduction {_fmt(s['error_reduction_mean_m'])} m)")
    from rich.table import Table

    table = Table(title="Error by age of information", title_justify="left")
    for c in ("AoI s", "samples", "error mean m", "error p95 m"):
        table.add_column(c, justify="right")
    for b in s["by_aoi"]:
        table.add_row(f"{b['aoi_lo_s']:.4g}-{b['aoi_hi_s']:.4g}", str(b["samples"]),
                      _fmt(b["error_mean_m"]), _fmt(b["error_p95_m"]))
    con.print(table)
    if out is not None:
        typer.echo(str(out))

"""``acomms-sim vehicle ...``: what the vehicle model implies (top speeds, LQR poles, step).

``vehicle info [SCENARIO] [--set KEY.PATH=VALUE]... [--json]`` prints the figures of
``acomms_sim.agent.vehicle_info.vehicle_info`` for the scenario's ``vehicle`` and ``control``
sections (the defaults without SCENARIO): a table, or with ``--json`` the dictionary itself
(keys ``top_speed_mps.surge/sway/heave``, ``settling_time_s``, ``poles`` as
``[{"re": ..., "im": ...}, ...]``, and more). Nothing here that Python cannot call.
"""

from __future__ import annotations

import json
from typing import Annotated, Any

import typer

from acomms_sim.cli.app import app
from acomms_sim.cli.common import fail, user_errors

vehicle_app = typer.Typer(help="The vehicle model: top speeds, LQR poles, settling time.",
                          no_args_is_help=True)
app.add_typer(vehicle_app, name="vehicle")


def _fmt(value: float | None, digits: int = 3) -> str:
    return "never (outside the band at the end)" if value is None else f"{value:.{digits}f}"


def _table(info: dict[str, Any], source: str) -> None:
    from rich.console import Console
    from rich.table import Table

    top, detail = info["top_speed_mps"], info["top_speed_detail_mps"]
    sim = info.get("top_speed_simulated_mps", {})
    auto = info.get("autopilot_speed_mps", {})
    step = info["step_response"]
    speeds = Table(title=f"Top speed, m/s ({source})")
    for col in ("axis", "reported", "direction", "analytic", "open-loop sim", "autopilot"):
        speeds.add_column(col, justify="left" if col in ("axis", "direction") else "right")
    rows = (("surge", "surge_forward"), ("", "surge_reverse"), ("sway", "sway_port"),
            ("", "sway_starboard"), ("heave", "heave_up"), ("", "heave_down"))
    for axis, key in rows:
        speeds.add_row(axis, _fmt(top[axis]) if axis else "", key, _fmt(detail[key]),
                       _fmt(sim.get(key)) if key in sim else "-",
                       _fmt(auto.get(key)) if key in auto else "-")
    speeds.add_row("any", _fmt(info["top_speed_horizontal_mps"]),
                   f"{info['top_speed_horizontal_direction_deg']:.0f} deg to port of the nose",
                   _fmt(info["top_speed_horizontal_mps"]), "-", "-")
    figures = Table(title="Autopilot and trim")
    figures.add_column("figure")
    figures.add_column("value", justify="right")
    poles = ", ".join(f"{p['re']:.3g}{p['im']:+.3g}j" if p["im"] else f"{p['re']:.3g}"
                      for p in info["poles"])
    margin = info["heave_thrust_margin_N"]
    for name, value in (
        ("Fig. 3 settling time (2 % band on x and y), s", _fmt(info["settling_time_s"], 2)),
        ("closed-loop poles, 1/s", poles),
        ("slowest pole time constant, s", _fmt(info["slowest_pole_time_constant_s"], 2)),
        (f"sampled-data loop at {info['control_rate_hz']:g} Hz, max |z|",
         _fmt(info["discrete_pole_max_modulus"], 4)),
        ("Fig. 3 depth excursion (z, up +), mm", f"{step['depth_excursion_m'] * 1e3:+.3f}"),
        ("Fig. 3 max roll / pitch / yaw, deg",
         f"{step['max_roll_deg']:.2f} / {step['max_pitch_deg']:.2f} / "
         f"{step['max_yaw_deg']:.2f}"),
        ("in-water weight (m g - rho V g), N", _fmt(info["in_water_weight_N"], 1)),
        ("trim thrust per thruster, N", " ".join(f"{v:.1f}" for v in info["trim_thrust_N"])),
        ("thrust limits per thruster, N",
         f"{info['thrust_limits_N']['forward']:.1f} / {info['thrust_limits_N']['reverse']:.1f}"),
        ("net heave force left, up / down, N", f"{margin['up']:.1f} / {margin['down']:.1f}"),
    ):
        figures.add_row(name, value)
    console = Console()
    console.print(speeds)
    console.print(figures)


@vehicle_app.command("info")
def info_command(
    scenario: Annotated[str | None, typer.Argument(
        help="Scenario file or bundled name whose vehicle/control sections to use "
             "(default: the paper's vehicle and the default weights).")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="Override a scenario key, KEY.PATH=VALUE (needs SCENARIO).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the figures as JSON.")] = False,
) -> None:
    """Top speed per axis, LQR closed-loop poles and the Fig. 3 step's settling time."""
    from acomms_sim.agent.vehicle_info import vehicle_info

    if scenario is None:
        if set_:
            raise fail("error: --set needs a SCENARIO")
        info = vehicle_info()
        source = "defaults"
    else:
        from acomms_sim.scenario import load_scenario

        with user_errors():
            loaded = load_scenario(scenario, set_ or ())
        info = vehicle_info(loaded.vehicle.to_params(), loaded.control.to_weights(),
                            rate_hz=loaded.control.rate_hz, substeps=loaded.control.substeps)
        source = scenario
    if as_json:
        typer.echo(json.dumps(info, indent=2))
    else:
        _table(info, source)

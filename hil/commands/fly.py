"""Fly a rocket file from the pad to apogee or the ground, with no hardware attached."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

from hil.commands.motor_option import add_motor_argument
from hil.errors import UserError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("config", help="rocket file (TOML) or OpenRocket design (.ork)")
    add_motor_argument(p)
    p.add_argument("--until", choices=("apogee", "ground"), default="ground")
    p.add_argument(
        "--dt",
        type=float,
        default=0.02,
        help="step scale in s (default 0.02): the longest rail step and, with --control, "
        "the controller's sample period; the longest steps in flight (0.5 s) and under a "
        "chute (2 s) in proportion to it; with --fixed-step the step itself",
    )
    p.add_argument(
        "--rtol",
        type=float,
        default=None,
        help="the error control's relative tolerance per step (default 1e-6): each step's "
        "error estimate within rtol of the state (docs/equations.md, Step control)",
    )
    p.add_argument(
        "--fixed-step",
        action="store_true",
        help="classical RK4 at a fixed --dt in flight and under the chutes instead (a "
        "trajectory sampled at a fixed rate)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--csv", metavar="FILE", help="write the trajectory as CSV")
    p.add_argument("--plot", metavar="FILE.png", help="plot altitude, speed, Mach, alpha, SM")
    p.add_argument(
        "--wind",
        metavar="SPEED[@FROM_DEG]",
        help="wind in m/s blowing from FROM_DEG (overrides [wind] speed, and direction_deg "
        "when given; the file's profile stays: with log or power, the speed at ref_height)",
    )
    p.add_argument(
        "--turbulence",
        choices=("none", "light", "moderate", "severe"),
        help="Dryden turbulence intensity (overrides [wind] turbulence)",
    )
    p.add_argument(
        "--control",
        choices=("none", "roll-damping", "schedule"),
        help="built-in control law (overrides [control] law)",
    )
    p.add_argument("--seed", type=int, help="turbulence seed (overrides [environment] seed)")


def parse_wind(text: str, model):
    """A --wind value (SPEED[@FROM_DEG], m/s and degrees) applied to the wind ``model``."""
    speed, _, direction = text.partition("@")
    try:
        s = float(speed)
        d = float(direction) if direction else model.direction_deg
    except ValueError:
        raise UserError(f"--wind {text!r}: expected SPEED[@FROM_DEG], e.g. 5@270") from None
    if s < 0 or s > 100:
        raise UserError(f"--wind {text!r}: speed must be in 0..100 m/s")
    return replace(model, speed=s, direction_deg=d)


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from dynamics.offline import RTOL, FlightDiverged, fly
    from dynamics.summary import FlightStats
    from dynamics.wind import TURBULENCE_W20
    from hil.config.flight_setup import build_controller, build_simulation
    from hil.openrocket.rocket_source import load_rocket
    from hil.reports.trajectory_csv import write_csv

    if not 1e-4 <= args.dt <= 0.2:
        raise UserError(f"--dt {args.dt}: expected a step in 0.0001..0.2 s")
    rtol = RTOL if args.rtol is None else args.rtol
    if not 1e-10 <= rtol <= 1e-2:
        raise UserError(f"--rtol {args.rtol}: expected a relative tolerance in 1e-10..0.01")
    if args.rtol is not None and args.fixed_step:
        raise UserError("--rtol and --fixed-step: a fixed step has no tolerance; give one")
    rocket = load_rocket(args.config, args.motor)
    wind = rocket.wind
    if args.wind:
        wind = parse_wind(args.wind, wind)
    if args.turbulence:
        wind = replace(wind, turbulence_w20=TURBULENCE_W20[args.turbulence])
    law = args.control
    if law and law != "none" and not any(f.movable for f in rocket.airframe.fins):
        raise UserError(f"--control {law}: {args.config} has no movable fins")
    if rocket.stages and (rocket.control.law != "none" or (law and law != "none")):
        raise UserError(
            f"{args.config}: a staged rocket flies without a control law for now "
            '(give --control none, or [control] law = "none")'
        )
    sim = build_simulation(rocket, seed=args.seed, wind=wind, staged=True)
    controller = build_controller(rocket, law) if not rocket.stages else None
    wall0 = time.perf_counter()

    def progress(s) -> None:
        if time.perf_counter() - wall0 > 1.0 and not args.json:
            print(
                f"  t {s.t:7.1f} s  altitude {s.altitude():8.1f} m  {s.phase}",
                file=sys.stderr,
                flush=True,
            )

    stats = FlightStats(sim)
    try:
        rows = fly(
            sim,
            until=args.until,
            dt=args.dt,
            controller=controller,
            progress=progress,
            on_step=stats.update,
            rtol=rtol,
            **({"free_dt": None, "descent_dt": None} if args.fixed_step else {}),
        )
    except FlightDiverged as exc:
        raise UserError(f"{args.config}: {diverged(sim, exc, stats)}") from None
    summary = stats.result()
    summary["wall_time_s"] = time.perf_counter() - wall0
    summary["warnings"] += [validity_line(w) for w in summary["validity_warnings"]]
    warn(summary["warnings"], "fly")
    if args.csv:
        write_csv(args.csv, rows, sim)
    if args.plot:
        from hil.reports.plots import plot_flight

        plot_flight(rows, sim, args.plot)
    if args.json:
        json.dump(summary, sys.stdout, indent=2, allow_nan=False)
        print()
    else:
        print(format_summary(summary, until=args.until))
    return 0


def diverged(sim, exc: Exception, stats) -> str:
    """One line for a flight the integration lost (a tumble or a spin-up it cannot
    follow): when and why, the roll rate, the stability warnings, what to try."""
    import math

    from dynamics import state as sv

    hint = " ".join(stats.stability.warnings())
    return (
        f"{exc}: the integration cannot follow this rocket (roll rate "
        f"{sim.s[sv.P] / (2 * math.pi):.3g} rev/s"
        + (f"; {hint}" if hint else "")
        + "); check [mass], the fins, their cant and [aero] roll_damping_slope"
    )


def warn(warnings: list[str], command: str) -> None:
    """Each warning as a loud line on stderr (the JSON `warnings` list holds them too)."""
    for w in warnings:
        print(f"rocket-hil {command}: WARNING: {w}", file=sys.stderr, flush=True)


def validity_line(w: dict) -> str:
    """A validity warning ({t_s, warning}) as one line of the ``warnings`` list."""
    return f"at {w['t_s']:.2f} s flight time: {w['warning']}"


def format_summary(s: dict, until: str = "ground") -> str:
    """The printed summary of a flight (``until`` "apogee": flown to apogee only)."""

    def f(key: str, fmt: str, unit: str = "") -> str:
        v = s.get(key)
        return "n/a" if v is None else f"{v:{fmt}}{unit}"

    lines = [
        f"{s['rocket']} (times: flight time from the launch)",
        f"  rail exit      {f('rail_exit_speed_mps', '.1f', ' m/s')} "
        f"at {f('t_rail_exit_s', '.3f', ' s')}",
        f"  burnout        {f('burnout_time_s', '.2f', ' s')}",
        f"  apogee         {f('apogee_m', '.1f', ' m')} at {f('t_apogee_s', '.2f', ' s')}",
        f"  max speed      {f('max_speed_mps', '.1f', ' m/s')} (Mach {f('max_mach', '.3f')})",
        f"  max accel      {f('max_accel_mps2', '.1f', ' m/s^2')}",
        f"  max alpha      {f('max_alpha_deg', '.2f', ' deg')}",
        f"  min margin     {f('min_static_margin_cal', '.2f', ' cal')}",
        f"  landing        {_landing(s, until)}",
    ]
    for e in s.get("stage_events", []):
        lines.append(
            f"  {e['stage'] + ' ' + e['event']:22s} {e['t_s']:.2f} s by the {e['by']}: "
            f"{e['altitude_m']:.1f} m, {e['speed_mps']:.1f} m/s, tilt {e['tilt_deg']:.1f} deg"
        )
    for d in s.get("dropped_stages", []):
        lines.append(
            f"  {d['stage']:14s} apogee {_opt(d['apogee_m'], '.1f', ' m')}, landing {_landing(d)}"
        )
    by = s.get("chutes_fired_by") or {}
    for name, t in (s.get("chutes_deployed_s") or {}).items():
        lines.append(f"  {name:14s} {t:.2f} s, {_fired_by(by.get(name))}")
    for e in s.get("events", []):
        lines.append(f"    {e['t_s']:9.3f} s  {e['event']} {e['detail']}")
    for w in s.get("warnings", []):
        lines.append(f"  WARNING: {w}")
    for w in s.get("validity_warnings", []):
        if validity_line(w) not in s.get("warnings", []):
            lines.append(f"  WARNING: {validity_line(w)}")
    outside = (s.get("outside_envelope") or {}).get("time_outside_s")
    if outside:
        lines.append(
            f"  {outside:.1f} s outside the Barrowman validity envelope "
            f"({', '.join(s['outside_envelope']['by_condition_s'])})"
        )
    return "\n".join(lines)


def _opt(v, fmt: str, unit: str = "") -> str:
    return "n/a" if v is None else f"{v:{fmt}}{unit}"


def _landing(s: dict, until: str = "ground") -> str:
    if until == "apogee" and s.get("t_landing_s") is None:
        return "not flown (--until apogee)"
    if s.get("t_landing_s") is not None and s.get("landing_north_m") is not None:
        return (
            f"{s['t_landing_s']:.1f} s, {s['landing_north_m']:.1f} m N "
            f"{s['landing_east_m']:.1f} m E of the pad"
        )
    if "t_launch_s" in s and s["t_launch_s"] is None:
        return "not launched"
    what = "run" if "ended" in s else "flight"
    end = s.get("t_end_s")
    if end is None:
        return "did not land"
    return f"did not land (the {what} ended at {end:.1f} s flight time)"


def _fired_by(by: str | None) -> str:
    return {
        "flight computer": "deployed by the flight computer",
        "fallback": "deployed by the simulator's fallback (no flight-computer command in time)",
        "simulator": "deployed by its own trigger",
    }.get(by or "", "deployed")

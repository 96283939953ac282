"""Aerodynamic analysis of a rocket file: components, CP, static margin, every derivative."""

from __future__ import annotations

import argparse
import json
import math
import re
import sys

from hil.commands.motor_option import add_motor_argument
from hil.errors import UserError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("config", help="rocket file (TOML) or OpenRocket design (.ork)")
    add_motor_argument(p)
    p.add_argument(
        "--mach", default="0.3", help="Mach number, or a sweep START:STOP:STEP (default 0.3)"
    )
    p.add_argument(
        "--altitude",
        type=float,
        default=0.0,
        help="altitude above the pad in m, for Reynolds number and drag (default 0)",
    )
    p.add_argument(
        "--time",
        type=float,
        default=0.0,
        help="flight time in s: mass and CG as the motor has burned (default 0)",
    )
    p.add_argument(
        "--alpha",
        type=float,
        default=0.0,
        help="angle of attack in deg for the nonlinear terms (default 0)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--plot", metavar="FILE.png", help="plot CN_alpha, CP and static margin against Mach"
    )


def parse_mach(text: str) -> list[float]:
    """'0.3' -> [0.3]; '0.1:2.5:0.1' -> [0.1, 0.2, ..., 2.5] (stop included)."""
    try:
        parts = [float(x) for x in text.split(":")]
    except ValueError:
        raise UserError(f"--mach {text!r}: expected a number or START:STOP:STEP") from None
    if len(parts) == 1:
        values = parts
    elif len(parts) == 3 and parts[2] > 0 and parts[1] >= parts[0]:
        start, stop, step = parts
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        values = [round(start + i * step, 10) for i in range(n)]
    else:
        raise UserError(f"--mach {text!r}: expected START:STOP:STEP with STOP >= START, STEP > 0")
    if any(not 0.0 <= m <= 5.0 for m in values) or len(values) > 2000:
        raise UserError(f"--mach {text!r}: Mach must lie in 0..5 (at most 2000 points)")
    return values


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from hil.openrocket.rocket_source import load_rocket
    from hil.reports.analysis_report import analysis, format_report

    machs = parse_mach(args.mach)
    if not -90.0 <= args.alpha <= 90.0:
        raise UserError(f"--alpha {args.alpha}: expected degrees in -90..90")
    if args.time < 0:
        raise UserError(f"--time {args.time}: expected a time >= 0 s")
    rocket = load_rocket(args.config, args.motor)
    pad = rocket.launch.altitude
    if not -5000.0 <= pad + args.altitude <= 86000.0:
        raise UserError(
            f"--altitude {args.altitude}: {pad + args.altitude:g} m above sea level with the pad "
            f"at {pad:g} m; expected -5000..86000 m above sea level (the standard atmosphere)"
        )
    results = [
        analysis(rocket, m, args.altitude, args.time, math.radians(args.alpha)) for m in machs
    ]
    from hil.commands.fly import warn

    warn(sweep_warnings(results), "analyze")
    if args.plot:
        from hil.reports.plots import plot_mach_sweep

        aero = rocket.airframe.aero
        plot_mach_sweep(
            results, args.plot, rocket.airframe.name, transonic=(aero.mach_lo, aero.mach_hi)
        )
    if args.json:
        out = results[0] if len(results) == 1 else {"sweep": results}
        json.dump(out, sys.stdout, indent=2, allow_nan=False, default=float)
        print()
    else:
        for r in results if len(results) <= 3 else results[:1]:
            print(format_report(r))
        if len(results) > 3:
            print(format_sweep(results))
        if args.plot:
            print(f"plot written to {args.plot}")
    return 0


def sweep_warnings(results: list[dict]) -> list[str]:
    """Each warning of a sweep once: those that differ only in their numbers (one per
    Mach, "M = 1.10 is in the transonic blend") as one line naming how many points."""
    groups: dict[str, list[tuple[float, str]]] = {}
    for r in results:
        for w in r["warnings"]:
            key = re.sub(r"[-+]?\d+(\.\d+)?", "#", w)
            hits = groups.setdefault(key, [])
            if w not in (x for _, x in hits):
                hits.append((r["mach"], w))
    out = []
    for hits in groups.values():
        first, n = hits[0][1], len(hits)
        more = f" (so are {n - 1} more points of the sweep, to Mach {hits[-1][0]:.2f})"
        out.append(first + (more if n > 1 else ""))
    return out


def format_sweep(results: list[dict]) -> str:
    """The Mach sweep as a printed table."""
    lines = [
        "",
        "Mach sweep",
        f"{'Mach':>6} {'CN_alpha':>9} {'X_cp m':>8} {'SM cal':>7} {'CD0':>7}",
    ]
    for r in results:
        lines.append(
            f"{r['mach']:6.2f} {r['cn_alpha']:9.3f} {r['x_cp_m']:8.4f} "
            f"{r['static_margin_cal']:7.3f} {r['cd0']:7.4f}"
        )
    return "\n".join(lines)

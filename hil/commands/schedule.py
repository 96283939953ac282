"""Tabulate linear models along the trajectory for gain scheduling (CSV, JSON, C header).

Breakpoints every ``--every`` seconds of free flight (default 0.5 s), or where the flight
crosses the ``--mach-points``; the trajectory is the open-loop plant in still air, as for
``linearize``.
"""

from __future__ import annotations

import argparse
import math

from hil.errors import UserError

EXPORT_SUFFIXES = (".mat",)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("config", help="rocket file (TOML)")
    p.add_argument("--out", required=True, metavar="DIR", help="directory for the tables")
    at = p.add_mutually_exclusive_group()
    at.add_argument("--every", type=float, metavar="S", help="time step (s, default 0.5)")
    at.add_argument("--mach-points", type=float, nargs="+", metavar="M", help="Mach breakpoints")
    p.add_argument("--fins", metavar="NAME", help="movable fin set driven by de, da, dr")
    p.add_argument("--tvc", action="store_true", help="add TVC pitch and yaw inputs")
    p.add_argument("--dt", type=float, default=0.02, help="trajectory step in s (default 0.02)")
    p.add_argument(
        "--no-events",
        action="store_true",
        help="with --every: the time grid alone, without the breakpoints at rail exit, "
        "burnout, max q, the transonic band and apogee",
    )
    p.add_argument(
        "--rate",
        type=float,
        default=50.0,
        metavar="HZ",
        help="the flight computer's rate: each point's ZOH model at HZ in schedule.json "
        "(default 50, fly's; 0 for none)",
    )
    p.add_argument(
        "--export",
        metavar="FILE.mat",
        help="A and B of every breakpoint stacked (N x 12 x 12, N x 12 x m), with t, "
        "the index columns and the ZOH models, as a .mat file (scipy.io)",
    )
    p.add_argument(
        "--index",
        choices=("time", "qbar", "mach"),
        default="time",
        help="the column flight code interpolates by: with qbar or mach the table is split "
        "into parts (boost, coast) over which it is monotonic (schedule.json segments, "
        "the header's _FIRST/_LAST macros)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from dynamics.linear.schedule import (
        build_schedule,
        event_times,
        merge_events,
        segments,
        times_at_mach,
        times_every,
    )
    from dynamics.linear.trim import ConditionError
    from hil.commands.linearize import controls_for, plant
    from hil.openrocket.rocket_source import load_rocket
    from hil.reports.linear_output import write_schedule

    if args.export and not args.export.endswith(EXPORT_SUFFIXES):
        raise UserError(
            f"--export {args.export}: expected a {' or '.join(EXPORT_SUFFIXES)} file name"
        )
    rocket = load_rocket(args.config)
    controls = controls_for(rocket, args.fins, args.tvc)
    model, rows = plant(rocket, args.dt)
    try:
        labels = None
        if args.mach_points:
            times = times_at_mach(rows, args.mach_points)
        else:
            times = times_every(rows, 0.5 if args.every is None else args.every)
            if not args.no_events:
                times, labels = merge_events(times, event_times(model, rows))
        if len(times) > 2000:
            raise UserError(f"--every {args.every:g}: {len(times)} breakpoints; use a larger step")
        points = build_schedule(model, rows, times, controls, labels)
    except ConditionError as exc:
        raise UserError(str(exc)) from None
    tb = model.motor.burnout_time
    parts = segments(points, args.index, tb)
    if not (math.isfinite(args.rate) and 0.0 <= args.rate <= 1e5):
        raise UserError(f"--rate {args.rate:g}: expected a rate in 0..100000 Hz (0: none)")
    dt = 1.0 / args.rate if args.rate else None
    for path in write_schedule(points, args.out, rocket.airframe.name, parts, dt):
        print(path)
    if args.export:
        from hil.reports.linear_export import export_model, schedule_arrays

        export_model(args.export, schedule_arrays(points, dt), formats=(".mat",))
        print(args.export)
    print(f"{len(points)} breakpoints, t {times[0]:.2f} .. {times[-1]:.2f} s")
    if labels:
        at = [f"{e} {t:.3f} s" for t, e in zip(times, labels, strict=True) if e]
        print("events: " + ", ".join(at))
    if args.index != "time":
        print(
            f"indexed by {args.index}: "
            + ", ".join(f"{g.name} rows {g.first}..{g.last}" for g in parts)
        )
    return 0

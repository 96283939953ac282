"""Replay a recorded run (or a .tlog) through the physics; what-ifs; two runs side by side.

Exit codes: 0 when the replay matches the record bit for bit (or for --against,
--compare and .tlog replays, when they ran), 1 when a replay differs from its record,
2 for usage and input errors.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from hil.commands.motor_option import add_motor_argument
from hil.errors import UserError

CLOSED_LOOP_NOTE = (
    "open loop: the recorded commands are flown as they were; a closed-loop what-if "
    "(the flight computer reacting to the changed rocket) needs the flight computer: "
    "add --with-mock-fc to refly it with the loopback FC, or rerun `rocket-hil run` "
    "against the real one"
)
FIGURES = (
    ("apogee_m", "apogee", "m", ".1f"),
    ("t_apogee_s", "t apogee", "s", ".2f"),
    ("max_speed_mps", "max speed", "m/s", ".1f"),
    ("max_mach", "max Mach", "", ".3f"),
    ("max_alpha_deg", "max alpha", "deg", ".2f"),
    ("min_static_margin_cal", "min margin", "cal", ".2f"),
    ("rail_exit_speed_mps", "rail exit speed", "m/s", ".1f"),
    ("burnout_time_s", "burnout", "s", ".2f"),
    ("t_landing_s", "landing time", "s", ".1f"),
    ("landing_north_m", "landing north", "m", ".1f"),
    ("landing_east_m", "landing east", "m", ".1f"),
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("source", metavar="RUN_DIR|FILE.tlog", help="a run folder, or a .tlog")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument(
        "--against", metavar="CONFIG2", help="fly the recorded commands on another rocket file"
    )
    p.add_argument(
        "--with-mock-fc",
        action="store_true",
        help="with --against: refly closed loop with the loopback flight controller",
    )
    p.add_argument(
        "--to-landing",
        action="store_true",
        help="with --against: past the end of the record, hold the last inputs to landing",
    )
    p.add_argument("--compare", metavar="RUN_DIR2", help="put a second run beside this one")
    p.add_argument("--plot", metavar="FILE.png", help="altitude, Mach, alpha, fins of both")
    p.add_argument("--config", metavar="ROCKET", help=".tlog replay: the rocket file to fly")
    add_motor_argument(p)
    p.add_argument(
        "--launch-at",
        type=float,
        metavar="T",
        help=".tlog replay: launch T s after the first message (default: first armed one)",
    )
    p.add_argument("--seed", type=int, help=".tlog replay: wind seed (default [environment])")
    p.add_argument("--rate", type=float, default=1000.0, help=".tlog replay: physics rate, Hz")
    p.add_argument("--log", default="runs", metavar="DIR", help="--with-mock-fc: run folders")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    src = Path(args.source)
    if src.suffix == ".tlog" or src.is_file():
        return _tlog(args, src)
    for opt in ("config", "launch_at", "seed"):
        if getattr(args, opt) is not None:
            raise UserError(f"--{opt.replace('_', '-')} is for .tlog replays only")
    if args.with_mock_fc and not args.against:
        raise UserError("--with-mock-fc goes with --against CONFIG2")
    if args.against and args.compare:
        raise UserError("--against and --compare: one at a time")
    from hil.replays.replay import load_run

    rec = load_run(src)
    if args.compare:
        return _compare(args, rec, load_run(args.compare))
    if args.against:
        return _against(args, rec)
    if args.plot:
        raise UserError("--plot goes with --compare or --against")
    return _exact(args, rec)


def progress_line(first_s: float = 2.0, every_s: float = 3.0):
    """A ``replay`` progress callback: a line on stderr after ``first_s`` of wall time,
    then every ``every_s`` (a short replay prints none)."""
    import time

    t0 = time.perf_counter()
    due = [t0 + first_s]

    def say(done: int, total: int) -> None:
        now = time.perf_counter()
        if now >= due[0]:
            due[0] = now + every_s
            print(
                f"  ... replayed {done:,} of {total:,} rows ({100 * done / total:.0f} %)",
                file=sys.stderr,
                flush=True,
            )

    return say


# -- the exact replay ----------------------------------------------------------------------


def _exact(args, rec) -> int:
    from hil import __version__
    from hil.replays.replay import replay
    from hil.runs.run_rocket import recorded_rocket

    rocket = recorded_rocket(rec)
    res = replay(rec, progress=None if args.json else progress_line())
    out = {
        "run_dir": str(rec.dir),
        "rocket": rocket.airframe.name,
        "seed": rec.meta.get("seed"),
        "dt_s": rec.dt,
        "version_recorded": rec.meta.get("version"),
        "version_replayed": __version__,
        "complete": rec.cut_short() is None,
        "torn_row_dropped": rec.torn_bytes > 0,
        **res.report(),
    }
    if args.json:
        _dump(out)
        return 0 if res.identical else 1
    why = rec.cut_short()
    cut = "" if why is None else f"; run cut short ({why}): replayed to the cut"
    if rec.torn_bytes:
        cut += ", torn last row dropped"
    print(f"replay of {rec.dir} ({out['rocket']}, seed {out['seed']})")
    print(
        f"  rows        {res.rows_recorded} recorded, {res.rows_replayed} flown and compared "
        f"(inputs: {res.inputs}){cut}"
    )
    print(
        f"  inputs      {_count(res.chute_fires, 'chute command')} from the flight "
        f"computer, {_count(res.wind_overlays, 'wind overlay')}"
    )
    if res.identical:
        print("  identical   yes: every recorded state matches to the bit")
    else:
        print(
            f"  identical   NO: {res.differing_rows} rows differ, the first at tick "
            f"{res.first_differing_tick}"
        )
        if out["version_recorded"] != __version__:
            print(
                f"              (recorded by version {out['version_recorded']}, now {__version__})"
            )
    print(
        f"  max error   position {res.max_position_error_m:.3g} m, velocity "
        f"{res.max_velocity_error_mps:.3g} m/s, attitude {res.max_attitude_error_deg:.3g} deg, "
        f"rate {res.max_rate_error_dps:.3g} deg/s"
    )
    return 0 if res.identical else 1


# -- what-ifs --------------------------------------------------------------------------------


def _against(args, rec) -> int:
    from hil.openrocket.rocket_source import load_rocket
    from hil.replays.replay import recorded_figures, replay

    rocket2 = load_rocket(args.against, args.motor)
    if args.with_mock_fc:
        return _refly(args, rec, rocket2)
    res = replay(
        rec, rocket2, to_landing=args.to_landing, progress=None if args.json else progress_line()
    )
    base = recorded_figures(rec)
    diff = _differences(base, res.summary)
    diff["max_position_difference_m"] = res.max_position_error_m
    out = {
        "run_dir": str(rec.dir),
        "against": str(args.against),
        "closed_loop": False,
        "note": CLOSED_LOOP_NOTE,
        "rows_replayed": res.rows_replayed,
        "steps_past_record": res.extra_steps,
        "inputs": res.inputs,
        "recorded": _figures(base),
        "changed": _figures(res.summary),
        "difference": diff,
    }
    if args.plot:
        from hil.reports.replay_plots import open_loop_labels, plot_two, run_trace
        from hil.reports.run_plots import fin_names

        la, lb, title = open_loop_labels(rec, rocket2, Path(args.against).name)
        names = fin_names(rec.dir, rec.n_fins)
        plot_two(run_trace(rec), res.trace, (la, lb), args.plot, title, names)
        out["plot"] = args.plot
    if args.json:
        _dump(out)
        return 0
    print(f"what-if: the recorded commands of {rec.dir} flown on {args.against}")
    print(f"  {CLOSED_LOOP_NOTE}")
    if res.extra_steps:
        print(
            f"  past the end of the record ({res.rows_replayed} ticks) the last inputs "
            f"were held to landing ({res.extra_steps} more steps)"
        )
    _table(out["recorded"], out["changed"], diff, ("recorded", "changed"))
    print(f"  max position difference {diff['max_position_difference_m']:.1f} m (same ticks)")
    if args.plot:
        print(f"plot: {args.plot}")
    return 0


def _refly(args, rec, rocket2) -> int:
    from hil.replays.replay import load_run, refly

    summary = refly(rec, rocket2, args.log)
    other = load_run(summary["run_dir"])
    print(
        f"closed loop: {rocket2.path} reflown with the loopback flight controller "
        f"(fast clock, seed {rec.meta.get('seed')}, launch {rec.meta.get('launch_on')})",
        file=sys.stderr,
    )
    return _compare(args, rec, other, closed_loop=True)


def _compare(args, a, b, closed_loop: bool | None = None) -> int:
    from hil.replays.replay import max_separation, recorded_figures, recorded_positions

    fa, fb = recorded_figures(a), recorded_figures(b)
    diff = _differences(fa, fb)
    same_dt = a.dt == b.dt
    diff["max_position_difference_m"] = (
        max_separation(recorded_positions(a), recorded_positions(b)) if same_dt else None
    )
    out = {
        "runs": [str(a.dir), str(b.dir)],
        "seeds": [a.meta.get("seed"), b.meta.get("seed")],
        "rockets": [a.meta.get("rocket_file"), b.meta.get("rocket_file")],
        "figures": {"a": _figures(fa), "b": _figures(fb)},
        "difference": diff,
    }
    if closed_loop is not None:
        out["closed_loop"] = closed_loop
    if args.plot:
        from hil.reports.replay_plots import compare_labels, plot_two, run_trace
        from hil.reports.run_plots import fin_names

        la, lb, title = compare_labels(a, b, closed_loop=bool(closed_loop))
        names = fin_names(a.dir, a.n_fins)
        plot_two(run_trace(a), run_trace(b), (la, lb), args.plot, title, names)
        out["plot"] = args.plot
    if args.json:
        _dump(out)
        return 0
    print(f"A: {a.dir} (seed {out['seeds'][0]}, {out['rockets'][0]})")
    print(f"B: {b.dir} (seed {out['seeds'][1]}, {out['rockets'][1]})")
    _table(out["figures"]["a"], out["figures"]["b"], diff, ("A", "B"))
    sep = diff["max_position_difference_m"]
    if sep is None:
        print("  max position difference: n/a (different physics rates)")
    else:
        print(f"  max position difference {sep:.1f} m (same flight times)")
    if args.plot:
        print(f"plot: {args.plot}")
    return 0


def _count(n: int, noun: str) -> str:
    """'no chute command', '1 chute command', '2 chute commands'."""
    return f"no {noun}s" if n == 0 else f"{n} {noun}" + ("" if n == 1 else "s")


def _figures(s: dict) -> dict:
    return {k: s.get(k) for k, *_ in FIGURES}


def _differences(a: dict, b: dict) -> dict:
    """B minus A for each figure both have, and the distance between the landing points."""
    out = {}
    for k, *_ in FIGURES:
        va, vb = a.get(k), b.get(k)
        out[k] = vb - va if va is not None and vb is not None else None
    dn, de = out.get("landing_north_m"), out.get("landing_east_m")
    out["landing_distance_m"] = math.hypot(dn, de) if dn is not None and de is not None else None
    return out


def _table(a: dict, b: dict, diff: dict, labels: tuple[str, str]) -> None:
    def f(v, fmt):
        return "n/a" if v is None else format(v, fmt)

    print(f"  {'':18s}{labels[0]:>12s}{labels[1]:>12s}{'difference':>12s}")
    for k, label, unit, fmt in FIGURES:
        name = f"{label} ({unit})" if unit else label
        print(f"  {name:18s}{f(a[k], fmt):>12s}{f(b[k], fmt):>12s}{f(diff[k], '+' + fmt):>12s}")
    if diff.get("landing_distance_m") is not None:
        print(f"  landing points {diff['landing_distance_m']:.1f} m apart")


# -- .tlog -------------------------------------------------------------------------------------


def _tlog(args, path: Path) -> int:
    from hil.openrocket.rocket_source import load_rocket
    from hil.replays.tlog_replay import fly_tlog, read_controls

    if args.config is None:
        raise UserError(f"{path}: a .tlog replay needs the rocket: --config ROCKET")
    for opt in ("against", "compare", "plot"):
        if getattr(args, opt):
            raise UserError(f"--{opt} is for run folders, not .tlog replays")
    if not 10.0 <= args.rate <= 5000.0:
        raise UserError(f"--rate {args.rate}: expected 10..5000 Hz")
    rocket = load_rocket(args.config, args.motor)
    log = read_controls(path)
    flight = fly_tlog(log, rocket, args.launch_at, args.rate, args.seed)
    out = {
        "tlog": str(path),
        "config": str(args.config),
        "time_source": flight.time_source,
        "messages": flight.messages,
        "messages_used": flight.messages_used,
        "t_launch_in_log_s": flight.t_launch_log_s,
        "flight_time_s": flight.times[-1] if flight.times else 0.0,
        "final_position_ned_m": list(flight.positions[-1]) if flight.positions else None,
        "fc_events": flight.fc_events,
        "summary": flight.summary,
    }
    if args.json:
        _dump(out)
        return 0
    from hil.commands.fly import format_summary

    print(
        f"tlog replay of {path}: {flight.messages} HIL_ACTUATOR_CONTROLS "
        f"(times from {flight.time_source}), launch at {flight.t_launch_log_s:.3f} s, "
        f"flown open loop for {out['flight_time_s']:.2f} s at {args.rate:g} Hz"
    )
    print(format_summary(flight.summary))
    return 0


def _dump(obj: dict) -> None:
    json.dump(obj, sys.stdout, indent=2, default=str)
    print()

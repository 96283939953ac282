"""Fly a rocket with a flight controller in the loop over MAVLink (HIL)."""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import suppress

from hil.commands.motor_option import add_motor_argument
from hil.errors import UserError, WriteFailed
from hil.process.exit_codes import ended_exit_code
from hil.process.stop_signals import Stop
from hil.session.run_start import FC_EXPOSES, NoPeer, sigterm_as_stop, unflown_reason


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("config", help="rocket file (TOML) or OpenRocket design (.ork)")
    add_motor_argument(p)
    p.add_argument(
        "--fc",
        required=True,
        metavar="URL",
        help="flight controller: tcpin:127.0.0.1:4560 (PX4 SITL on this machine), udpin:, "
        "udpout:, or a serial device /dev/ttyACM0,921600 (HITL); listen on 0.0.0.0 or a "
        "LAN address only for a flight computer on another host: anyone who can reach "
        "the port can then fly this run (a warning says so)",
    )
    p.add_argument(
        "--gcs",
        metavar="URL",
        help="forward a ground station to the FC through this run: udpout:127.0.0.1:14550 "
        "(QGroundControl's default port), udpin:127.0.0.1:14551 (MAVProxy "
        "--master=udpout:127.0.0.1:14551), tcpin:... ; every FC frame but "
        "HIL_ACTUATOR_CONTROLS goes out byte-exact, every ground-station frame goes to the "
        "FC (a listener beyond loopback lets anyone on the network command the FC)",
    )
    p.add_argument(
        "--fc-telemetry",
        metavar="URL",
        help="also connect to the flight computer's ground-station port and record its "
        "telemetry in the run's tlog, for `scorecard`: udpout:127.0.0.1:18570 for PX4 SITL "
        "(it streams to whoever sends it a HEARTBEAT there), udpin:, tcp: or a serial "
        "device; works next to --gcs",
    )
    p.add_argument("--clock", choices=("realtime", "lockstep", "fast"), default="realtime")
    p.add_argument("--rate", type=float, help="physics rate in Hz (default [hil] rate_hz, 1000)")
    p.add_argument(
        "--sensor-rate",
        type=float,
        help="HIL_SENSOR rate in Hz (default [hil] sensor_rate_hz, 250)",
    )
    p.add_argument("--duration", type=float, help="end after this many seconds")
    p.add_argument(
        "--launch-on",
        default="now",
        metavar="arm|time:T|now",
        help="launch when the FC arms, at session time T, or at once (default)",
    )
    p.add_argument("--log", default="runs", metavar="DIR", help="folder for run folders")
    p.add_argument("--seed", type=int, help="run seed (default [environment] seed)")
    p.add_argument(
        "--wait-peer",
        type=float,
        default=30.0,
        metavar="S",
        help="how long to wait for the FC's first HEARTBEAT (default 30 s)",
    )
    p.add_argument(
        "--ground-truth",
        action="store_true",
        help="also send HIL_STATE_QUATERNION (never on a HITL board: PX4 takes it as state)",
    )
    p.add_argument(
        "--can",
        metavar="INTERFACE:CHANNEL",
        help="fin servos on CAN (overrides [can] interface and channel): "
        "socketcan:can0 on a bench, virtual:NAME for loopback",
    )
    p.add_argument(
        "--can-mode", choices=("sim-drives", "fc-drives", "simulated"), help="overrides [can] mode"
    )
    p.add_argument(
        "--mock-servos",
        action="store_true",
        help="host loopback DroneCAN servo nodes on the virtual bus in this process",
    )
    p.add_argument(
        "--no-rt-priority",
        action="store_true",
        help="realtime clock: do not ask for SCHED_FIFO priority, locked memory and a "
        "pinned core (asked for by default; refused parts are noted at the start)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON at the end")
    p.add_argument("--quiet", action="store_true", help="no live status line")


GCS_EXPOSES = "connect as a ground station and command the flight computer (arm, modes, parameters)"
TELEMETRY_EXPOSES = "send frames that are recorded as the flight computer's telemetry"
EXIT_CODES = {"completed": 0, "interrupted": 130, "terminated": 143, "write failed": 74}


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from dataclasses import replace

    from hil.openrocket.rocket_source import load_rocket
    from hil.session.can_servos import can_config, open_can_servos
    from hil.session.session import Session, SessionOptions, check_options, open_run_log
    from links.mavlink.link import MavlinkLink
    from links.mavlink.telemetry_tap import ROLE as TELEMETRY_ROLE
    from links.mavlink.urls import parse_url

    # everything that can be checked is checked here, before a folder or a wait
    rocket = load_rocket(args.config, args.motor)
    preflight_warnings(rocket)
    url = parse_url(args.fc)
    gcs = parse_url(args.gcs, "ground-station link (--gcs)") if args.gcs else None
    fc_telemetry = getattr(args, "fc_telemetry", None)
    tel = parse_url(fc_telemetry, TELEMETRY_ROLE) if fc_telemetry else None
    hw = url.kind == "serial"
    opts = rocket.hil.options
    if args.ground_truth:
        rocket = replace(rocket, hil=replace(rocket.hil, options=replace(opts, ground_truth=True)))
    options = SessionOptions(
        clock=args.clock,
        rate_hz=args.rate or opts.rate_hz,
        sensor_rate_hz=args.sensor_rate or opts.sensor_rate_hz,
        duration_s=args.duration,
        launch_on=args.launch_on,
        log_dir=args.log,
        seed=rocket.environment.seed if args.seed is None else args.seed,
        hardware=hw,
        status=not args.quiet,
        rt_priority=not getattr(args, "no_rt_priority", False),
    )
    if args.duration is not None and args.duration <= 0:
        raise UserError(f"--duration {args.duration}: expected a time > 0 s")
    can_cfg = can_config(rocket, args)
    check_options(options, real_time_servos=can_cfg is not None and can_cfg.interface != "virtual")
    warnings = exposure_warnings(url, gcs, tel)
    for w in warnings:
        print(f"rocket-hil run: {w['text']}", file=sys.stderr)

    log = open_run_log(rocket, options)
    for w in warnings:
        log.event(0.0, "exposed_listener", **w)
    servos = fc = None
    waiting = f"waiting for the flight controller on {args.fc}"
    try:
        with sigterm_as_stop():
            servos = open_can_servos(rocket, args, log, options.seed, can_cfg)
            fc = MavlinkLink(
                args.fc,
                tlog_path=str(log.path("telemetry.tlog")),
                gcs_url=args.gcs or None,
                telemetry_url=fc_telemetry or None,
            )
            # built before the wait: whatever the session refuses is refused now
            session = Session(rocket, fc, options, servos=servos, log=log)
            if fc.gcs is not None:
                print(f"rocket-hil run: ground station forwarded on {args.gcs}", file=sys.stderr)
            if fc.telemetry is not None:
                print(
                    f"rocket-hil run: recording the flight computer's telemetry from "
                    f"{fc_telemetry}",
                    file=sys.stderr,
                )
            print(f"rocket-hil run: logging to {log.dir}", file=sys.stderr)
            print(f"rocket-hil run: {waiting}", file=sys.stderr)
            if not fc.wait_for_peer(args.wait_peer):
                raise NoPeer(
                    f"no HEARTBEAT from a flight controller on {args.fc} within "
                    f"{args.wait_peer:g} s (is it running and pointed at this port?)"
                )
    except BaseException as exc:
        if fc is not None:
            with suppress(WriteFailed):  # the tlog's: the run has not flown
                fc.close()
        if servos is not None:
            servos.close()
        ended, why = unflown_reason(exc, waiting if fc is not None else "before the flight")
        from hil.session.session import unflown_summary

        unflown = unflown_summary(ended, why, log.dir)
        if isinstance(exc, Stop) and exc.signal_name:
            unflown["signal"] = exc.signal_name
        log.close(unflown)
        if ended == "terminated":
            print(f"rocket-hil run: {_how(unflown)} while {waiting}", file=sys.stderr)
            return ended_exit_code(unflown)
        raise
    with sigterm_as_stop():  # the session installs its own while it runs
        summary = session.run()
    if args.json:
        json.dump(summary, sys.stdout, indent=2, default=str)
        print()
    else:
        from hil.commands.fly import format_summary

        if summary["ended"] in ("interrupted", "terminated"):
            print(interrupted_line(summary))
        print(format_summary(summary))
        if summary.get("realtime_held") is False:
            print(realtime_line(summary["realtime"]))
        print(f"logs: {summary['run_dir']}")
    if summary["ended"] in ("interrupted", "terminated"):
        print(f"rocket-hil run: {_how(summary)}", file=sys.stderr)
    said = write_failure_line(summary)
    if said:
        print(f"rocket-hil run: error: {said}", file=sys.stderr)
    return ended_exit_code(summary)


def _how(summary: dict) -> str:
    """How a run was cut: "interrupted", "terminated (SIGTERM)", "terminated (SIGHUP)"."""
    if summary["ended"] == "interrupted":
        return "interrupted"
    return f"terminated ({summary.get('signal') or 'SIGTERM'})"


def write_failure_line(summary: dict) -> str | None:
    """The one line for a run whose folder could not be fully written: which file, the
    errno, where the run stopped, and whether its summary was written; None if none."""
    failed = summary.get("write_failed")
    if not failed and "summary_error" not in summary:
        return None
    parts = []
    if failed:
        parts.append(
            f"{failed['error']}; the run stopped at {summary.get('sim_time_s', 0.0):.2f} s of "
            "session time, the flight ended there and what was written before is kept"
        )
    if "summary_error" in summary:
        parts.append(f"no summary: {summary['summary_error']}")
    else:
        parts.append(f"summary in {summary.get('run_dir')}/summary.json")
    return "; ".join(parts)


def preflight_warnings(rocket) -> None:
    """Say on stderr, before any waiting, that the rocket is unstable or has no fins."""
    from dynamics.mass import MassModel
    from dynamics.stability import stability_check
    from hil.commands.fly import warn

    check = stability_check(rocket.airframe, MassModel(rocket.structure, rocket.motor))
    warn(check.warnings(), "run")


def interrupted_line(summary: dict) -> str:
    """The first line of the printed summary of a run ended by Ctrl-C or SIGTERM."""
    if summary["ended"] == "interrupted":
        how = "INTERRUPTED (Ctrl-C)"
    else:
        how = f"TERMINATED ({summary.get('signal') or 'SIGTERM'})"
    flown = "" if summary.get("flew") else "; the rocket never launched"
    return (
        f"{how} at {summary.get('sim_time_s', 0.0):.2f} s of session time{flown}: the figures "
        "below stop where the run was cut"
    )


def realtime_line(rt: dict) -> str:
    """The summary's line for a real-time run that did not hold real time."""
    lim = rt["thresholds"]
    return (
        f"REAL TIME NOT HELD: overruns {rt['overrun_pct']:.1f} % (limit "
        f"{lim['overrun_pct_max']:g} %), lateness p99 {rt['lateness_us']['p99'] / 1e3:.2f} ms "
        f"(limit {lim['p99_lateness_us_max'] / 1e3:g} ms): realtime_held false"
    )


def exposure_warnings(url, gcs=None, telemetry=None) -> list[dict]:
    """The --fc, --gcs and --fc-telemetry links that listen on an address other hosts can
    reach: ``{"option", "url", "text"}`` each, for stderr and the run's events."""
    from links.mavlink.urls import exposure_warning

    out = []
    for option, u, what in (
        ("--fc", url, FC_EXPOSES),
        ("--gcs", gcs, GCS_EXPOSES),
        ("--fc-telemetry", telemetry, TELEMETRY_EXPOSES),
    ):
        text = exposure_warning(u, option, what) if u is not None else None
        if text:
            out.append({"option": option, "url": u.text, "text": text})
    return out

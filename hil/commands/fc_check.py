"""Check a flight computer against the contract (docs/flight-computer.md), rule by rule."""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import suppress

from hil.commands.motor_option import add_motor_argument

BUILTIN = "model-subsonic.toml"  # a short flight: apogee about 245 m at 6.6 s
BUILTIN_DROGUE_CHANNEL = 8  # the built-in flight takes the drogue on channel 8 or a command


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("url", help="where the flight computer is, as run --fc takes it")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--json", action="store_true", help="the report as JSON")
    p.add_argument(
        "--rocket",
        metavar="FILE",
        help="fly this rocket file (its [events] map) instead of the built-in short flight "
        f"(drogue on channel {BUILTIN_DROGUE_CHANNEL} or DO_PARACHUTE)",
    )
    add_motor_argument(p)
    p.add_argument("--duration", type=float, default=8.0, metavar="S", help="flight length")
    p.add_argument("--wait-peer", type=float, default=10.0, metavar="S", help="HEARTBEAT wait")
    p.add_argument("--log", default="runs", metavar="DIR", help="folder for the run folder")


def run(args: argparse.Namespace) -> int:
    """Fly the check; print the report; 1 on any FAIL."""
    from dataclasses import replace
    from pathlib import Path

    from hil.config.configs_path import shipped_config
    from hil.config.hil_sections import FcEventMap
    from hil.errors import UserError
    from hil.openrocket.rocket_source import load_rocket
    from hil.scorecard import fc_rules
    from hil.session.session import (
        Session,
        SessionOptions,
        check_options,
        open_run_log,
        unflown_summary,
    )
    from links.mavlink.link import MavlinkLink
    from links.mavlink.urls import parse_url

    url = parse_url(args.url)
    if args.duration <= 0:
        raise UserError(f"--duration {args.duration}: expected a time > 0 s")
    rocket = load_rocket(args.rocket or shipped_config(BUILTIN), args.motor)
    if not args.rocket:
        drogue = FcEventMap("drogue", channel=BUILTIN_DROGUE_CHANNEL, command="parachute")
        rocket = replace(rocket, hil=replace(rocket.hil, events=(drogue,)))
    opts = rocket.hil.options
    options = SessionOptions(
        clock=args.clock,
        rate_hz=opts.rate_hz,
        sensor_rate_hz=opts.sensor_rate_hz,
        duration_s=args.duration,
        log_dir=args.log,
        seed=rocket.environment.seed,
        hardware=url.kind == "serial",
        status=False,
        rt_priority=False,
    )
    check_options(options)
    log = open_run_log(rocket, options)
    fc = MavlinkLink(args.url, tlog_path=str(log.path("telemetry.tlog")))
    session = Session(rocket, fc, options, log=log, out=sys.stderr)
    print(f"rocket-hil fc-check: waiting for a flight computer on {args.url}", file=sys.stderr)
    if not fc.wait_for_peer(args.wait_peer):
        why = f"no HEARTBEAT on {args.url} within {args.wait_peer:g} s"
        with suppress(OSError):
            fc.close()
        log.close(unflown_summary("no peer", why, log.dir))
        rules = fc_rules.no_flight(why, args.clock)
    else:
        summary = session.run()
        rules = fc_rules.evaluate(summary, Path(summary["run_dir"]), options.sensor_rate_hz)
    rep = fc_rules.report(rules)
    if args.json:
        json.dump(rep, sys.stdout, indent=2)
        print()
    else:
        print("\n".join(fc_rules.lines(rules)))
        print(f"{rep['passed']} passed, {rep['warned']} warned, {rep['failed']} failed")
    return 1 if rep["failed"] else 0

"""Fly a rocket with a flight controller in the loop over MAVLink (HIL)."""

from __future__ import annotations

import argparse
import json
import sys
import time


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rocket file (TOML)")
    p.add_argument(
        "--fc",
        required=True,
        metavar="URL",
        help="flight controller: tcpin:0.0.0.0:4560 (PX4 SITL), udpin:, udpout:, "
        "or a serial device /dev/ttyACM0,921600 (HITL)",
    )
    p.add_argument(
        "--gcs",
        metavar="URL",
        help="forward a ground station to the FC through this run: udpout:127.0.0.1:14550 "
        "(QGroundControl's default port), udpin:0.0.0.0:14551 (MAVProxy --master=udp:...), "
        "tcpin:... ; every FC frame but HIL_ACTUATOR_CONTROLS goes out byte-exact, every "
        "ground-station frame goes to the FC",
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


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from hil.config import load_rocket
    from hil.errors import UserError
    from hil.session import Session, SessionOptions, open_run_log
    from links.mavlink.link import MavlinkLink
    from links.mavlink.urls import parse_url

    rocket = load_rocket(args.config)
    url = parse_url(args.fc)
    if getattr(args, "gcs", None):
        parse_url(args.gcs, "ground-station link (--gcs)")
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
    log = open_run_log(rocket, options)
    servos = None
    try:
        servos = open_can_servos(rocket, args, log, options.seed)
    except BaseException as exc:
        log.close({"ended": f"error: {exc}"})
        raise
    try:
        fc = MavlinkLink(
            args.fc, tlog_path=str(log.path("telemetry.tlog")), gcs_url=getattr(args, "gcs", None)
        )
    except BaseException as exc:
        if servos is not None:
            servos.close()
        log.close({"ended": f"error: {exc}"})
        raise
    if fc.gcs is not None:
        print(f"rocket-hil run: ground station forwarded on {args.gcs}", file=sys.stderr)
    print(f"rocket-hil run: logging to {log.dir}", file=sys.stderr)
    print(f"rocket-hil run: waiting for the flight controller on {args.fc}", file=sys.stderr)
    if not fc.wait_for_peer(args.wait_peer):
        fc.close()
        if servos is not None:
            servos.close()
        log.close({"ended": "no peer"})
        raise UserError(
            f"no HEARTBEAT from a flight controller on {args.fc} within "
            f"{args.wait_peer:g} s (is it running and pointed at this port?)"
        )
    session = Session(rocket, fc, options, servos=servos, log=log)
    summary = session.run()
    if args.json:
        json.dump(summary, sys.stdout, indent=2, default=str)
        print()
    else:
        from hil.commands.fly import format_summary

        print(format_summary(summary))
        print(f"logs: {summary['run_dir']}")
    return {"completed": 0, "interrupted": 130, "terminated": 143}.get(summary["ended"], 1)


def open_can_servos(rocket, args, log, seed: int):
    """The CAN servo side from [can] and --can/--can-mode, or None (simulated servos)."""
    from dataclasses import replace

    from hil.can_servos import CanServos
    from hil.errors import UserError
    from links.can.config import validate_can_config

    cfg = rocket.can
    if cfg is None and args.can is None:
        return None
    if cfg is None:
        raise UserError(
            f"--can {args.can}: {rocket.path} has no [can] table saying which "
            "servo drives which fin ([[can.servos]] fins, index, node_id, "
            "actuator_id)"
        )
    if args.can:
        cfg = cfg.with_url(args.can)
    if args.can_mode:
        cfg = replace(cfg, mode=args.can_mode)
    validate_can_config(cfg, rocket.path)
    if cfg.mode == "simulated":
        if args.can and not args.can_mode:
            raise UserError(
                f'--can {args.can}: {rocket.path} sets [can] mode = "simulated" (no CAN); '
                "say which bench mode the bus is for with --can-mode sim-drives or "
                "--can-mode fc-drives"
            )
        return None

    def on_event(e) -> None:
        log.event(e.t, "servo_health", servo=e.servo, kind=e.kind, detail=e.detail)

    return CanServos(
        cfg,
        rocket.airframe,
        rocket.servo,
        rocket.servo_map(),
        time.monotonic,
        log.path("can.log"),
        host_mocks=args.mock_servos,
        mock_seed=seed,
        on_event=on_event,
    )

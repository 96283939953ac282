"""Run loopback DroneCAN servo nodes on a CAN bus, in real time."""

from __future__ import annotations

import argparse

from hil.commands.can_options import add_can_servo_arguments
from hil.errors import UserError
from hil.process.stop_signals import Stop, stop_on_signals
from links.can.bus import open_bus_url
from links.can.config import parse_servo_list


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options."""
    add_can_servo_arguments(parser, "mock-servos")
    parser.add_argument("--status-rate", type=float, default=100.0, help="Status rate, Hz")
    parser.add_argument(
        "--max-deflection",
        type=float,
        help="UNITLESS full scale, deg (default: the config's, else 20)",
    )
    parser.add_argument(
        "--fail",
        default="",
        metavar="ACT:KIND,...",
        help="inject failures: stuck, slow, noisy, silent, intermittent, wrong-sign, offline",
    )
    parser.add_argument("--duration", type=float, help="seconds to run (default: until Ctrl-C)")


def _failures(text: str, kinds: tuple[str, ...]) -> list[tuple[int, str]]:
    out = []
    for item in (p.strip() for p in text.split(",") if p.strip()):
        act, _, kind = item.partition(":")
        try:
            a = int(act)
        except ValueError:
            a = -1
        if a < 0 or kind not in kinds:
            raise UserError(
                f"--fail {item!r}: expected ACT:KIND with KIND one of {', '.join(kinds)}"
            )
        out.append((a, kind))
    return out


def servo_set(args: argparse.Namespace):
    """(bus URL, servos, servo dynamics, UNITLESS full scale deg) from --config / --servo."""
    from dynamics.actuators import ServoParams

    if args.config:
        from hil.openrocket.rocket_source import load_rocket

        rocket = load_rocket(args.config, args.motor)
        cfg = rocket.can
        if cfg is None or not cfg.servos:
            raise UserError(f"--config {args.config}: no [[can.servos]] in the rocket file")
        if args.servo:
            raise UserError("--servo and --config: give one of them")
        url = args.can or cfg.url
        full = max(s.max_deflection_deg for s in cfg.servos)
        return url, cfg.servos, rocket.servo, args.max_deflection or full
    if not args.servo:
        raise UserError("give --config ROCKET or --servo NODE:ACT,...")
    if not args.can:
        raise UserError("--can INTERFACE:CHANNEL is needed without --config")
    return args.can, parse_servo_list(args.servo), ServoParams(), args.max_deflection or 20.0


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from links.mocks.mock_servos import FAILURES, MockServoNodes

    url, servos, params, full_scale = servo_set(args)
    if not args.status_rate > 0.0:
        raise UserError(f"--status-rate must be positive, got {args.status_rate}")
    failures = _failures(args.fail, FAILURES)
    acts = {s.actuator_id for s in servos}
    for a, _ in failures:
        if a not in acts:
            raise UserError(f"--fail: no servo with actuator {a} in --servo")
    bus = open_bus_url(url)
    stopped = None
    try:
        mock = MockServoNodes(
            bus,
            [(s.node_id, s.actuator_id, params) for s in servos],
            status_rate_hz=args.status_rate,
            unitless_full_scale_deg=full_scale,
        )
        for a, kind in failures:
            mock.inject(a, kind)
        names = ", ".join(f"{s.node_id}:{s.actuator_id}" for s in servos)
        with stop_on_signals():  # SIGTERM, SIGHUP: the same clean end, exit 143 or 129
            try:
                print(f"mock-servos: serving {names} on {url}; Ctrl-C to stop", flush=True)
                mock.run_realtime(duration_s=args.duration)
            except KeyboardInterrupt:
                pass
            except Stop as exc:
                stopped = exc
        print(f"mock-servos: {mock.commands_received} ArrayCommands received", flush=True)
    finally:
        bus.shutdown()
    if stopped is not None:
        raise stopped
    return 0

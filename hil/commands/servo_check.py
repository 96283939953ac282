"""Move each CAN fin servo in turn and show commanded vs measured deflection."""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

from hil.commands.can_options import add_can_servo_arguments
from hil.errors import UserError
from links.can.bus import open_bus_url, open_config_bus
from links.can.capture import BusCapture
from links.can.config import CanConfig, parse_servo_list, validate_can_config
from links.can.servo_link import CanServoLink

_STEP_S = 0.005


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options."""
    add_can_servo_arguments(parser, "servo-check")
    parser.add_argument(
        "--bitrate", type=int, default=1_000_000, help="bus bitrate, bit/s (default 1000000)"
    )
    parser.add_argument(
        "--node-id", type=int, default=100, help="our DroneCAN node ID (default 100)"
    )
    parser.add_argument(
        "--angles",
        default="5,-5,0",
        metavar="DEG[,DEG...]",
        help="fin deflections to visit in turn, deg, comma-separated (default 5,-5,0)",
    )
    parser.add_argument(
        "--dwell", type=float, default=0.6, metavar="S", help="time at each angle, s (default 0.6)"
    )
    parser.add_argument(
        "--rate", type=float, default=50.0, metavar="HZ", help="command rate, Hz (default 50)"
    )
    parser.add_argument("--command-type", choices=("position", "unitless"), default="position")
    parser.add_argument(
        "--max-deflection",
        type=float,
        default=20.0,
        metavar="DEG",
        help="UNITLESS full scale, deg (with --servo; default 20)",
    )
    parser.add_argument(
        "--tolerance",
        type=float,
        default=1.0,
        metavar="DEG",
        help="pass band: |measured - commanded| within it is ok, deg (default 1.0)",
    )
    parser.add_argument("--capture", metavar="FILE", help="write the bus to a .log/.blf file")
    parser.add_argument(
        "--with-mock",
        action="store_true",
        help="run loopback servo nodes in-process on the same bus (simulated clock, no waits)",
    )


def _angles(text: str) -> list[float]:
    try:
        return [float(a) for a in text.split(",") if a.strip()]
    except ValueError:
        raise UserError(f"--angles {text!r}: expected degrees separated by commas") from None


def check_config(args: argparse.Namespace):
    """(CanConfig, servo dynamics for --with-mock) from --config or the options."""
    from dynamics.actuators import ServoParams

    if not args.dwell > 0.0 or not args.rate > 0.0:
        raise UserError("--dwell and --rate must be positive")
    if args.config:
        from hil.openrocket.rocket_source import load_rocket

        if args.servo:
            raise UserError("--servo and --config: give one of them")
        rocket = load_rocket(args.config, args.motor)
        if rocket.can is None or not rocket.can.servos:
            raise UserError(f"--config {args.config}: no [[can.servos]] in the rocket file")
        cfg = dataclasses.replace(
            rocket.can,
            mode="sim-drives",
            command_rate_hz=args.rate,
            feedback_timeout_s=max(rocket.can.feedback_timeout_s, 3.0 / args.rate),
        )
        if args.can:
            cfg = cfg.with_url(args.can)
        validate_can_config(cfg, args.config)
        return cfg, rocket.servo
    if not args.servo or not args.can:
        raise UserError("give --config ROCKET, or --can URL and --servo NODE:ACT[:SIGN],...")
    servos = tuple(
        dataclasses.replace(s, max_deflection_deg=args.max_deflection)
        for s in parse_servo_list(args.servo)
    )
    cfg = CanConfig(
        bitrate=args.bitrate,
        node_id=args.node_id,
        command_rate_hz=args.rate,
        command_type=args.command_type,
        feedback_timeout_s=max(0.1, 3.0 / args.rate),
        servos=servos,
    ).with_url(args.can)
    validate_can_config(cfg, "servo-check options")
    return cfg, ServoParams()


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    angles = _angles(args.angles)
    cfg, params = check_config(args)
    servos = cfg.servos
    bus = open_config_bus(cfg)
    mock = mock_bus = capture = link = None
    sim_t = [0.0]
    verdicts: list[list[str]] = [[] for _ in servos]
    answered = [False] * len(servos)
    try:  # from here on every exit shuts the buses down
        if args.with_mock:
            from links.mocks.mock_servos import MockServoNodes

            mock_bus = open_bus_url(cfg.url)
            mock = MockServoNodes(
                mock_bus,
                [(s.node_id, s.actuator_id, params) for s in servos],
                unitless_full_scale_deg=max(s.max_deflection_deg for s in servos),
            )
            clock = lambda: sim_t[0]  # noqa: E731
        else:
            t0 = time.monotonic()
            clock = lambda: time.monotonic() - t0  # noqa: E731
        capture = BusCapture(args.capture, clock) if args.capture else None
        link = CanServoLink(cfg, bus, clock, capture)
        n = len(servos)
        print(f"{'fin':10} {'node:act':>8} {'commanded':>10} {'measured':>10}  result")
        for i, s in enumerate(servos):
            for a in angles:
                goal = [0.0] * n
                goal[i] = math.radians(a)
                t_end = clock() + args.dwell
                readings = link.poll(clock())
                while clock() < t_end:
                    t = clock()
                    link.command(t, goal)
                    if mock is not None:
                        mock.step(t)
                    readings = link.poll(t)
                    answered[i] = answered[i] or math.isfinite(readings[i].age_s)
                    if mock is not None:
                        sim_t[0] += _STEP_S
                    else:
                        time.sleep(_STEP_S)
                r = readings[i]
                # a measurement only once a Status has come (before, the link reads 0)
                fresh = r.source == "measured" and math.isfinite(r.age_s)
                meas = math.degrees(r.deflection) if fresh else math.nan
                verdict = _verdict(a, meas, args.tolerance)
                verdicts[i].append(verdict)
                shown = f"{meas:>+6.2f} deg" if math.isfinite(meas) else f"{'--':>10}"
                node = f"{s.node_id:>4}:{s.actuator_id:<3}"
                print(f"{s.name:10} {node} {a:>+6.2f} deg {shown}  {verdict}", flush=True)
        for e in link.events:
            if e.kind != "policy":  # what a run would fly on: nothing flies here
                print(f"  health: {e}")
    finally:
        if link is not None:
            link.close()
        if capture is not None:
            capture.close()
        bus.shutdown()
        if mock_bus is not None:
            mock_bus.shutdown()
    print(outcome(cfg, verdicts, answered, link.frames_received))
    return 0 if all(v == "ok" for vs in verdicts for v in vs) else 1


def _verdict(commanded: float, measured: float, tolerance: float) -> str:
    if math.isnan(measured):
        return "NO FEEDBACK"
    if abs(measured - commanded) <= tolerance:
        return "ok"
    if commanded != 0.0 and abs(measured + commanded) <= tolerance:
        return "REVERSED (check sign)"
    return "MISMATCH"


def outcome(
    cfg: CanConfig, verdicts: list[list[str]], answered: list[bool], frames_received: int
) -> str:
    """The closing lines: every servo follows, which servos failed and how, or, when none
    answered, which node IDs were expected and what to check."""
    servos = cfg.servos
    if not any(answered):
        nodes = ", ".join(f"{s.node_id} ({s.name}, actuator {s.actuator_id})" for s in servos)
        heard = (
            f"{frames_received} frames were received, none an actuator Status from these "
            "servos: check their node and actuator IDs"
            if frames_received
            else "nothing at all was received on the bus"
        )
        return "\n".join(
            [
                f"servo-check: no servo answered on {cfg.url}; expected actuator Status "
                f"from node {nodes}",
                f"  {heard}",
                "  check:",
                *(f"  - {h}" for h in _hints(cfg)),
            ]
        )
    failed = [
        (s, vs, ok)
        for s, vs, ok in zip(servos, verdicts, answered, strict=True)
        if any(v != "ok" for v in vs)
    ]
    if not failed:
        return f"servo-check: all servos follow ({len(servos)} of {len(servos)})"
    parts = []
    for s, vs, ok in failed:
        why = "no feedback at all" if not ok else ", ".join(sorted({v for v in vs if v != "ok"}))
        parts.append(f"{s.name} (node {s.node_id}): {why}")
    steps = sum(v != "ok" for vs in verdicts for v in vs)
    total = sum(len(vs) for vs in verdicts)
    return (
        f"servo-check: {len(failed)} of {len(servos)} servos failed "
        f"({steps} of {total} steps): " + "; ".join(parts)
    )


def _hints(cfg: CanConfig) -> list[str]:
    if cfg.interface == "virtual":
        return [
            "nothing answers on a virtual bus by itself: add --with-mock (loopback servos "
            "in this process)",
            "virtual buses do not cross processes: for `rocket-hil mock-servos` in another "
            "process use a udp_multicast bus for both",
        ]
    hints = [
        "the servos are powered and wired to this bus (CAN_H/CAN_L, 120 ohm termination "
        "at both ends)",
        f"their bitrate matches the bus ({cfg.bitrate} bit/s configured)",
        "their node IDs and actuator IDs match [[can.servos]] (or --servo)",
    ]
    if cfg.interface == "socketcan":
        hints.append(f"`ip -details link show {cfg.channel}` shows it UP and ERROR-ACTIVE")
    return hints

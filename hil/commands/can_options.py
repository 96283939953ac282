"""The CAN bus options the servo commands share (``mock-servos``, ``servo-check``)."""

from __future__ import annotations

import argparse

from hil.commands.motor_option import add_motor_argument

# per command: what --config does with the rocket file, and the --servo list's form
_SERVOS = {
    "mock-servos": (
        "serve the rocket file's [[can.servos]] with its [servo] dynamics",
        "NODE:ACT,...",
        "the servos to serve (without --config)",
    ),
    "servo-check": (
        "check the rocket file's [[can.servos]] with its [can] settings and mapping",
        "NODE:ACT[:SIGN],...",
        "servos in fin order (without --config)",
    ),
}


def add_can_servo_arguments(parser: argparse.ArgumentParser, command: str) -> None:
    """--can, --config and --servo: which bus, and the servos from a rocket file or a list."""
    config_help, servo_metavar, servo_help = _SERVOS[command]
    parser.add_argument(
        "--can", metavar="URL", help="INTERFACE:CHANNEL (default: the rocket file's [can])"
    )
    parser.add_argument("--config", metavar="ROCKET", help=config_help)
    add_motor_argument(parser)
    parser.add_argument("--servo", metavar=servo_metavar, help=servo_help)

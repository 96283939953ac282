"""The CAN bus options the servo commands share (``mock-servos``, ``servo-check``)."""

from __future__ import annotations

import argparse


def add_can_servo_arguments(
    parser: argparse.ArgumentParser, config_help: str, servo_metavar: str, servo_help: str
) -> None:
    """--can, --config and --servo: which bus, and the servos from a rocket file or a list."""
    parser.add_argument(
        "--can", metavar="URL", help="INTERFACE:CHANNEL (default: the rocket file's [can])"
    )
    parser.add_argument("--config", metavar="ROCKET", help=config_help)
    parser.add_argument("--servo", metavar=servo_metavar, help=servo_help)

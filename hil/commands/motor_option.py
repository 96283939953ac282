"""The ``--motor`` option of every command that takes a rocket, so an OpenRocket design
(``.ork``) flies with the thrust curve it names."""

from __future__ import annotations

import argparse

MOTOR_HELP = (
    "with an OpenRocket design (.ork): its motor's RASP .eng thrust curve (default: an .eng "
    "file beside the design, or in motors/ there, whose header names its motor)"
)


def add_motor_argument(p: argparse.ArgumentParser) -> None:
    """``--motor FILE.eng`` for a command whose rocket may be an ``.ork``."""
    p.add_argument("--motor", metavar="FILE.eng", help=MOTOR_HELP)

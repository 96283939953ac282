"""Export a rocket file as an OpenRocket design (.ork) to look at it in OpenRocket.

Geometry, fins, mass and CG (as the stage's overrides), the motor mount, rail buttons,
parachutes and one simulation are written; what OpenRocket cannot hold is listed on stderr.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.commands.motor_option import add_motor_argument
from hil.errors import UserError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("config", help="rocket file (TOML) or OpenRocket design (.ork)")
    add_motor_argument(p)
    p.add_argument("-o", "--output", required=True, metavar="DESIGN.ork", help="file to write")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from hil.commands.fly import warn
    from hil.commands.import_ork import plural
    from hil.openrocket.export import export_design
    from hil.openrocket.rocket_source import load_rocket

    rocket = load_rocket(args.config, args.motor)
    warnings: list[str] = []
    data = export_design(rocket, warnings)
    try:
        Path(args.output).write_bytes(data)
    except OSError as exc:
        raise UserError(f"-o {args.output}: cannot write ({exc.strerror})") from None
    warn(warnings, "export")
    print(f"{args.output} written from {args.config} ({plural(len(warnings), 'warning')})")
    return 0

"""Import an OpenRocket design (.ork) as a rocket file: geometry, mass, motor, launch, recovery.

Everything the import approximated or could not carry over is listed on stderr and as
comments at the top of the written TOML. The written file is loaded back through the
normal rocket-file loader before the command succeeds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.errors import UserError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("design", help="OpenRocket design file (.ork: ZIP, gzip or plain XML)")
    p.add_argument("-o", "--output", required=True, metavar="ROCKET.toml", help="file to write")
    p.add_argument(
        "--motor",
        metavar="FILE.eng",
        help="RASP thrust curve (default: an .eng file beside the design naming its motor)",
    )
    p.add_argument(
        "--simulation",
        type=int,
        default=1,
        metavar="N",
        help="take the motor configuration, launch and wind from the N-th stored simulation "
        "(default 1)",
    )


def render(imported, source: str) -> str:
    """The TOML text: a header naming the source, the warnings as comments, the tables."""
    from hil.toml_write import dumps

    lines = [
        f"# Imported from {source} (OpenRocket format {imported.version}, "
        f"created by {imported.creator}) by rocket-hil import.",
    ]
    if imported.warnings:
        lines.append("# Approximated or not carried over:")
        lines += [f"#   - {w}" for w in imported.warnings]
    return "\n".join(lines) + "\n\n" + dumps(imported.data)


def run(args: argparse.Namespace) -> int:
    from hil.commands.fly import warn
    from hil.config import load_rocket
    from hil.openrocket.design import import_design

    out = Path(args.output)
    if args.simulation < 1:
        raise UserError(f"--simulation {args.simulation}: expected a simulation number >= 1")
    imported = import_design(args.design, out, args.motor, args.simulation)
    text = render(imported, Path(args.design).name)
    tmp = out.with_name(out.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        load_rocket(tmp)  # the result must be a rocket file we fly
        tmp.replace(out)
    except OSError as exc:
        raise UserError(f"-o {out}: cannot write ({exc.strerror})") from None
    finally:
        tmp.unlink(missing_ok=True)
    warn(imported.warnings, "import")
    print(f"{out} written from {args.design} ({len(imported.warnings)} warnings)")
    return 0

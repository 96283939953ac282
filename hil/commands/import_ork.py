"""Import an OpenRocket design (.ork) as a rocket file: geometry, mass, motor, launch, recovery.

Everything the import approximated or could not carry over is listed on stderr and as
comments at the top of the written TOML. The written file is loaded back through the
normal rocket-file loader before the command succeeds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.errors import ConfigError, UserError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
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
    p.add_argument(
        "--compare",
        action="store_true",
        help="fly the imported rocket to apogee and print OpenRocket's stored results beside ours",
    )


# (OpenRocket's <flightdata> attribute, our fly summary key, label, unit)
COMPARED = (
    ("maxaltitude", "apogee_m", "apogee", "m"),
    ("timetoapogee", "t_apogee_s", "time to apogee", "s"),
    ("maxvelocity", "max_speed_mps", "max speed", "m/s"),
    ("maxmach", "max_mach", "max Mach", ""),
    ("maxacceleration", "max_accel_mps2", "max acceleration", "m/s^2"),
    ("launchrodvelocity", "rail_exit_speed_mps", "rail exit speed", "m/s"),
)


def compare_table(flightdata: dict, summary: dict) -> str:
    """OpenRocket's stored figures beside ours, with the difference in per cent."""
    width = max(len(f"{label} ({unit})" if unit else label) for _, _, label, unit in COMPARED)
    lines = [f"{'':<{width}} {'OpenRocket':>11} {'rocket-hil':>11} {'diff':>8}"]
    for attr, key, label, unit in COMPARED:
        theirs, ours = flightdata.get(attr), summary.get(key)
        if theirs is None or ours is None:
            continue
        diff = f"{100.0 * (ours - theirs) / theirs:+7.1f}%" if theirs else "     n/a"
        name = f"{label} ({unit})" if unit else label
        lines.append(f"{name:<{width}} {theirs:11.4g} {ours:11.4g} {diff:>8}")
    return "\n".join(lines)


def fly_to_apogee(path: Path) -> dict:
    """Fly the imported rocket file to apogee: the figures --compare sets beside OpenRocket's."""
    from dynamics.offline import fly
    from dynamics.summary import FlightStats
    from hil.config.flight_setup import build_simulation
    from hil.openrocket.rocket_source import load_rocket

    sim = build_simulation(load_rocket(path), staged=True)  # a staged rocket flies its stages
    stats = FlightStats(sim)
    fly(sim, until="apogee", dt=0.02, on_step=stats.update)
    return stats.result()


def plural(n: int, word: str) -> str:
    """``1 warning``, ``2 warnings``, ``no warnings``."""
    return f"no {word}s" if n == 0 else f"{n} {word}" + ("" if n == 1 else "s")


def render(imported, source: str) -> str:
    """The TOML text: a header naming the source, the warnings as comments, the tables."""
    from hil.config.toml_write import dumps

    lines = [
        f"# Imported from {source} (OpenRocket format {imported.version}, "
        f"created by {imported.creator}) by rocket-hil import.",
    ]
    if imported.warnings:
        lines.append("# Approximated or not carried over:")
        lines += [f"#   - {w}" for w in imported.warnings]
    return "\n".join(lines) + "\n\n" + dumps(imported.data)


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from hil.commands.fly import warn
    from hil.openrocket.design import import_design
    from hil.openrocket.rocket_source import load_rocket

    out = Path(args.output)
    if args.simulation < 1:
        raise UserError(f"--simulation {args.simulation}: expected a simulation number >= 1")
    imported = import_design(args.design, out, args.motor, args.simulation)
    text = render(imported, Path(args.design).name)
    tmp = out.with_name(out.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        try:
            load_rocket(tmp)  # the result must be a rocket file we fly
        except ConfigError as exc:
            raise UserError(
                f"{args.design}: the imported rocket is refused: "
                + str(exc).removeprefix(f"{exc.file}: ")
            ) from None
        tmp.replace(out)
    except OSError as exc:
        raise UserError(f"-o {out}: cannot write ({exc.strerror})") from None
    finally:
        tmp.unlink(missing_ok=True)
    warn(imported.warnings, "import")
    print(f"{out} written from {args.design} ({plural(len(imported.warnings), 'warning')})")
    if args.compare and not imported.flightdata:
        print(
            f"--compare: nothing to compare: simulation {args.simulation} of {args.design} "
            "holds no stored results (run it in OpenRocket, save the design, import again)"
        )
    elif args.compare:
        print(compare_table(imported.flightdata, fly_to_apogee(out)))
    return 0

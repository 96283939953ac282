"""The ``rocket-hil`` command line.

Start-up stays short: ``rocket-hil --help`` imports no command, and a command imports only
its own module (which imports what it needs inside ``run``).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from hil.errors import UserError
from hil.process.exit_codes import SIGPIPE, USER_ERROR, WRITE_FAILED
from hil.process.stop_signals import Stop

# subcommand -> (module with add_arguments(parser) and run(args) -> int, one-line help);
# the order: design and fly; HIL runs, missions, replays; control design; bench tools.
# The help is the first paragraph of the module's docstring (a test keeps them equal).
COMMANDS = {
    "analyze": (
        "hil.commands.analyze",
        "Aerodynamic analysis of a rocket file: components, CP, static margin, every derivative.",
    ),
    "fly": (
        "hil.commands.fly",
        "Fly a rocket file from the pad to apogee or the ground, with no hardware attached.",
    ),
    "import": (
        "hil.commands.import_ork",
        "Import an OpenRocket design (.ork) as a rocket file: geometry, mass, motor, launch, "
        "recovery.",
    ),
    "export": (
        "hil.commands.export_ork",
        "Export a rocket file as an OpenRocket design (.ork) to look at it in OpenRocket.",
    ),
    "campaign": (
        "hil.commands.campaign",
        "Fly a dispersion campaign: many offline flights with varied inputs, and their spread.",
    ),
    "run": (
        "hil.commands.run",
        "Fly a rocket with a flight controller in the loop over MAVLink (HIL).",
    ),
    "mission": (
        "hil.commands.mission",
        "Run a scripted mission: events and faults injected, expectations checked.",
    ),
    "demo": (
        "hil.commands.demo",
        "The one-command demo: a loopback FC and CAN servos fly the canard rocket, a servo sticks.",
    ),
    "replay": (
        "hil.commands.replay",
        "Replay a recorded run (or a .tlog) through the physics; what-ifs; two runs side by side.",
    ),
    "scorecard": (
        "hil.commands.scorecard",
        "Score what the flight computer believed against the truth: its estimate from the "
        "run's telemetry (or its ULog) against the state log.",
    ),
    "linearize": (
        "hil.commands.linearize",
        "Linearise a rocket about a flight condition: A, B, modes, transfer functions, margins.",
    ),
    "schedule": (
        "hil.commands.schedule",
        "Tabulate linear models along the trajectory for gain scheduling (CSV, JSON, C header).",
    ),
    "fc-check": (
        "hil.commands.fc_check",
        "Check a flight computer against the contract (docs/flight-computer.md), rule by rule.",
    ),
    "mock-fc": (
        "hil.commands.mock_fc",
        "Run the loopback flight controller against a simulator (a bench check before the "
        "real FC).",
    ),
    "mock-servos": (
        "hil.commands.mock_servos",
        "Run loopback DroneCAN servo nodes on a CAN bus, in real time.",
    ),
    "servo-check": (
        "hil.commands.servo_check",
        "Move each CAN fin servo in turn and show commanded vs measured deflection.",
    ),
    "bench": (
        "hil.commands.bench",
        "Measure speed against the README's aims: one RK4 step, a flight to apogee, the HIL "
        "loop against the mock FC in another process, the bench case (real time with four "
        "CAN servos in a third process, ``hil.commands.bench_can``), the CAN servo path.",
    ),
}


# subcommand -> its reference page, named at the end of its --help (tests/test_docs_links.py)
DOCS = {
    "analyze": "docs/commands/analyze-fly.md",
    "fly": "docs/commands/analyze-fly.md",
    "import": "docs/commands/openrocket.md",
    "export": "docs/commands/openrocket.md",
    "campaign": "docs/commands/campaign.md",
    "run": "docs/commands/run.md",
    "mission": "docs/commands/mission.md",
    "demo": "docs/commands/mission.md",
    "replay": "docs/commands/replay.md",
    "scorecard": "docs/commands/scorecard.md",
    "linearize": "docs/commands/linear.md",
    "schedule": "docs/commands/linear.md",
    "fc-check": "docs/flight-computer.md",
    "mock-fc": "docs/commands/run.md",
    "mock-servos": "docs/commands/can-servos.md",
    "servo-check": "docs/commands/can-servos.md",
    "bench": "docs/speed.md",
}


def _chosen(argv: list[str]) -> str | None:
    """The subcommand named on the command line (the top level takes no option values)."""
    for arg in argv:
        if arg == "--":
            return None
        if not arg.startswith("-"):
            return arg if arg in COMMANDS else None
    return None


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; only the subcommand named in ``argv`` gets its arguments (and its module
    imported). With ``argv`` None every subcommand is complete (for documentation tools)."""
    parser = argparse.ArgumentParser(
        prog="rocket-hil", description="Hardware-in-the-loop 6DOF simulator for finned rockets."
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = _chosen(argv) if argv is not None else None
    for name, (modname, help_text) in COMMANDS.items():
        p = sub.add_parser(
            name, help=help_text, description=help_text, epilog=f"Reference: {DOCS[name]}"
        )
        if argv is None or name == chosen:
            mod = importlib.import_module(modname)
            mod.add_arguments(p)
            p.set_defaults(_run=mod.run)
    return parser


SIGPIPE_EXIT = SIGPIPE  # 141: what the shell reports for `yes | head -1`'s yes


def main(argv: list[str] | None = None) -> int:
    """Run one command; its exit code. A reader that closes the pipe early (``| head``)
    ends the command quietly with 141, as a Unix tool killed by SIGPIPE. Output that
    cannot be written (stdout on a full disk, closed, a terminal gone) is dropped, the
    command runs to its end, and one line on stderr says so: exit 74 (or the command's
    own code when it failed on its own)."""
    from hil.process.std_streams import Guarded

    streams = Guarded()
    exit_exc: SystemExit | None = None
    try:
        try:
            try:
                rc = _main(argv)
            except SystemExit as exc:  # argparse's --help and usage exits
                exit_exc, rc = exc, exc.code
            finally:
                sys.stdout.flush()
        except BrokenPipeError:
            _drop_stdout()
            return SIGPIPE_EXIT
    finally:
        streams.restore()
    if streams.stdout.error is not None:
        _drop_stdout()  # what the interpreter still holds for stdout goes nowhere
        rc = _output_lost(argv, streams.stdout.error, rc)
        exit_exc = None if exit_exc is None else SystemExit(rc)
    if exit_exc is not None:
        raise exit_exc
    return rc


def _output_lost(argv: list[str] | None, error: OSError, rc) -> int:
    """Say on stderr (where it can be) that stdout was lost; the exit code: 74, or the
    command's own when it was not 0."""
    from hil.process.std_streams import describe

    name = _chosen(sys.argv[1:] if argv is None else list(argv))
    prefix = f"rocket-hil {name}" if name else "rocket-hil"
    text = f"{prefix}: error: cannot write the output (stdout): {describe(error)}"
    try:
        if sys.stderr is not None:  # None: closed when the command started
            print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass  # stderr is gone too
    code = rc if isinstance(rc, int) else (0 if rc is None else USER_ERROR)
    return WRITE_FAILED if code == 0 else code


def _drop_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's last flush cannot fail again."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return  # not a real file (captured in-process): nothing is flushed at exit
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def _main(argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if args.version:
        from hil import __version__

        print(__version__)
        return 0
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except UserError as exc:
        sys.stdout.flush()
        print(f"rocket-hil {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"rocket-hil {args.command}: interrupted", file=sys.stderr)
        return 130
    except Stop as exc:  # SIGTERM or SIGHUP where the command asked for a clean end
        how = exc.signal_name or "SIGTERM"
        print(f"rocket-hil {args.command}: terminated ({how})", file=sys.stderr)
        return exc.exit_code

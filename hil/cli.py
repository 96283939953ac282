"""The ``rocket-hil`` command line."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from hil.errors import UserError

# subcommand -> module with add_arguments(parser) and run(args) -> int
COMMANDS = {  # design and fly; HIL runs, missions, replays; control design; bench tools
    "analyze": "hil.commands.analyze",
    "fly": "hil.commands.fly",
    "run": "hil.commands.run",
    "mission": "hil.commands.mission",
    "demo": "hil.commands.demo",
    "replay": "hil.commands.replay",
    "linearize": "hil.commands.linearize",
    "schedule": "hil.commands.schedule",
    "mock-fc": "hil.commands.mock_fc",
    "mock-servos": "hil.commands.mock_servos",
    "servo-check": "hil.commands.servo_check",
    "bench": "hil.commands.bench",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rocket-hil", description="Hardware-in-the-loop 6DOF simulator for finned rockets."
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, modname in COMMANDS.items():
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=" ".join(mod.__doc__.strip().split("\n\n")[0].split()))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


SIGPIPE_EXIT = 141  # 128 + SIGPIPE: what the shell reports for `yes | head -1`'s yes


def main(argv: list[str] | None = None) -> int:
    """Run one command; its exit code. A reader that closes the pipe early (``| head``)
    ends the command quietly with 141, as a Unix tool killed by SIGPIPE."""
    try:
        try:
            rc = _main(argv)
        finally:
            sys.stdout.flush()  # argparse's --help and usage exits too
    except BrokenPipeError:
        _drop_stdout()
        return SIGPIPE_EXIT
    return rc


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
    parser = build_parser()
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

"""The one-command demo: a loopback FC and CAN servos fly the canard rocket, a servo sticks."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument(
        "--out",
        default="demo-runs",
        metavar="DIR",
        help="folder for the run folder (default ./demo-runs)",
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--junit", metavar="FILE.xml", help="also write a JUnit XML report")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    import sys

    from hil.commands.mission import report
    from hil.config.configs_path import shipped_config
    from hil.errors import UserError
    from hil.missions.mission_file import load_mission
    from hil.missions.mission_run import MissionRunner

    mission = load_mission(shipped_config("missions/demo.toml"))
    print(
        "rocket-hil demo: the canard rocket, the loopback flight controller over MAVLink "
        "(TCP, lockstep), loopback DroneCAN servos (sim-drives), a canard servo sticks "
        "after burnout; about 30 s, a progress line every 5 s",
        file=sys.stderr,
        flush=True,
    )
    runner = MissionRunner(mission, args.out, progress=True)
    outcomes, summary = runner.run()
    try:
        from hil.reports.run_plots import plot_run

        png = plot_run(
            summary["run_dir"],
            f"{summary['run_dir']}/flight.png",
            "rocket-hil demo: canard rocket, stuck canard servo",
        )
        summary["plot"] = str(png)
    except UserError as exc:  # no matplotlib: everything else is still there
        print(f"rocket-hil demo: no plot ({exc})", file=sys.stderr)
    code = report(mission, outcomes, summary, args.json, args.junit)
    if not args.json:
        if runner.scorecard is not None:
            from hil.scorecard.score import text_report

            print(text_report(runner.scorecard.report))
            print(f"(in full: rocket-hil scorecard {summary['run_dir']} [--json] [--plot DIR])")
        print(
            "the run folder holds: telemetry.tlog (MAVLink, with the FC's estimate), can.log "
            "(CAN capture), state.f64 (true state), events.jsonl, summary.json"
        )
    return code

"""Run a scripted mission: events and faults injected, expectations checked."""

from __future__ import annotations

import argparse
import json
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--junit", metavar="FILE.xml", help="write a JUnit XML report")
    p.add_argument("--out", default="runs", metavar="DIR", help="folder for the run folder")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--status", action="store_true", help="show the live status line")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from hil.missions.mission_file import load_mission
    from hil.missions.mission_run import MissionRunner
    from hil.process.stop_signals import Stop

    mission = load_mission(args.mission)
    try:
        outcomes, summary = MissionRunner(mission, args.out, status=args.status).run()
    except Stop as exc:
        how = exc.signal_name or "SIGTERM"
        print(f"rocket-hil mission: terminated ({how}) before the flight", file=sys.stderr)
        return exc.exit_code
    return report(mission, outcomes, summary, args.json, args.junit)


EXIT_CODES = {"interrupted": 130, "terminated": 143}  # SIGHUP: 129 (hil.process.exit_codes)


def report(mission, outcomes, summary: dict, as_json: bool, junit: str | None) -> int:
    """Print (or as JSON, and JUnit XML if asked) a mission's outcomes; the exit code."""
    if junit:
        from hil.missions.junit import write_junit

        write_junit(
            junit, mission.name, outcomes, summary.get("wall_time_s") or 0.0, summary.get("run_dir")
        )
    from hil.commands.run import write_failure_line
    from hil.process.exit_codes import ended_exit_code

    cut = summary.get("ended") if summary.get("ended") in EXIT_CODES else None
    signal_name = summary.get("signal") or "SIGTERM"
    write_failed = write_failure_line(summary)
    passed = all(o.passed for o in outcomes) and cut is None and write_failed is None
    if as_json:
        out = {
            "passed": passed,
            "interrupted": cut is not None,
            "mission": mission.name,
            "run_dir": summary.get("run_dir"),
            "expectations": [
                {"name": o.name, "passed": o.passed, "value": o.value, "expected": o.detail}
                for o in outcomes
            ],
            "summary": summary,
        }
        json.dump(out, sys.stdout, indent=2, default=str)
        print()
    else:
        from hil.commands.fly import format_summary

        print(
            f"mission {mission.name}: {summary['ended']}, "
            f"{summary['sim_time_s']:.1f} s simulated in {summary['wall_time_s']:.1f} s"
        )
        for ev in summary.get("mission_events", []):
            print(f"  event  {ev['t_flight_s']:8.2f} s  {ev['do']}  ({ev['when']})")
        if cut is not None:
            print(
                f"  INTERRUPTED ({'Ctrl-C' if cut == 'interrupted' else signal_name}) at "
                f"{summary['sim_time_s']:.2f} s: the expectations were not judged; "
                "the values so far:"
            )
        for o in outcomes:
            value = f"{o.value:.4g}" if isinstance(o.value, float) else repr(o.value)
            verdict = "----" if cut is not None else ("PASS" if o.passed else "FAIL")
            print(f"  {verdict}  {o.name}: {value}  (expected {o.detail})")
        print(format_summary(summary))
        if summary.get("realtime_held") is False:
            from hil.commands.run import realtime_line

            print(realtime_line(summary["realtime"]))
        print(f"logs: {summary['run_dir']}")
        print("interrupted" if cut is not None else ("passed" if passed else "FAILED"))
    if write_failed is not None:
        print(f"rocket-hil mission: error: {write_failed}", file=sys.stderr)
    if cut is not None:
        how = "interrupted" if cut == "interrupted" else f"terminated ({signal_name})"
        print(f"rocket-hil mission: {how}", file=sys.stderr)
        return ended_exit_code(summary)
    if write_failed is not None:
        return ended_exit_code(summary)
    return 0 if passed else 1

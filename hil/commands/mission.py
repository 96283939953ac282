"""Run a scripted mission: events and faults injected, expectations checked."""

from __future__ import annotations

import argparse
import json
import re
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--junit", metavar="FILE.xml", help="write a JUnit XML report")
    p.add_argument("--out", default="runs", metavar="DIR", help="folder for the run folder")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument(
        "--status",
        action="store_true",
        help="show the live status line (else a short progress line every 5 s on stderr)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="plot the run: altitude, Mach, alpha, each moving fin (as the demo does)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from hil.missions.mission_file import load_mission
    from hil.missions.mission_run import MissionRunner
    from hil.process.stop_signals import Stop

    mission = load_mission(args.mission)
    print(
        f"rocket-hil mission {mission.name}: flying {mission.rocket.name} ({mission.clock} clock)",
        file=sys.stderr,
        flush=True,
    )
    runner = MissionRunner(mission, args.out, status=args.status, progress=not args.status)
    try:
        outcomes, summary = runner.run()
    except Stop as exc:
        how = exc.signal_name or "SIGTERM"
        print(f"rocket-hil mission: terminated ({how}) before the flight", file=sys.stderr)
        return exc.exit_code
    if args.plot and summary.get("flew") and summary.get("run_dir"):
        plot_mission(summary, args.plot, f"mission {mission.name}")
    return report(mission, outcomes, summary, args.json, args.junit)


def plot_mission(summary: dict, path: str, title: str) -> None:
    """The run's plot into ``path`` (its name in ``summary["plot"]``), or why not."""
    from hil.errors import UserError
    from hil.reports.run_plots import plot_run

    try:
        summary["plot"] = str(plot_run(summary["run_dir"], path, title))
    except UserError as exc:  # no matplotlib: everything else is still there
        print(f"rocket-hil mission: no plot ({exc})", file=sys.stderr)


def outcome_line(o) -> str:
    """``name: key = value unit  (expected >= N unit)``: every number with its unit."""
    from hil.missions.units import unit_of, with_unit

    unit = unit_of(o.key)

    def num(x) -> str:
        if isinstance(x, bool) or not isinstance(x, int | float):
            return repr(x)
        return with_unit(f"{x:.4g}", unit)

    value = (
        f"{num(o.value[0])} .. {num(o.value[1])}"
        if isinstance(o.value, list) and len(o.value) == 2
        else num(o.value)
    )
    expected = re.sub(r"(?<=[<>]= )(-?[\d.e+-]+)", lambda m: with_unit(m[1], unit), o.detail)
    key = f"{o.key} = " if o.key and o.key != o.name else ""
    return f"{o.name}: {key}{value}  (expected {expected})"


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
            print(f"  event  {ev['t_flight_s']:8.2f} s flight time  {ev['do']}  ({ev['when']})")
        if cut is not None:
            print(
                f"  INTERRUPTED ({'Ctrl-C' if cut == 'interrupted' else signal_name}) at "
                f"{summary['sim_time_s']:.2f} s: the expectations were not judged; "
                "the values so far:"
            )
        for o in outcomes:
            verdict = "----" if cut is not None else ("PASS" if o.passed else "FAIL")
            print(f"  {verdict}  {outcome_line(o)}")
        print(format_summary(summary))
        if summary.get("realtime_held") is False:
            from hil.commands.run import realtime_line

            print(realtime_line(summary["realtime"]))
        print(f"logs: {summary['run_dir']}")
        if summary.get("plot"):
            print(f"plot: {summary['plot']}")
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

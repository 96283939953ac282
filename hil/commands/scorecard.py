"""Score what the flight computer believed against the truth: its estimate from the run's
telemetry (or its ULog) against the state log.

Errors overall and per phase (pad, boost, coast, descent, landed): altitude, vertical
speed, horizontal position, attitude; the time the estimator declared its position
invalid in flight; each flight-computer decision with the truth at that moment; its
warnings. Exit 0 when scored, 2 for a folder that cannot be (no telemetry, not a run).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `rocket-hil run`")
    p.add_argument(
        "--ulog",
        metavar="FILE.ulg",
        default=None,
        help="score the flight computer's own ULog instead of the run's telemetry",
    )
    p.add_argument("--json", action="store_true", help="print the scorecard as JSON")
    p.add_argument(
        "--plot", metavar="DIR", default=None, help="write PNG plots to DIR (needs matplotlib)"
    )


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from hil.scorecard.score import score_run, text_report

    sc = score_run(args.run_dir, args.ulog)
    if args.plot:
        from hil.scorecard.plots import write_plots

        sc.report["plots"] = write_plots(sc, Path(args.plot))
    if args.json:
        from hil.runs.event_log import json_safe

        # a non-finite number (an unknown uncertainty) is written as null
        print(json.dumps(json_safe(sc.report, []), indent=2, allow_nan=False))
    else:
        print(text_report(sc.report))
        for p in sc.report.get("plots", []):
            print(f"  plot: {p}")
    return 0

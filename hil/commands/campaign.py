"""Fly a dispersion campaign: many offline flights with varied inputs, and their spread.

The campaign file names the rocket, the number of flights, the seed and the varied keys;
the result is the statistics of every summary key, the 1/2/3-sigma landing ellipses, the
apogee's 95 % confidence interval and each input's share of the spread, over the flights
that neither failed nor are suspect (hil/campaign/suspect.py), which are listed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from hil.errors import UserError
from hil.process.stop_signals import stop_on_signals

CI_BATCH = 50  # --until-ci checks after every 50 flights (fixed: any worker count stops alike)
CI_MIN_FLIGHTS = 20
LISTED = 20  # failed and suspect flights listed in the text output (all in --json)
STATS_EXCLUDE = ["failed", "suspect"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("file", metavar="FILE.toml", help="campaign file")
    p.add_argument("--flights", type=int, help="number of flights (overrides the file)")
    p.add_argument("--seed", type=int, help="campaign seed (overrides the file)")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=int, help="worker processes on this machine (default: every core)"
    )
    where.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run on an existing Dask distributed cluster (the optional 'cluster' extra)",
    )
    p.add_argument(
        "--out", metavar="DIR", help="campaign folder (inputs, outputs, summary; resumes)"
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--plot", metavar="DIR", help="write landing, apogee and sensitivity plots")
    p.add_argument(
        "--until-ci",
        type=float,
        metavar="METRES",
        help="stop adding flights once the 95 %% interval of the mean apogee is narrower",
    )
    p.add_argument(
        "--junit",
        metavar="FILE.xml",
        help="write a JUnit XML report: one case per flight and expectation",
    )
    fc = p.add_mutually_exclusive_group()
    fc.add_argument(
        "--fc",
        choices=("mock",),
        help="fly every flight in lockstep against the loopback flight computer",
    )
    fc.add_argument(
        "--fc-command",
        metavar="CMD",
        help="fly every flight against this program, started per flight ({port}, "
        "{instance}, {workdir}, {seed} filled in)",
    )
    p.add_argument(
        "--keep-runs",
        action="store_true",
        help="keep every flight's run folder (default: the failing flights' only)",
    )


def _check_args(args: argparse.Namespace) -> None:
    if args.flights is not None and not 1 <= args.flights <= 1_000_000:
        raise UserError(f"--flights {args.flights}: expected 1..1000000")
    if args.seed is not None and not 0 <= args.seed < 2**63:
        raise UserError(f"--seed {args.seed}: expected 0..2^63-1")
    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise UserError(f"--workers {args.workers}: expected 1..1024")
    if args.until_ci is not None and not args.until_ci > 0.0:
        raise UserError(f"--until-ci {args.until_ci}: expected a width in metres > 0")
    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://")):
        raise UserError(f"--scheduler {args.scheduler!r}: expected tcp://HOST:PORT")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from hil.campaign.sampling import flight_inputs, flight_rocket
    from hil.campaign.spec import load_campaign

    _check_args(args)
    campaign = load_campaign(args.file, args.fc, args.fc_command).with_overrides(
        args.flights, args.seed
    )
    indices = list(range(campaign.flights))
    inputs = {i: flight_inputs(campaign, i) for i in indices}
    fc_mode = campaign.fc is not None
    if fc_mode and args.until_ci:
        raise UserError(
            "--until-ci: for offline campaigns; a flight-computer campaign flies them all"
        )
    for i in indices:  # every flight's rocket is valid before anything flies
        flight_rocket(campaign, i, inputs[i])
    if fc_mode and args.scheduler:
        raise UserError(
            f"--scheduler with a flight computer ({campaign.path}: [campaign.fc], --fc or "
            "--fc-command): not supported yet; fly it on this machine's slots (no --scheduler)"
        )
    if args.scheduler:  # a peer that is no scheduler is refused before anything is written
        from hil.campaign.cluster import probe

        probe(args.scheduler)
    folder = None
    done: dict[int, dict] = {}
    previous: dict[int, dict] = {}
    if args.out:
        from hil.campaign.folder import Folder

        folder = Folder(args.out, campaign)
        previous = folder.done()  # a smaller --flights keeps the folder's other flights
        done = {i: r for i, r in previous.items() if i < campaign.flights}
        extra = {i: flight_inputs(campaign, i) for i in previous if i >= campaign.flights}
        written = {**inputs, **extra}
        if fc_mode:  # each flight's drawn faults beside its other inputs
            from hil.campaign.fc_flight import fault_draws

            written = {i: {**x, **fault_draws(campaign, i)[0]} for i, x in written.items()}
        folder.write_inputs(written)
    if campaign.mission_path is not None or fc_mode:
        from dataclasses import replace

        # each mission flight keeps its run folder (logs, telemetry, its rocket.toml); a
        # flight-computer flight its mission file too, to re-fly it alone
        run_dir = Path(args.out, "flights").resolve() if args.out else None
        if run_dir is None and fc_mode:
            import tempfile

            run_dir = Path(tempfile.mkdtemp(prefix="rocket-hil-fc-campaign-"))
        campaign = replace(campaign, run_dir=None if run_dir is None else str(run_dir))
    runner = _runner(args)
    wall0 = time.perf_counter()
    results = dict(done)
    stopped_by_ci = False
    flown = 0
    from hil.campaign.runner import Progress, batches
    from hil.campaign.suspect import flight_reasons, suspects

    progress = Progress(campaign.flights, sys.stderr, done=len(done))
    # SIGTERM and SIGHUP end it as Ctrl-C does: the finished flights kept, exit 143 or 129
    with stop_on_signals():
        try:
            size = CI_BATCH if args.until_ci else max(1, len(indices))
            end = 0
            for batch in batches(indices, size):
                todo = [i for i in batch if i not in results]
                for row in runner(campaign, todo):
                    results[row["flight"]] = row
                    flown += 1
                    if folder is not None:
                        folder.append(row, flight_reasons(row, campaign.suspect_alpha_deg))
                    progress.update(row)
                end = batch[-1] + 1
                if (
                    args.until_ci
                    and end >= CI_MIN_FLIGHTS
                    and _ci_width(campaign, results, end) < args.until_ci
                ):
                    stopped_by_ci = end < campaign.flights
                    break
        finally:
            progress.close()
            if folder is not None:
                folder.close()
    kept = {i: results[i] for i in range(end) if i in results}  # in flight order
    rows = list(kept.values())
    summary = summarize(campaign, inputs, kept, time.perf_counter() - wall0)
    summary.update(
        flights_requested=campaign.flights,
        flown_now=flown,
        resumed=len([i for i in done if i < end]),
        stopped_by_ci=stopped_by_ci,
        **(
            _ci_target(args.until_ci, _ci_width(campaign, results, end), end)
            if args.until_ci
            else {}
        ),
        workers=None if args.scheduler else _workers(args, campaign),
        scheduler=args.scheduler,
    )
    failed_expectations = False
    if fc_mode:
        failed_expectations = _fc_summary(campaign, rows, summary, args.keep_runs)
        if folder is not None:
            _write_outcomes(Path(args.out) / "outcomes.csv", rows)
    if folder is not None:
        everything = {**previous, **results}
        judged = suspects(everything.values(), campaign.suspect_alpha_deg, campaign.suspect_sigma)
        folder.finish(everything, summary, judged)
    if args.junit:
        from hil.campaign.junit import write_campaign_junit

        write_campaign_junit(args.junit, campaign, rows, summary)
    if args.plot:
        from hil.campaign.plots import plot_campaign

        plot_campaign(summary, rows, args.plot)
    if args.json:
        if summary.get("until_ci_met") is False:  # the text says it; so does stderr here
            print(f"rocket-hil campaign: WARNING:{_ci_line(summary)[1:]}", file=sys.stderr)
        json.dump(summary, sys.stdout, indent=2, allow_nan=False)
        print()
    else:
        print(format_summary(summary))
    return 1 if failed_expectations else 0


def _workers(args: argparse.Namespace, campaign=None) -> int:
    if args.workers:
        return args.workers
    fc = getattr(campaign, "fc", None)
    if fc is not None and fc.slots:
        return fc.slots
    return os.cpu_count() or 1


def _fc_summary(campaign, rows: list[dict], summary: dict, keep_runs: bool) -> bool:
    """A flight-computer campaign's keys in ``summary`` (expectations, fc statistics,
    worst flights with their repros, the FC's fates); the run folders of the flights that
    pass every expectation removed unless ``keep_runs``. True if an expectation failed."""
    import shutil

    from hil.campaign.fc_expect import failing_flights, judge, outcome_stats

    fc = campaign.fc
    flight_rates = expectation_rates(rows)
    expectations, worst = judge(campaign.expect, rows, campaign.run_dir)
    fates: dict[str, int] = {}
    for r in rows:
        fate = (r.get("outcomes") or {}).get("fc_fate") or "not flown"
        fates[fate] = fates.get(fate, 0) + 1
    summary.update(
        fc={
            "kind": fc.kind,
            "command": fc.command or None,
            "slots": summary.get("workers"),
            "fates": fates,
            "stats": outcome_stats(rows),
        },
        expectations=expectations,
        flight_expectations=flight_rates,
        worst_flights=worst,
        runs_dir=campaign.run_dir,
        faults=[
            {"target": f.target, "kind": f.kind, "probability": f.probability}
            for f in campaign.faults
        ],
    )
    keep = failing_flights(campaign.expect, rows)
    summary["kept_runs"] = sorted(keep) if not keep_runs else [r["flight"] for r in rows]
    if not keep_runs and campaign.run_dir:
        for r in rows:
            if r["flight"] in keep:
                continue
            folder = Path(campaign.run_dir) / f"flight-{r['flight']:05d}"
            for run in (p for p in folder.glob("*") if p.is_dir()):
                shutil.rmtree(run, ignore_errors=True)  # its mission and rocket files stay
    return any(e["verdict"] == "FAIL" for e in expectations.values())


def _write_outcomes(path: Path, rows: list[dict]) -> None:
    """outcomes.csv: one row per flight, one column per outcome key."""
    import csv

    keys: dict[str, None] = {}
    for r in rows:
        for k in r.get("outcomes") or {}:
            keys.setdefault(k)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["flight", "status", *keys])
        for r in rows:
            o = r.get("outcomes") or {}
            w.writerow(
                [r["flight"], r["status"]]
                + [
                    repr(o[k])
                    if isinstance(o.get(k), float)
                    else ("" if o.get(k) is None else o[k])
                    for k in keys
                ]
            )


def _runner(args: argparse.Namespace):
    if args.scheduler:
        from hil.campaign.cluster import run_on_cluster

        return lambda campaign, todo: run_on_cluster(campaign, todo, args.scheduler)
    from hil.campaign.runner import run_local

    n = _workers(args)
    return lambda campaign, todo: run_local(campaign, todo, n)


def _ci_target(target: float, width: float, flights: int) -> dict:
    """The --until-ci keys: the target, the width reached, met or not, and if not about
    how many flights would meet it (the width falls as 1 / sqrt(flights))."""
    met = width < target
    need = None if met or not math.isfinite(width) else math.ceil(flights * (width / target) ** 2)
    return {
        "until_ci_m": target,
        "ci_width_m": width if math.isfinite(width) else None,
        "until_ci_met": met,
        "until_ci_flights_needed": need,
    }


def _ci_width(campaign, results: dict[int, dict], end: int) -> float:
    """The width of the apogee's interval over the first ``end`` flights, as the summary
    would give it (without the failed and suspect flights)."""
    from hil.campaign.stats import bootstrap_ci
    from hil.campaign.suspect import suspects

    rows = [r for i, r in sorted(results.items()) if i < end]
    bad = suspects(rows, campaign.suspect_alpha_deg, campaign.suspect_sigma)
    apogees = [
        r["apogee_m"]
        for r in rows
        if r["status"] == "ok" and r["flight"] not in bad and r["apogee_m"] is not None
    ]
    ci = bootstrap_ci(apogees)
    return float("inf") if ci is None else ci[1] - ci[0]


def summarize(campaign, inputs: dict[int, dict], rows: dict[int, dict], wall_s: float) -> dict:
    """The campaign summary (the --json object and summary.json). The statistics are of
    the flights that are ``ok`` and not suspect (``stats_exclude``); ``ok`` counts the
    suspect flights too, and ``suspect`` lists them."""
    from hil.campaign.result import OUTPUT_KEYS
    from hil.campaign.stats import bootstrap_ci, column_stats, landing_ellipses, sensitivity
    from hil.campaign.suspect import OUTLIER_KEYS, OUTLIER_MIN_FLIGHTS, suspects

    order = sorted(rows)
    bad = suspects((rows[i] for i in order), campaign.suspect_alpha_deg, campaign.suspect_sigma)
    ok = [rows[i] for i in order if rows[i]["status"] == "ok"]
    kept = [r for r in ok if r["flight"] not in bad]
    kept_inputs = [inputs[r["flight"]] for r in kept]
    keys = [v.key for v in campaign.vary if v.numeric]
    apogees = [r["apogee_m"] for r in kept if r["apogee_m"] is not None]
    return {
        "campaign": campaign.path,
        "rocket": campaign.rocket_path,
        "seed": campaign.seed,
        "until": campaign.until,
        "vary": {v.key: _distribution(v) for v in campaign.vary},
        "flights": len(order),
        "ok": len(ok),
        "failed": [
            {"flight": i, "why": rows[i]["error"]} for i in order if rows[i]["status"] != "ok"
        ],
        "suspect": [{"flight": i, "reasons": why, "inputs": inputs[i]} for i, why in bad.items()],
        "suspect_rules": {
            "energy_audit": "the flight summary's energy_audit is not within_tolerance",
            "alpha_deg": campaign.suspect_alpha_deg,
            "sigma": campaign.suspect_sigma,
            "outlier_keys": list(OUTLIER_KEYS),
            "outlier_min_flights": OUTLIER_MIN_FLIGHTS,
        },
        "stats_exclude": list(STATS_EXCLUDE),
        "stats_flights": len(kept),
        "wall_s": wall_s,
        "stats": column_stats(kept, (*OUTPUT_KEYS, "energy_rise_j_per_kg")),
        "landing_ellipses": landing_ellipses(kept),
        "apogee_ci95_m": bootstrap_ci(apogees),
        "sensitivity": sensitivity(kept_inputs, kept, keys),
        **(
            {"mission": campaign.mission_path, "expectations": expectation_rates(ok)}
            if campaign.mission_path and campaign.fc is None
            else {}
        ),
    }


def expectation_rates(rows: list[dict]) -> dict:
    """Per expectation (in the order first met): passed, failed and the pass rate over the
    flights that flew."""
    out: dict[str, dict] = {}
    for r in rows:
        for name, ok in (r.get("expectations") or {}).items():
            e = out.setdefault(name, {"passed": 0, "failed": 0, "rate": None})
            e["passed" if ok else "failed"] += 1
    for e in out.values():
        e["rate"] = e["passed"] / (e["passed"] + e["failed"])
    return out


def _distribution(v) -> dict:
    value = v.params[0] if v.kind == "sigma" else list(v.params)
    return {v.kind: value, "base": v.base}


def _ci_line(s: dict) -> str:
    """Whether --until-ci's target was met, and if not what would meet it."""
    target, width = s["until_ci_m"], s["ci_width_m"]
    if s["until_ci_met"]:
        how = "stopped early" if s["stopped_by_ci"] else "at the last flight"
        return f"  --until-ci {target:g} m: met after {s['flights']} flights ({how})"
    shown = "no interval (too few flights ok)" if width is None else f"still {width:.2f} m"
    need = s["until_ci_flights_needed"]
    more = f"; about {need} flights would meet it (--flights {need})" if need else ""
    return (
        f"  --until-ci {target:g} m: NOT met: all {s['flights']} flights flown, the apogee "
        f"interval is {shown} wide{more}"
    )


def format_summary(s: dict) -> str:
    """The campaign's result as text (what --json gives as one object)."""
    n_suspect = len(s["suspect"])
    lines = [
        f"{s['campaign']}: {s['flights']} flights ({s['ok']} ok, {len(s['failed'])} failed, "
        f"{n_suspect} suspect) in {s['wall_s']:.1f} s",
    ]
    if n_suspect:
        lines.append(
            f"  the statistics below are of the {s['stats_flights']} flights neither failed "
            "nor suspect"
        )
    st = s["stats"]
    for key, label, unit in (
        ("apogee_m", "apogee", "m"),
        ("max_speed_mps", "max speed", "m/s"),
        ("max_mach", "max Mach", ""),
        ("landing_distance_m", "landing distance", "m"),
    ):
        if key in st:
            d = st[key]
            lines.append(
                f"  {label:17s} mean {d['mean']:9.2f} {unit:3s} std {d['std']:8.2f}  "
                f"p05 {d['p05']:9.2f}  p95 {d['p95']:9.2f}"
            )
    ci = s["apogee_ci95_m"]
    if ci:
        lines.append(f"  apogee mean 95 % CI {ci[0]:.2f} .. {ci[1]:.2f} m ({ci[1] - ci[0]:.2f} m)")
    if "until_ci_met" in s:
        lines.append(_ci_line(s))
    for e in s["landing_ellipses"] or []:
        lines.append(
            f"  landing {e['sigma']:.0f}-sigma ellipse ({100 * e['probability']:.2f} %): "
            f"centre {e['center_north_m']:.1f} m N {e['center_east_m']:.1f} m E, "
            f"semi-axes {e['semi_major_m']:.1f} x {e['semi_minor_m']:.1f} m, "
            f"major axis {e['angle_deg']:.1f} deg from north"
        )
    if s["sensitivity"]:
        lines.append(
            "  sensitivity (Spearman rank correlation, share of variance; S first-order index):"
        )
        for key, d in s["sensitivity"].items():
            lines.append(
                f"    {key:28s} apogee {_f(d['rank_correlation_apogee'])} "
                f"({_pct(d['variance_share_apogee'])}, S {_s(d['first_order_index_apogee'])})"
                f"  landing distance {_f(d['rank_correlation_landing_distance'])} "
                f"({_pct(d['variance_share_landing_distance'])}, "
                f"S {_s(d['first_order_index_landing_distance'])})"
            )
    if "worst_flights" in s:
        lines.extend(_format_fc(s))
    elif s.get("expectations"):
        lines.append("  expectations (pass rate over the flights flown):")
        for name, e in s["expectations"].items():
            lines.append(
                f"    {name:28s} {e['passed']} passed, {e['failed']} failed ({e['rate']:.1%})"
            )
    for f in s["failed"][:LISTED]:
        lines.append(f"  flight {f['flight']} failed: {f['why']}")
    if len(s["failed"]) > LISTED:
        lines.append(f"  ... and {len(s['failed']) - LISTED} more failed flights (see --json)")
    for f in s["suspect"][:LISTED]:
        lines.append(f"  flight {f['flight']} suspect: {'; '.join(f['reasons'])}")
    if n_suspect > LISTED:
        lines.append(f"  ... and {n_suspect - LISTED} more suspect flights (see --json)")
    return "\n".join(lines)


def _format_fc(s: dict) -> list[str]:
    """A flight-computer campaign's expectations, fates and worst flights as text."""
    fc = s["fc"]
    fates = ", ".join(f"{n} {fate}" for fate, n in sorted(fc["fates"].items()))
    lines = [f"  flight computer: {fc['command'] or fc['kind']} ({fates})"]
    if s["expectations"]:
        lines.append("  expectations over the flights:")
    for name, e in s["expectations"].items():
        fig = "n/a" if e["figure"] is None else f"{e['figure']:.6g}"
        lines.append(
            f"    {e['verdict']}  {name:48s} {fig} "
            f"({e['breaking']} of {e['flights']} flights break it)"
        )
    if s["worst_flights"]:
        lines.append("  worst flights (re-fly one alone with its command):")
    for w in s["worst_flights"]:
        lines.append(f"    flight {w['flight']} ({w['expectation']}: {w['value']!r})")
        if w["repro"]:
            lines.append(f"      {w['repro']}")
    return lines


def _f(v) -> str:
    return "   n/a" if v is None else f"{v:+.3f}"


def _s(v) -> str:
    return "n/a" if v is None else f"{v:.2f}"


def _pct(v) -> str:
    return "n/a" if v is None else f"{100 * v:.0f} %"

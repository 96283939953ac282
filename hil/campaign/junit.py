"""JUnit XML of a campaign: one testcase per flight and expectation (a mission campaign),
or per flight (offline flights); a flight that could not be flown is an error case. A
suspect flight is a failure, so CI shows it: its flight case fails (offline), or a case
``suspect`` of its own fails (a mission's flight, beside its expectation cases)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from hil.missions.junit import write_suite


def write_campaign_junit(path: str, campaign, rows: list[dict], summary: dict) -> None:
    """Write ``rows`` (the flights in flight order) as one testsuite to ``path``."""
    if getattr(campaign, "fc", None) is not None:
        return _fc_junit(path, campaign, rows, summary)
    name = Path(campaign.mission_path or campaign.path).stem
    suite = ET.Element("testsuite", name=f"campaign {Path(campaign.path).stem}")
    props = ET.SubElement(suite, "properties")
    ET.SubElement(props, "property", name="seed", value=str(campaign.seed))
    if campaign.mission_path:
        ET.SubElement(props, "property", name="mission", value=campaign.mission_path)
    suspect = {f["flight"]: f["reasons"] for f in summary.get("suspect", [])}
    ET.SubElement(props, "property", name="suspect_flights", value=str(len(suspect)))
    tests = failures = errors = 0
    for r in rows:
        classname = f"campaign.{name}.flight-{r['flight']:05d}"
        if r["status"] != "ok":
            tests += 1
            errors += 1
            case = ET.SubElement(suite, "testcase", classname=classname, name="flight", time="0")
            err = ET.SubElement(case, "error", message=r["error"] or "failed", type="flight")
            err.text = r["error"]
            continue
        if not campaign.mission_path:
            tests += 1
            case = ET.SubElement(suite, "testcase", classname=classname, name="flight", time="0")
            if r["flight"] in suspect:
                failures += 1
                _suspect(case, r["flight"], suspect[r["flight"]])
            continue
        for expectation, passed in (r.get("expectations") or {}).items():
            tests += 1
            case = ET.SubElement(suite, "testcase", classname=classname, name=expectation, time="0")
            if not passed:
                failures += 1
                ET.SubElement(
                    case,
                    "failure",
                    message=f"flight {r['flight']}: {expectation} not met",
                    type="expectation",
                )
        if r["flight"] in suspect:
            tests += 1
            failures += 1
            case = ET.SubElement(suite, "testcase", classname=classname, name="suspect", time="0")
            _suspect(case, r["flight"], suspect[r["flight"]])
    suite.set("tests", str(tests))
    suite.set("failures", str(failures))
    suite.set("errors", str(errors))
    suite.set("time", f"{summary.get('wall_s') or 0.0:.3f}")
    write_suite(suite, path)


def _suspect(case: ET.Element, flight: int, reasons: list[str]) -> None:
    fail = ET.SubElement(
        case,
        "failure",
        message=f"flight {flight} is suspect: {'; '.join(reasons)}",
        type="suspect",
    )
    fail.text = "\n".join(reasons) + "\n(left out of the campaign's statistics)"


def _fc_junit(path: str, campaign, rows: list[dict], summary: dict) -> None:
    """A flight-computer campaign: a case per expectation over the distribution (its
    figure), and one per failing flight (failed, or breaking an expectation) with its
    repro command."""
    from hil.campaign.fc_expect import failing_flights, repro

    name = Path(campaign.path).stem
    suite = ET.Element("testsuite", name=f"campaign {name}")
    props = ET.SubElement(suite, "properties")
    ET.SubElement(props, "property", name="seed", value=str(campaign.seed))
    ET.SubElement(props, "property", name="flights", value=str(len(rows)))
    tests = failures = 0
    for label, e in summary.get("expectations", {}).items():
        tests += 1
        case = ET.SubElement(
            suite, "testcase", classname=f"campaign.{name}.expect", name=label, time="0"
        )
        if e["verdict"] != "PASS":
            failures += 1
            fail = ET.SubElement(
                case,
                "failure",
                message=f"{label}: figure {e['figure']!r}, {e['breaking']} of {e['flights']} "
                "flights break it",
                type="expectation",
            )
            fail.text = "\n".join(
                f"flight {w['flight']}: {w['value']!r}  {w['repro'] or ''}"
                for w in summary.get("worst_flights", [])
                if w["expectation"] == label
            )
    broken = failing_flights(campaign.expect, rows)
    for r in rows:
        if r["flight"] not in broken:
            continue
        tests += 1
        failures += 1
        i = r["flight"]
        case = ET.SubElement(
            suite, "testcase", classname=f"campaign.{name}.flight-{i:05d}", name="flight", time="0"
        )
        o = r.get("outcomes") or {}
        why = (
            r["error"]
            if r["status"] != "ok"
            else "; ".join(e.name for e in campaign.expect if e.breaks(o.get(e.key)))
        )
        fail = ET.SubElement(case, "failure", message=f"flight {i}: {why}", type="flight")
        fail.text = repro(campaign.run_dir, i)["repro"] or ""
    suite.set("tests", str(tests))
    suite.set("failures", str(failures))
    suite.set("errors", "0")
    suite.set("time", f"{summary.get('wall_s') or 0.0:.3f}")
    write_suite(suite, path)

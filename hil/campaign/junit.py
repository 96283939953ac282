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

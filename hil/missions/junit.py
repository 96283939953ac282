"""JUnit XML for CI systems: one testsuite per mission, one testcase per expectation."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from hil.errors import UserError


def write_junit(path: str, mission: str, outcomes, wall_time_s: float, run_dir: str) -> None:
    """Write the mission outcomes as a JUnit XML report."""
    failures = sum(1 for o in outcomes if not o.passed)
    suite = ET.Element(
        "testsuite",
        name=f"mission {mission}",
        tests=str(len(outcomes)),
        failures=str(failures),
        errors="0",
        time=f"{wall_time_s:.3f}",
    )
    props = ET.SubElement(suite, "properties")
    ET.SubElement(props, "property", name="run_dir", value=str(run_dir))
    for o in outcomes:
        case = ET.SubElement(
            suite, "testcase", classname=f"mission.{mission}", name=o.name, time="0"
        )
        out = ET.SubElement(case, "system-out")
        out.text = f"measured {o.value!r}; expected {o.detail}"
        if not o.passed:
            fail = ET.SubElement(
                case,
                "failure",
                message=f"{o.name}: measured {o.value!r}, expected {o.detail}",
                type="expectation",
            )
            fail.text = f"measured {o.value!r}; expected {o.detail}"
    write_suite(suite, path)


def write_suite(suite: ET.Element, path: str) -> None:
    """Write one JUnit testsuite element to ``path``, indented, as UTF-8 XML."""
    tree = ET.ElementTree(suite)
    ET.indent(tree)
    try:
        tree.write(path, encoding="utf-8", xml_declaration=True)
    except OSError as exc:
        raise UserError(f"cannot write {path}: {exc.strerror or exc}") from None

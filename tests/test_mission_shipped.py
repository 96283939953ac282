"""The shipped missions: together they exercise every fault and condition kind, and each
runs and passes (the demo mission through `rocket-hil demo` itself)."""

import contextlib
import io
import json
from pathlib import Path

import pytest

from hil.cli import main
from hil.missions.mission_file import ACTIONS, load_mission

MISSIONS = Path(__file__).resolve().parent.parent / "configs" / "missions"
SHIPPED = sorted(p for p in MISSIONS.glob("*.toml"))


def test_the_set_exercises_every_action_and_condition():
    missions = [load_mission(p) for p in SHIPPED]
    actions = {e.action for m in missions for e in m.events}
    assert actions == set(ACTIONS)
    conditions = {e.when.text for m in missions for e in m.events}
    for c in ("t = 3.2", "after burnout + 0.5", "altitude > 1500", "mach > 0.9", "apogee"):
        assert c in conditions
    assert "on arm" in conditions
    for m in missions:
        assert m.expectations and any(e.action == "end" for e in m.events), m.name
        assert m.fc.url == "mock"


FAULT_MISSIONS = [p for p in SHIPPED if p.name != "demo.toml"]
# flown under -m soak only (11 to 18 s each on 2 cores, the suite's budget): the canard
# rocket on the loopback CAN servos to apogee and beyond, machinery the default run
# flies in the demo (a stuck servo handled on the CAN bus), arm-command, link-faults and
# sensor-faults, and tests/test_can_*.py; every mission is still loaded and checked above
SOAK = {"can-bus", "servo-feedback", "servo-slow-wrong-sign", "servo-stuck", "wind"}


def _mission_params():
    for p in FAULT_MISSIONS:
        marks = [pytest.mark.soak] if p.stem in SOAK else []
        yield pytest.param(p, id=p.stem, marks=marks)


@pytest.mark.parametrize("path", list(_mission_params()))
def test_shipped_mission_passes(path, tmp_path):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        rc = main(["mission", str(path), "--out", str(tmp_path), "--json"])
    res = json.loads(out.getvalue())
    failed = [e for e in res["expectations"] if not e["passed"]]
    assert rc == 0 and res["passed"], failed
    assert res["summary"]["ended"] == "completed (mission end event)"


def test_demo_command_writes_every_log_and_the_plot(tmp_path):
    # the README's main job: `rocket-hil demo` with nothing else set up
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        rc = main(["demo", "--out", str(tmp_path), "--json"])
    res = json.loads(out.getvalue())
    assert rc == 0 and res["passed"], [e for e in res["expectations"] if not e["passed"]]
    run = Path(res["run_dir"])
    for name in (
        "telemetry.tlog",
        "can.log",
        "state.f64",
        "state.json",
        "summary.json",
        "events.jsonl",
        "run.json",
        "flight.png",
    ):
        assert (run / name).stat().st_size > 0, name
    summary = json.loads((run / "summary.json").read_text())
    kinds = {e["kind"] for e in summary["can"]["health_events"]}
    assert "tracking" in kinds and "policy" in kinds  # the stuck canard, detected and handled
    assert summary["fc_events"]["drogue"] > 0  # fired by the flight computer
    # the loopback FC's telemetry, scored against the truth: its estimate all through
    alt = summary["fc_altitude_error_m"]
    assert alt["n"] > 100 and alt["by_phase"]["boost"]["n"] > 0 and alt["max"] < 25.0

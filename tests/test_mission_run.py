"""Missions end to end: every event condition and expectation kind, JUnit and JSON
reports, exit codes, bad mission files, and exact replays of mission runs."""

import contextlib
import io
import json
import math
import re
import xml.etree.ElementTree as ET
from itertools import count
from pathlib import Path

import pytest

from hil.cli import main
from hil.runs import read_state

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
_bus = count()

FC_CAN = """
[fc]
placement = "canard"
fins = "0:0,1:90,2:180,3:270"
kp = 0.02
drogue_channel = 8
arm_after = {arm_after}

[can]
url = "virtual:mission-test-{bus}"
mode = "sim-drives"
"""


def write_mission(tmp: Path, body: str, rocket: str = "canard-controlled.toml", **kw) -> Path:
    head = (
        f'[mission]\nrocket = "{CONFIGS / rocket}"\nlaunch_on = "arm"\nrate_hz = 500.0\n'
        f"seed = {kw.get('seed', 5)}\n"
    )
    if kw.get("can", True):
        head += FC_CAN.format(bus=next(_bus), arm_after=kw.get("arm_after", "1.0"))
    path = tmp / f"m{next(_bus)}.toml"
    path.write_text(head + body)
    return path


def run_json(capsys, path: Path, tmp: Path, *extra: str) -> tuple[int, dict]:
    capsys.readouterr()
    rc = main(["mission", str(path), "--out", str(tmp / "runs"), "--json", *extra])
    return rc, json.loads(capsys.readouterr().out)


def events_of(run_dir: str, kind: str) -> list[dict]:
    lines = (Path(run_dir) / "events.jsonl").read_text().splitlines()
    return [e for e in map(json.loads, lines) if e.get("event") == kind]


EVERY_CONDITION = """
[[event]]
when = "after start + 0.3"
do = "sensor-bias"
sensor = "mag"
value = [0.01, 0.0, 0.0]

[[event]]
when = "on arm"
do = "command"
command = 183
params = [9.0, 1500.0]

[[event]]
when = "t = 3.2"
do = "servo-stuck"
servo = "canards[0]"
position_deg = 3.0

[[event]]
when = "after burnout + 0.5"
do = "gps-loss"
duration = 2.0

[[event]]
when = "mach > 0.9"
do = "gust"
speed = 10.0
direction_deg = 90.0
duration = 1.0

[[event]]
when = "altitude > 1500"
do = "link-drop"
duration = 1.0

[[event]]
when = "apogee"
do = "wind"
speed = 5.0
direction_deg = 0.0

[[event]]
when = "after apogee + 2.5"
do = "end"

[[expect]]
name = "apogee"
key = "apogee_m"
min = 2000.0
max = 3500.0
[[expect]]
key = "max_alpha_deg"
max = 20.0
[[expect]]
name = "stuck canard rolls"
key = "max_roll_rate_dps"
min = 100.0
[[expect]]
key = "min_static_margin_cal"
min = 1.0
[[expect]]
key = "overruns"
equals = 0
[[expect]]
name = "link lost for about the drop"
key = "link_loss_s"
min = 0.7
max = 1.1
[[expect]]
key = "fc_armed"
equals = true
[[expect]]
key = "no_unhandled_servo_fault"
equals = true
[[expect]]
name = "any summary key (dotted)"
key = "servo_health_counts.tracking"
min = 1
[[expect]]
name = "alpha every tick"
key = "alpha_deg"
min = 0.0
max = 25.0
continuous = true
[[expect]]
name = "mach every tick"
key = "mach"
max = 1.2
continuous = true
"""


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    """One canard flight with every condition kind; shared by the checks below."""
    tmp = tmp_path_factory.mktemp("mission")
    path = write_mission(tmp, EVERY_CONDITION)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        rc = main(["mission", str(path), "--out", str(tmp / "runs"), "--json"])
    return tmp, rc, json.loads(out.getvalue())


def test_every_condition_fires_when_it_should(full_run):
    _, rc, out = full_run
    assert rc == 0, out["expectations"]
    s = out["summary"]
    fired = {e["when"]: e for e in s["mission_events"]}
    assert set(fired) == {
        "after start + 0.3",
        "on arm",
        "t = 3.2",
        "after burnout + 0.5",
        "mach > 0.9",
        "altitude > 1500",
        "apogee",
        "after apogee + 2.5",
    }
    dt = 1.0 / 500.0
    # session-time condition: on the pad (flight time 0), first tick at or after 0.3 s
    assert fired["after start + 0.3"]["t_flight_s"] == 0.0
    assert 0.3 - 1e-9 <= fired["after start + 0.3"]["t_s"] < 0.3 + dt
    # the FC arms itself 1 s into the HIL_SENSOR stream; launch is on the arm
    assert fired["on arm"]["t_s"] >= 1.0
    assert abs(fired["on arm"]["t_s"] - s["t_launch_s"]) <= dt + 1e-9
    # flight-time conditions fire on the first tick at or after their instant
    assert 3.2 - 1e-9 <= fired["t = 3.2"]["t_flight_s"] < 3.2 + dt
    burnout, apogee = s["burnout_time_s"], s["t_apogee_s"]
    assert burnout + 0.5 - 1e-9 <= fired["after burnout + 0.5"]["t_flight_s"] < burnout + 0.5 + dt
    assert apogee - 1e-9 <= fired["apogee"]["t_flight_s"] < apogee + 2 * dt
    assert apogee + 2.5 - 1e-9 <= fired["after apogee + 2.5"]["t_flight_s"] < apogee + 2.5 + 2 * dt
    assert s["ended"] == "completed (mission end event)"


def test_quantity_conditions_match_the_state_log(full_run):
    # the condition sees the state after the previous tick: that row crosses, the one
    # before it does not
    _, _, out = full_run
    run = out["run_dir"]
    cols, rows = read_state(run)
    tick = {int(r[cols.index("tick")]): r for r in rows}
    by_when = {e["when"]: e for e in events_of(run, "mission_event")}
    k = by_when["altitude > 1500"]["tick"]
    d = cols.index("d")
    assert -tick[k - 1][d] > 1500.0 >= -tick[k - 2][d]
    k = by_when["mach > 0.9"]["tick"]
    m = cols.index("mach")
    assert tick[k - 1][m] > 0.9 >= tick[k - 2][m]


def test_faults_show_their_effect(full_run):
    _, _, out = full_run
    s = out["summary"]
    # GPS lost for 2 s: GPS at 10 Hz (default), so about 20 no-fix messages
    assert 1.9 <= s["gps_fix_lost_s"] <= 2.1
    assert 18 <= s["gps_no_fix_messages"] <= 21
    assert s["sensor_biased"]["mag"] > 0
    assert s["link_fault_dropped"] > 0
    assert s["wind_overlays"] == 2
    fc_commands = s["link"]["sent"].get("COMMAND_LONG", 0)
    assert fc_commands == 1


def test_json_lists_every_expectation_with_its_value(full_run):
    _, _, out = full_run
    assert out["passed"] is True
    names = [e["name"] for e in out["expectations"]]
    assert names[0] == "apogee" and "max_alpha_deg" in names and len(names) == 11
    for e in out["expectations"]:
        assert set(e) >= {"name", "passed", "value"} and e["passed"] is True
    by = {e["name"]: e for e in out["expectations"]}
    lo, hi = by["alpha every tick"]["value"]
    assert 0.0 <= lo <= hi <= 25.0
    # the every-tick Mach bound saw the free-flight peak the summary reports
    assert by["mach every tick"]["value"] == pytest.approx(out["summary"]["max_mach"], rel=0.02)


def test_mission_run_replays_bit_identical(full_run, capsys):
    # the run has a gust and a wind change (overlays) and an FC-fired drogue
    _, _, out = full_run
    capsys.readouterr()
    rc = main(["replay", out["run_dir"], "--json"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert rep["identical"] is True and rep["max_position_error_m"] == 0.0
    assert rep["wind_overlays"] == 2
    assert rep["chute_fires"] >= 1
    assert out["summary"]["fc_events"].get("drogue") is not None


FAILING = """
[[event]]
when = "t = 1.0"
do = "end"
[[expect]]
name = "armed (passes)"
key = "fc_armed"
equals = true
[[expect]]
name = "apogee above 5 km (fails)"
key = "apogee_m"
min = 5000.0
[[expect]]
name = "no link loss (passes)"
key = "link_loss_s"
max = 0.0
[[expect]]
name = "mach every tick (fails)"
key = "mach"
max = 0.01
continuous = true
"""


def test_failing_expectations_exit_1_with_junit_failures(tmp_path, capsys):
    path = write_mission(tmp_path, FAILING)
    junit = tmp_path / "report.xml"
    rc, out = run_json(capsys, path, tmp_path, "--junit", str(junit))
    assert rc == 1
    assert out["passed"] is False
    assert {e["name"]: e["passed"] for e in out["expectations"]} == {
        "armed (passes)": True,
        "apogee above 5 km (fails)": False,
        "no link loss (passes)": True,
        "mach every tick (fails)": False,
    }
    suite = ET.parse(junit).getroot()
    assert suite.tag == "testsuite" and suite.get("tests") == "4" and suite.get("failures") == "2"
    failed = {c.get("name") for c in suite.iter("testcase") if c.find("failure") is not None}
    assert failed == {"apogee above 5 km (fails)", "mach every tick (fails)"}


def test_text_report_and_landing_distance(tmp_path, capsys):
    # a small rocket flown to landing: landing distance is the hypotenuse of the
    # summary's landing north/east
    body = """
[fc]
kp = 0.0
arm_after = 0.2
[[expect]]
key = "landing_distance_m"
min = 1.0
max = 2000.0
[[expect]]
key = "overruns"
max = 0
"""
    path = write_mission(tmp_path, body, rocket="model-subsonic.toml", can=False)
    capsys.readouterr()
    png = tmp_path / "flight.png"
    rc = main(["mission", str(path), "--out", str(tmp_path / "runs"), "--plot", str(png)])
    text = capsys.readouterr().out
    assert rc == 0
    assert png.read_bytes()[:4] == b"\x89PNG" and f"plot: {png}" in text
    assert "PASS  landing_distance_m:" in text and text.rstrip().endswith("passed")
    # every number with its unit: the value and the bounds of a key in m
    line = next(ln for ln in text.splitlines() if "PASS  landing_distance_m:" in ln)
    assert re.search(r": [\d.]+ m  \(expected >= 1 m and <= 2000 m\)$", line), line
    assert "PASS  overruns: 0  (expected <= 0)" in text
    run = [ln for ln in text.splitlines() if ln.startswith("logs: ")][0][6:]
    assert f"-{path.stem}-" in Path(run).name  # the folder is named after the mission
    s = json.loads((Path(run) / "summary.json").read_text())
    assert s["landing_distance_m"] == pytest.approx(
        (s["landing_north_m"] ** 2 + s["landing_east_m"] ** 2) ** 0.5, rel=1e-12
    )
    for name in ("telemetry.tlog", "summary.json", "state.f64", "events.jsonl"):
        assert (Path(run) / name).is_file()


@pytest.mark.parametrize(
    ("body", "words"),
    [
        ('[[event]]\nwhen = "t = 1"\ndo = "explode"\n', ["do", "explode"]),
        ('[[event]]\nwhen = "sometime soon"\ndo = "end"\n', ["when", "sometime soon"]),
        ('[[event]]\nwhen = "t = 1"\ndo = "servo-stuck"\n', ["servo"]),
        ('[[expect]]\nkey = "apogee_m"\n', ["min, max or equals"]),
        ('[[expect]]\nkey = "apogee_m"\nmax = 1.0\ncontinuous = true\n', ["apogee_m"]),
    ],
)
def test_bad_mission_is_exit_2_with_a_clear_message(tmp_path, capsys, body, words):
    path = write_mission(tmp_path, body)
    capsys.readouterr()
    rc = main(["mission", str(path), "--out", str(tmp_path / "runs")])
    err = capsys.readouterr().err
    assert rc == 2
    assert str(path.name) in err and "Traceback" not in err
    for w in words:
        assert w in err


def test_missing_rocket_is_exit_2(tmp_path, capsys):
    path = tmp_path / "m.toml"
    path.write_text('[mission]\nrocket = "no-such-rocket.toml"\n')
    capsys.readouterr()
    assert main(["mission", str(path)]) == 2
    err = capsys.readouterr().err
    assert "no-such-rocket.toml" in err and "rocket" in err and "Traceback" not in err
    path.write_text('[mission]\nname = "x"\n')
    assert main(["mission", str(path)]) == 2
    err = capsys.readouterr().err
    assert "rocket" in err and "missing" in err and "Traceback" not in err


def test_a_servo_stuck_without_can_holds_the_simulated_servo(tmp_path, capsys):
    # no [can]: servo-stuck is put on the servo model of fin canards[1] (flat index 1);
    # from the event on, that fin's flown deflection is the stuck 4 deg whatever the
    # loopback FC commands, while canards[0] (not stuck) follows its commands
    body = (
        '[fc]\nurl = "mock"\nplacement = "canard"\nfins = "0:0,1:90,2:180,3:270"\n'
        "kp = 0.02\narm_after = 0.0\n"
        '[[event]]\nwhen = "t = 0.5"\ndo = "servo-stuck"\nservo = "canards[1]"\n'
        "position_deg = 4.0\n"
        '[[event]]\nwhen = "t = 1.5"\ndo = "end"\n'
    )
    path = write_mission(tmp_path, body, can=False)
    path.write_text(path.read_text().replace('launch_on = "arm"', 'launch_on = "now"'))
    rc, out = run_json(capsys, path, tmp_path)
    assert rc == 0 and out["summary"]["ended"] == "completed (mission end event)"
    cols, data = read_state(out["run_dir"])
    t = data[:, cols.index("t_s")]
    d1 = data[:, cols.index("defl_1")]
    after = t > 0.51
    assert after.sum() > 100
    assert (d1[after] == math.radians(4.0)).all()
    assert data[after, cols.index("measured")].max() == 0.0  # the model, not CAN
    d0 = data[after, cols.index("defl_0")]
    assert d0.max() - d0.min() > math.radians(0.5)  # the free canard moves

"""`rocket-hil fc-check` against the loopback FC, the reference FC and broken stand-ins.

The stand-ins are examples/minimal_fc.py with one line changed: each breaks one rule of
docs/flight-computer.md, and fc-check must FAIL that rule and no other.
"""

from __future__ import annotations

import json
import subprocess
import sys

from hil.scorecard import fc_rules
from tests.hil_helpers import ROOT, cli, free_port, rocket_copy

EXAMPLE = ROOT / "examples" / "minimal_fc.py"


def check(tmp_path, fc_cmd: list[str], *args: str) -> tuple[int, dict]:
    """fc-check (lockstep, JSON) against the flight computer ``fc_cmd`` started after it
    on the same port (``{port}`` in ``fc_cmd``); (exit code, report)."""
    port = free_port()
    checker = cli(
        "fc-check", f"tcpin:127.0.0.1:{port}", "--json", "--log", str(tmp_path / "runs"), *args
    )
    fc = subprocess.Popen(
        [c.format(port=port) for c in fc_cmd],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        out, err = checker.communicate(timeout=60)
        fc.communicate(timeout=20)
    finally:
        for p in (checker, fc):
            if p.poll() is None:
                p.kill()
                p.wait()
    assert checker.returncode in (0, 1), err
    return checker.returncode, json.loads(out)


def statuses(report: dict) -> dict[str, str]:
    return {r["id"]: r["status"] for r in report["rules"]}


LOCKSTEP_RULES = (
    "link.heartbeat",
    "link.arming",
    "lockstep.flag",
    "lockstep.answer_per_sensor",
    "lockstep.stale_answers",
    "lockstep.resend",
    "timing.latency",
    "actuators.controls",
    "event.drogue",
    "input.values",
    "input.malformed",
    "event.statustext",
    "telemetry.estimate",
)


def assert_fails_only(report: dict, rule: str) -> None:
    """``rule`` FAILs; every other rule of the lockstep check is there, PASS or WARN."""
    st = statuses(report)
    assert tuple(st) == LOCKSTEP_RULES, st
    assert st[rule] == "FAIL", report
    others = {i: s for i, s in st.items() if i != rule}
    assert set(others.values()) <= {"PASS", "WARN"}, report
    assert report["failed"] == 1


def stand_in(tmp_path, old: str, new: str, *more: tuple[str, str]) -> list[str]:
    """The reference FC with ``old`` replaced by ``new`` (and each of ``more``), as a
    command line."""
    text = EXAMPLE.read_text()
    for a, b in ((old, new), *more):
        assert a in text, a
        text = text.replace(a, b)
    path = tmp_path / "stand_in_fc.py"
    path.write_text(text)
    return [sys.executable, str(path), "tcp:127.0.0.1:{port}"]


def test_the_bare_loopback_fc_passes_every_rule(tmp_path):
    # `rocket-hil mock-fc URL` with no option: it arms on its first HIL_SENSOR, drives
    # channel 8 (the built-in flight's drogue) at its baro apogee and streams its
    # estimate at 20 Hz, so nothing is left to warn about
    rc, rep = check(tmp_path, [sys.executable, "-m", "hil", "mock-fc", "tcp:127.0.0.1:{port}"])
    assert rc == 0
    assert tuple(statuses(rep)) == LOCKSTEP_RULES
    assert set(statuses(rep).values()) == {"PASS"}, rep
    assert rep["failed"] == rep["warned"] == 0
    assert rep["passed"] == len(rep["rules"]) == 13
    rules = {r["id"]: r for r in rep["rules"]}
    # armed from its first HIL_SENSOR on: seen with its first answer, at the end of the
    # start's free-wheel (a few samples; how many depends on when the FC gets the CPU)
    assert float(rules["link.arming"]["figure"].split()[2]) < 1.0
    assert "8" in rules["actuators.controls"]["figure"].split("[")[1]  # the drogue channel
    assert rules["event.drogue"]["figure"].endswith("after the true apogee")


def test_the_loopback_fc_without_arming_or_telemetry_warns_on_those(tmp_path):
    mock = [sys.executable, "-m", "hil", "mock-fc", "tcp:127.0.0.1:{port}"]
    mock += ["--no-arm", "--telemetry-hz", "0"]
    rc, rep = check(tmp_path, mock, "--duration", "2")
    assert rc == 0
    warned = {i for i, s in statuses(rep).items() if s == "WARN"}
    # 2 s of flight: no apogee yet, so no drogue either
    assert warned == {"link.arming", "telemetry.estimate", "event.drogue"}, rep
    assert rep["failed"] == 0


def test_the_reference_fc_passes_the_required_rules(tmp_path):
    rc, rep = check(tmp_path, [sys.executable, str(EXAMPLE), "tcp:127.0.0.1:{port}"])
    assert rc == 0
    st = statuses(rep)
    for rule in (
        "link.heartbeat",
        "link.arming",
        "lockstep.flag",
        "lockstep.answer_per_sensor",
        "lockstep.stale_answers",
        "lockstep.resend",
        "event.drogue",
        "input.values",
        "input.malformed",
    ):
        assert st[rule] == "PASS", (rule, rep)
    # it sends no estimate telemetry: optional, a warning
    assert st["telemetry.estimate"] == "WARN"


def test_no_lockstep_flag_fails_the_flag_rule_only(tmp_path):
    rc, rep = check(tmp_path, stand_in(tmp_path, "LOCKSTEP_FLAG = 1", "LOCKSTEP_FLAG = 0"))
    assert rc == 1
    assert_fails_only(rep, "lockstep.flag")
    flag = next(r for r in rep["rules"] if r["id"] == "lockstep.flag")
    assert "flags bit 0" in flag["detail"]


def test_a_flight_computer_that_boots_first_is_judged_from_its_first_answer(tmp_path):
    # PX4 SITL answers nothing for its first 41 to 77 HIL_SENSORs (it boots while the run
    # free-wheels), then every one. A stand-in silent for its first 150 (0.6 s at 250 Hz):
    # 150 of the built-in flight's 2,000 are 7.5 % (a WARN, counted from the first
    # HIL_SENSOR), and none of them was its to answer
    fc = stand_in(
        tmp_path,
        "        # the answer: this HIL_SENSOR's own time_usec, the lockstep flag, armed, "
        "neutral\n",
        "        if BOOTING[0] > 0:\n            BOOTING[0] -= 1\n            continue\n",
        ("    conn.close()", "    conn.close()\n\n\nBOOTING = [150]"),
    )
    rc, rep = check(tmp_path, fc)
    rules = {r["id"]: r for r in rep["rules"]}
    per = rules["lockstep.answer_per_sensor"]
    assert per["status"] == "PASS", per
    booted = int(per["figure"].split("the first ")[1].split()[0])
    assert 150 <= booted <= 200, per  # its 150, and those sent while its answer travelled
    assert rc == 0, rep


def test_stale_timestamps_fail_the_stale_answer_rule_only(tmp_path):
    # every answer carries time_usec + 1: a time no HIL_SENSOR has carried ("newer")
    fc = stand_in(
        tmp_path,
        "hil_actuator_controls_send(m.time_usec,",
        "hil_actuator_controls_send(m.time_usec + 1,",
    )
    rc, rep = check(tmp_path, fc)
    assert rc == 1
    # none is taken, but one answer came per HIL_SENSOR: only their time stamps are wrong
    assert_fails_only(rep, "lockstep.stale_answers")
    rules = {r["id"]: r for r in rep["rules"]}
    assert rules["lockstep.answer_per_sensor"]["status"] == "PASS"
    assert "; 0 taken" in rules["lockstep.answer_per_sensor"]["figure"]
    stale = rules["lockstep.stale_answers"]
    assert "newer" in stale["figure"]
    assert "time_usec must equal" in stale["detail"]


def test_a_nan_parachute_command_fails_the_input_rule(tmp_path):
    fc = stand_in(
        tmp_path,
        "mavlink.MAV_CMD_DO_PARACHUTE, 0, PARACHUTE_RELEASE,",
        'mavlink.MAV_CMD_DO_PARACHUTE, 0, float("nan"),',
    )
    rc, rep = check(tmp_path, fc)
    assert rc == 1
    assert_fails_only(rep, "input.values")
    st = statuses(rep)
    assert st["event.drogue"] == "WARN"  # a NaN command fires nothing


def test_no_heartbeat_fails_the_heartbeat_rule(tmp_path):
    fc = stand_in(tmp_path, "if now >= next_heartbeat:", "if False:")
    rc, rep = check(tmp_path, fc, "--wait-peer", "1")
    assert rc == 1
    assert_fails_only(rep, "link.heartbeat")
    assert rep["warned"] == len(rep["rules"]) - 1  # nothing else could be checked


def test_the_reference_fc_in_real_time_has_no_lockstep_rules(tmp_path):
    fc = [sys.executable, str(EXAMPLE), "tcp:127.0.0.1:{port}"]
    rc, rep = check(tmp_path, fc, "--clock", "realtime", "--duration", "1")
    assert rc == 0, rep
    st = statuses(rep)
    assert not any(i.startswith("lockstep.") for i in st)
    # the example stamps each answer with its HIL_SENSOR's time_usec: always in order
    assert st["timing.realtime"] == "PASS"
    assert st["event.drogue"] == "WARN"  # 1 s of flight: no apogee yet


def test_answering_every_other_sensor_fails_the_resend_rule(tmp_path):
    # the first copy of every other HIL_SENSOR goes unanswered, its resend is answered:
    # each answer still matches, but the simulator had to resend half of them
    fc = stand_in(
        tmp_path,
        "        mav.hil_actuator_controls_send(m.time_usec, neutral, ARMED, LOCKSTEP_FLAG)\n",
        "        if len(SEEN) % 2 == 0 or m.time_usec in SEEN:\n"
        "            mav.hil_actuator_controls_send(m.time_usec, neutral, ARMED, LOCKSTEP_FLAG)\n"
        "        SEEN.add(m.time_usec)\n",
        ("LOCKSTEP_FLAG = 1 ", "SEEN = set()\nLOCKSTEP_FLAG = 1 "),
    )
    # resend after 20 ms instead of 200, so 1 s of flight (125 resends) takes 2.5 s
    rocket = rocket_copy(
        tmp_path,
        "model-subsonic.toml",
        append='[hil]\nlockstep_resend_s = 0.02\n[events.drogue]\ncommand = "parachute"\n',
    )
    rc, rep = check(tmp_path, fc, "--rocket", str(rocket), "--duration", "1")
    assert rc == 1
    assert_fails_only(rep, "lockstep.resend")
    resend = next(r for r in rep["rules"] if r["id"] == "lockstep.resend")
    assert int(resend["figure"].split()[0]) >= 100  # about half of 250 HIL_SENSORs


def _lockstep_summary(taken: int, stale: dict, p50: float = 0.1, p99: float = 0.3) -> dict:
    """A lockstep session's summary as fc_rules reads it: 2000 HIL_SENSORs sent."""
    kinds = dict.fromkeys(("older", "newer", "zero", "duplicate"), 0) | stale
    return {
        "clock": "lockstep",
        "wall_time_s": 4.0,
        "fc_armed": True,
        "round_trip_ms": {"p50": p50, "p99": p99},
        "link": {
            "sent": {"HIL_SENSOR": 2000},
            "received": {"HEARTBEAT": 4, "HIL_ACTUATOR_CONTROLS": taken + sum(kinds.values())},
            "fc_lockstep_seen": True,
            "lockstep_answers_taken": taken,
            "lockstep_stale_answers": kinds,
        },
    }


def _status(summary: dict, rule: str) -> str:
    return next(r.status for r in fc_rules.evaluate(summary) if r.id == rule)


def test_stale_answers_still_count_as_answers_and_duplicates_do_not():
    # 2000 answers, none taken (all "newer"): one answer per HIL_SENSOR came, its stamp
    # is wrong; only the stale rule fails
    wrong_stamps = _lockstep_summary(0, {"newer": 2000})
    assert _status(wrong_stamps, "lockstep.answer_per_sensor") == "PASS"
    assert _status(wrong_stamps, "lockstep.stale_answers") == "FAIL"
    # 1000 HIL_SENSORs answered twice, 1000 not at all: 2000 answers, but 1000 of them
    # second answers (duplicate): 50 % of HIL_SENSORs answered, below the 90 % bar
    doubled = _lockstep_summary(1000, {"duplicate": 1000})
    assert _status(doubled, "lockstep.answer_per_sensor") == "FAIL"
    # 26 short of 2000 (98.7 %) passes; 201 short (89.95 %) fails
    assert _status(_lockstep_summary(1974, {}), "lockstep.answer_per_sensor") == "PASS"
    assert _status(_lockstep_summary(1799, {}), "lockstep.answer_per_sensor") == "FAIL"


def test_latency_judges_the_tail_in_real_time_and_the_typical_answer_in_lockstep():
    # one sensor period at 250 Hz is 4 ms; a p99 of 6 ms with a p50 of 0.1 ms: a few
    # answers late (a busy host). Lockstep waits for them: PASS; real time flies them
    # late: WARN. A p50 of 5 ms is too slow for real time in either clock
    tail = _lockstep_summary(2000, {}, p50=0.1, p99=6.0)
    assert _status(tail, "timing.latency") == "PASS"
    assert _status(tail | {"clock": "realtime"}, "timing.latency") == "WARN"
    slow = _lockstep_summary(2000, {}, p50=5.0, p99=6.0)
    assert _status(slow, "timing.latency") == "WARN"

"""The flight-computer contract's rules (docs/flight-computer.md), judged from one run.

Each rule reads what a session already records (its summary and run folder) and says
PASS, WARN or FAIL with a figure. FAIL: the flight computer broke the contract; WARN:
something optional is missing, or a figure a firmware engineer should look at.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

PASS, WARN, FAIL = "PASS", "WARN", "FAIL"
SHARE_PASS = 0.98  # lockstep answers (taken or stale) per HIL_SENSOR sent
SHARE_WARN = 0.90
STALE_SHARE_MAX = 0.01  # stale answers per HIL_SENSOR before it is a FAIL
# the HIL_SENSORs sent while the run free-wheels before the first answer, answered late
# ("older"): how many depends on how soon the FC gets the CPU, not on the flight's length
BACKLOG_MAX = 25  # 0.1 s at 250 Hz
BOOT_MAX = 2500  # HIL_SENSORs unanswered at the start (10 s at 250 Hz) before it is a WARN
HEARTBEAT_MIN_HZ = 0.5  # wall-clock rate; the contract asks for about 1 Hz
NOT_CHECKED = "not checked: the flight did not run"


@dataclass(frozen=True)
class RuleResult:
    """One rule's verdict: ``figure`` the measured value, ``detail`` what to do."""

    id: str
    title: str
    status: str
    figure: str
    detail: str = ""


def no_flight(why: str, clock: str) -> list[RuleResult]:
    """The verdicts when no HEARTBEAT came: the heartbeat rule fails, the rest unchecked."""
    out = [
        RuleResult(
            "link.heartbeat",
            "HEARTBEAT seen",
            FAIL,
            "none",
            f"{why}; send HEARTBEAT at about 1 Hz from the start (the simulator waits for "
            "it before it sends anything else)",
        )
    ]
    return out + [RuleResult(i, t, WARN, "-", NOT_CHECKED) for i, t in _titles(clock)[1:]]


def _titles(clock: str) -> list[tuple[str, str]]:
    rules = [
        ("link.heartbeat", "HEARTBEAT seen"),
        ("link.arming", "armed flag"),
    ]
    if clock != "realtime":
        rules += [
            ("lockstep.flag", "lockstep flag on HIL_ACTUATOR_CONTROLS"),
            ("lockstep.answer_per_sensor", "one answer per HIL_SENSOR"),
            ("lockstep.stale_answers", "answers carry their HIL_SENSOR's time_usec"),
            ("lockstep.resend", "no HIL_SENSOR resent for want of an answer"),
        ]
    else:
        rules.append(("timing.realtime", "real-time answers in order"))
    rules += [
        ("timing.latency", "answer latency (real time)"),
        ("actuators.controls", "actuator values finite and in range"),
        ("event.drogue", "drogue fired by the flight computer after apogee"),
        ("input.values", "command and text fields valid"),
        ("input.malformed", "no malformed frames"),
        ("event.statustext", "STATUSTEXT"),
        ("telemetry.estimate", "estimate telemetry for the scorecard"),
    ]
    return rules


def evaluate(
    summary: dict, run_dir: Path | None = None, sensor_rate_hz: float = 250.0
) -> list[RuleResult]:
    """Every rule for a session's ``summary`` (and its run folder, for the channels)."""
    link = summary.get("link", {})
    got = link.get("received", {})
    sent = link.get("sent", {}).get("HIL_SENSOR", 0)
    wall = summary.get("wall_time_s") or 0.0
    clock = summary.get("clock", "lockstep")
    out: list[RuleResult] = []

    def add(rule_id: str, status: str, figure: str, detail: str = "") -> None:
        out.append(RuleResult(rule_id, dict(_titles(clock))[rule_id], status, figure, detail))

    hb = got.get("HEARTBEAT", 0)
    hz = hb / wall if wall > 0 else 0.0
    if hb == 0:
        add("link.heartbeat", FAIL, "none", "send HEARTBEAT at about 1 Hz")
    elif hz < HEARTBEAT_MIN_HZ and hb < 2:
        add("link.heartbeat", WARN, f"{hb} in {wall:.1f} s", "send HEARTBEAT at about 1 Hz")
    else:
        add("link.heartbeat", PASS, f"{hb} in {wall:.1f} s ({hz:.1f}/s)")

    if summary.get("fc_armed"):
        add("link.arming", PASS, f"armed at {summary.get('t_fc_armed_s', 0.0):.2f} s")
    else:
        add(
            "link.arming",
            WARN,
            "never armed",
            "set bit 128 of HEARTBEAT base_mode or HIL_ACTUATOR_CONTROLS mode to launch "
            "on arm (run --launch-on arm)",
        )

    answers = got.get("HIL_ACTUATOR_CONTROLS", 0)
    if clock != "realtime":
        _lockstep_rules(add, link, sent, answers)
    else:
        suspect = link.get("realtime_suspect_answers", {})
        n = sum(suspect.values())
        add(
            "timing.realtime",
            PASS if n == 0 else WARN,
            f"{n} suspect of {answers}" + (f" {_kinds(suspect)}" if n else ""),
            "" if n == 0 else "time_usec went back, repeated, was 0 or ran ahead of the clock",
        )

    rtt = summary.get("round_trip_ms") or {}
    p50, p99 = rtt.get("p50"), rtt.get("p99")
    period_ms = 1e3 / sensor_rate_hz
    if p50 is None and answers:
        add("timing.latency", WARN, "no answer matched", "see the lockstep rules")
    elif p50 is None:
        add("timing.latency", FAIL, "no answers", "answer each HIL_SENSOR")
    else:
        # in real time a late answer is flown late: the tail counts. In lockstep the
        # simulator waits for it (lockstep.resend judges the wait), so the typical answer
        # is judged; its tail on a busy host is the host's scheduling, not the FC's
        name, judged = ("p99", p99) if clock == "realtime" else ("p50", p50)
        ok = judged <= period_ms
        add(
            "timing.latency",
            PASS if ok else WARN,
            f"p50 {p50:.2f} ms, p99 {p99:.2f} ms",
            "" if ok else f"{name} above one sensor period ({period_ms:g} ms)",
        )

    amap = summary.get("actuator_map", {})
    bad = amap.get("nan", 0) + amap.get("inf", 0)
    chans = driven_channels(run_dir)
    figure = f"channels driven {chans}" if chans is not None else "channels: no tlog"
    if bad:
        add(
            "actuators.controls",
            FAIL,
            f"{bad} non-finite ({amap.get('nonfinite_by_channel')}); {figure}",
            "every control must be a finite number (flown as neutral)",
        )
    elif amap.get("clamped", 0):
        add("actuators.controls", WARN, f"{amap['clamped']} beyond +-1; {figure}", "clamped")
    else:
        add("actuators.controls", PASS, figure)

    fired = summary.get("fc_events", {})
    lag = summary.get("fc_drogue_minus_apogee_s")
    if "drogue" not in fired:
        add(
            "event.drogue",
            WARN,
            "not fired",
            "fire the drogue after apogee (DO_PARACHUTE, DO_SET_SERVO or a channel)",
        )
    elif lag is not None and lag < 0:
        add("event.drogue", FAIL, f"{lag:+.2f} s from apogee", "fired before the true apogee")
    else:
        add(
            "event.drogue",
            PASS,
            "fired" + ("" if lag is None else f" {lag:.2f} s after the true apogee"),
        )

    rejected = summary.get("fc_rejected", {})
    n = sum(rejected.values())
    add(
        "input.values",
        FAIL if n else PASS,
        f"{n} refused" + (f" {rejected}" if n else ""),
        "COMMAND_LONG params must be finite; STATUSTEXT printable" if n else "",
    )
    bad_frames = link.get("malformed", 0)
    add(
        "input.malformed",
        FAIL if bad_frames else PASS,
        f"{bad_frames} malformed",
        f"reasons {link.get('malformed_reasons')}" if bad_frames else "",
    )
    texts = got.get("STATUSTEXT", 0)
    add("event.statustext", PASS, f"{texts} received", "" if texts else "optional")
    est = link.get("fc_estimate", {}).get("taken", 0)
    add(
        "telemetry.estimate",
        PASS if est else WARN,
        f"{est} estimates",
        "" if est else "send ALTITUDE / LOCAL_POSITION_NED to be scored (optional)",
    )
    return out


def _lockstep_rules(add, link: dict, sent: int, answers: int) -> None:
    if link.get("fc_lockstep_seen"):
        add("lockstep.flag", PASS, "set")
    else:
        add("lockstep.flag", FAIL, "never set", "set HIL_ACTUATOR_CONTROLS flags bit 0")
    stale = link.get("lockstep_stale_answers", {})
    taken = link.get("lockstep_answers_taken", 0)
    # every answer to a HIL_SENSOR, taken or dropped as stale: whether its time_usec is
    # right is lockstep.stale_answers' to judge. A duplicate is a second answer to one
    # already answered (and an answer before the first HIL_SENSOR answers none)
    answered = taken + sum(stale.values()) - stale.get("duplicate", 0)
    # the HIL_SENSORs sent while the FC booted (before its first answer of any kind) are
    # not its to answer: PX4 SITL answers from its first on, after 41 to 77 of them
    boot = link.get("sensors_before_first_answer") or 0
    due = max(sent - boot, 0)
    share = min(answered, due) / due if due else 0.0
    if due and (share >= SHARE_PASS or due - answered <= BACKLOG_MAX):
        status = PASS
    else:
        status = WARN if due and share >= SHARE_WARN else FAIL
    booted = f", the first {boot} sent while it booted" if boot else ""
    detail = "" if status == PASS else "answer every HIL_SENSOR once, as soon as it arrives"
    if status == PASS and boot > BOOT_MAX:
        status = WARN
        detail = (
            f"more than {BOOT_MAX} HIL_SENSOR went unanswered at the start: answer from the "
            "first one on (start the flight computer before the run)"
        )
    add(
        "lockstep.answer_per_sensor",
        status,
        f"{answered} answers to {due} HIL_SENSOR ({share:.1%}; {taken} taken{booted})",
        detail,
    )
    n = sum(stale.values())
    backlog_only = n == stale.get("older", 0)
    if n == 0:
        add("lockstep.stale_answers", PASS, "0 stale")
    elif backlog_only and n <= max(STALE_SHARE_MAX * sent, BACKLOG_MAX):
        add("lockstep.stale_answers", PASS, f"{n} older (a backlog at the start)")
    else:
        add(
            "lockstep.stale_answers",
            FAIL if n > STALE_SHARE_MAX * sent else WARN,
            f"{n} stale of {answers} {_kinds(stale)}",
            "each answer's time_usec must equal the HIL_SENSOR it answers, once",
        )
    resends = link.get("lockstep_resends", 0)
    add(
        "lockstep.resend",
        PASS if resends == 0 else FAIL if resends > STALE_SHARE_MAX * sent else WARN,
        f"{resends} resent",
        "" if resends == 0 else "answer each HIL_SENSOR within lockstep_resend_s (0.2 s)",
    )


def _kinds(counts: dict) -> str:
    return "(" + ", ".join(f"{k} {v}" for k, v in counts.items() if v) + ")"


def driven_channels(run_dir: Path | None) -> list[int] | None:
    """The HIL_ACTUATOR_CONTROLS channels that were ever non-zero, from the run's tlog."""
    if run_dir is None or not (Path(run_dir) / "telemetry.tlog").is_file():
        return None
    from links.mavlink.wire import mavutil

    log = mavutil.mavlink_connection(str(Path(run_dir) / "telemetry.tlog"))
    seen: set[int] = set()
    try:
        while (m := log.recv_match(type="HIL_ACTUATOR_CONTROLS")) is not None:
            seen.update(i for i, v in enumerate(m.controls) if v != 0.0)
    finally:
        log.close()
    return sorted(seen)


def report(rules: list[RuleResult]) -> dict:
    """The JSON report: rules, and how many passed, failed and warned."""
    return {
        "rules": [asdict(r) for r in rules],
        "passed": sum(r.status == PASS for r in rules),
        "failed": sum(r.status == FAIL for r in rules),
        "warned": sum(r.status == WARN for r in rules),
    }


def lines(rules: list[RuleResult]) -> list[str]:
    """One line a rule: status, id, figure, and what to do."""
    width = max(len(r.id) for r in rules)
    return [
        f"{r.status}  {r.id:<{width}}  {r.figure}" + (f"  ({r.detail})" if r.detail else "")
        for r in rules
    ]

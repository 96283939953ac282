"""Values from the flight computer, checked where they are used: actuator controls (NaN,
inf, huge), COMMAND_LONG params, STATUSTEXT text; and the strict, rate-limited event log.
Property-based (Hypothesis, bounded) where the input space is the point."""

from __future__ import annotations

import json
import math
import unicodedata

from hypothesis import given, settings
from hypothesis import strategies as st

from hil.config import load_rocket
from hil.config.hil_sections import FcEventMap
from hil.runs.event_log import BURST, RATE, EventLimiter, dumps_strict, json_safe
from hil.session.actuator_map import ActuatorMap, EventWatch
from links.mavlink.inbound import MAX_TEXT, InboundCheck, printable_text
from tests.hil_helpers import CONFIGS

NAN = float("nan")
INF = float("inf")
BOUNDED = settings(max_examples=200, deadline=None)
f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)


def refuse(token):
    raise ValueError(f"not JSON: {token}")


# ---- actuator controls ------------------------------------------------------------------

ROCKET = load_rocket(CONFIGS / "canard-controlled.toml")
X_CG = 0.6  # any CG: the canards' direct mix does not depend on it


@BOUNDED
@given(st.lists(f32, min_size=16, max_size=16))
def test_controls_never_reach_the_fins_non_finite_or_beyond_full_scale(controls):
    amap = ActuatorMap(ROCKET.hil, ROCKET.airframe, X_CG)
    fins = amap.fins(tuple(controls))
    full = math.radians(10.0)  # the canards' max_deflection_deg, trims 0
    assert all(math.isfinite(d) and abs(d) <= full * (1 + 1e-12) for d in fins)
    chans = controls[:4]  # channels = [0, 1, 2, 3]
    st_ = amap.stats
    assert st_.nan == sum(1 for v in chans if v != v)
    assert st_.inf == sum(1 for v in chans if math.isinf(v))
    assert st_.clamped == sum(1 for v in chans if math.isfinite(v) and abs(v) > 1.0)
    for k, v in enumerate(chans):
        if not math.isfinite(v):
            assert fins[k] == 0.0  # taken as neutral
    d = st_.as_dict()
    assert sum(d["nonfinite_by_channel"].values()) == st_.nan + st_.inf
    json.dumps(d, allow_nan=False)


def test_huge_and_infinite_controls_by_hand():
    amap = ActuatorMap(ROCKET.hil, ROCKET.airframe, X_CG)
    fins = amap.fins((3.4e38, -INF, NAN, 0.5) + (0.0,) * 12)
    full = math.radians(10.0)
    assert fins[:4] == (full, 0.0, 0.0, 0.5 * full)
    assert fins[4:] == (0.0,) * 4  # the fixed tail fins
    assert amap.stats.as_dict() == {
        "nan": 1,
        "inf": 1,
        "clamped": 1,
        "nonfinite_by_channel": {"1": 1, "2": 1},
    }


def test_infinite_channel_never_fires_an_event_a_finite_one_does():
    watch = EventWatch((FcEventMap(name="drogue", channel=8, threshold=0.5),))
    controls = [0.0] * 16
    controls[8] = INF
    assert watch.channels(1.0, tuple(controls)) == []
    controls[8] = NAN
    assert watch.channels(1.1, tuple(controls)) == []
    controls[8] = 0.7
    assert watch.channels(1.2, tuple(controls)) == ["drogue"]


# ---- COMMAND_LONG --------------------------------------------------------------------------

EVENTS = (
    FcEventMap(name="drogue", command="servo:9", pwm_threshold=1700.0),
    FcEventMap(name="main", command="parachute"),
)


@BOUNDED
@given(st.sampled_from([183, 208, 400, 0, 65535]), st.lists(f32, min_size=7, max_size=7))
def test_any_command_long_params_never_raise_and_fire_only_on_exact_values(command, params):
    watch = EventWatch(EVENTS)
    check = InboundCheck()
    p = check.command_params(params)
    fired = watch.command(1.0, command, p)
    want = []
    if command == 183 and p[0] == 9.0 and math.isfinite(p[1]) and p[1] >= 1700.0:
        want = ["drogue"]
    if command == 208 and p[0] == 2.0:
        want = ["main"]
    assert fired == want
    assert sum(check.rejected.values()) == sum(1 for v in params if not math.isfinite(v))


def test_do_set_servo_nan_inf_and_fractions_are_refused_without_raising():
    watch = EventWatch(EVENTS)
    for params in ((NAN, 1900.0), (INF, 1900.0), (9.0, NAN), (9.0, -INF), (9.5, 1900.0)):
        assert watch.command(1.0, 183, params + (0.0,) * 5) == []
    assert watch.rejected == 4  # the NaN/inf ones; 9.5 is simply not servo 9
    assert watch.command(2.0, 183, (9.0, 1900.0) + (0.0,) * 5) == ["drogue"]
    assert watch.command(2.0, 183, ()) == []  # a link handing over no params at all


def test_params_that_are_not_numbers_are_counted_as_type():
    check = InboundCheck()
    assert math.isnan(check.command_params(["x", None, 1.0])[0])
    assert check.as_dict() == {"command_long.param1.type": 1, "command_long.param2.type": 1}


# ---- STATUSTEXT --------------------------------------------------------------------------


def test_statustext_escapes_terminal_controls_and_counts_problems():
    check = InboundCheck()
    sev, text = check.statustext(4, "\x1b[2Jarmed\u202eevil\x7f")
    assert (sev, text) == (4, "\\x1b[2Jarmed\\u202eevil\\x7f")
    assert check.statustext(255, b"\xc3\xa9t\xe9\x00hidden") == (7, "\u00e9t\ufffd")
    assert check.as_dict() == {
        "statustext.severity.range": 1,
        "statustext.text.control": 1,
        "statustext.text.undecodable": 1,
    }
    assert printable_text(12345) == ("12345", ["type"])


@BOUNDED
@given(st.one_of(st.text(), st.binary(max_size=300)))
def test_any_statustext_becomes_one_printable_bounded_line(raw):
    text, problems = printable_text(raw)
    assert len(text) <= MAX_TEXT
    assert all(unicodedata.category(c)[0] != "C" for c in text)
    assert "\n" not in text and "\r" not in text and "\x1b" not in text
    text.encode("utf-8")  # valid UTF-8 (no lone surrogates)
    assert set(problems) <= {"undecodable", "control", "too_long"}


# ---- events.jsonl ------------------------------------------------------------------------

KEY = st.text(alphabet="abxyz_0", min_size=1, max_size=5)
leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.floats(),
    st.text(max_size=20),
    st.binary(max_size=8),
)
tree = st.recursive(
    leaf,
    lambda kids: st.one_of(st.lists(kids, max_size=4), st.dictionaries(KEY, kids, max_size=4)),
    max_leaves=12,
)


def count_nonfinite(obj) -> int:
    if isinstance(obj, float):
        return 0 if math.isfinite(obj) else 1
    if isinstance(obj, dict):
        return sum(count_nonfinite(v) for v in obj.values())
    if isinstance(obj, list):
        return sum(count_nonfinite(v) for v in obj)
    return 0


def at(obj, path: str):
    for part in path.split("."):
        obj = obj[int(part)] if isinstance(obj, list) else obj[part]
    return obj


@settings(max_examples=100, deadline=None)
@given(st.dictionaries(KEY, tree, max_size=4))
def test_any_record_is_one_strict_json_line_with_its_nonfinite_places(rec):
    line = dumps_strict(dict(rec))
    assert "\n" not in line
    back = json.loads(line, parse_constant=refuse)
    bad = []
    json_safe(dict(rec), bad)
    assert back.get("nonfinite", []) == bad
    assert len(bad) == count_nonfinite(rec)
    for path in bad:
        assert at(back, path) is None


def test_nonfinite_params_written_as_null_with_their_places():
    line = dumps_strict({"event": "fc_command", "params": [NAN, 1.0, INF, -INF]})
    back = json.loads(line, parse_constant=refuse)
    assert back["params"] == [None, 1.0, None, None]
    assert back["nonfinite"] == ["params.0", "params.2", "params.3"]


def test_limiter_burst_then_rate_per_second_of_run_time():
    lim = EventLimiter()
    first = sum(lim.allow("fc_command", 0.0) for _ in range(1000))
    assert first == BURST
    # one second of run time later: RATE more, not another burst
    second = sum(lim.allow("fc_command", 1.0) for _ in range(1000))
    assert second == RATE
    assert lim.suppressed == {"fc_command": 2000 - BURST - RATE}
    # other kinds have their own budget, and the landmarks are never limited
    assert lim.allow("statustext", 1.0) and lim.allow("end", 1.0)
    assert all(lim.allow("launch", 1.0) for _ in range(500))
    # a suppressed record at most once per REPORT_S, carrying what it has not reported
    assert lim.report_due(1.0) == {"fc_command": 2000 - BURST - RATE}
    lim.allow("fc_command", 1.0)
    assert lim.report_due(1.5) is None
    assert lim.report_due(2.0) == {"fc_command": 1}

"""Mission files: a rocket, the links, the clock, the environment, events and expectations."""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.config.reader import Table, load_toml
from links.can import health

CLOCKS = ("realtime", "lockstep", "fast")
# a mission is a script of tens of events; past these it is a mistake or an attack
MAX_EVENTS = 10_000
MAX_EXPECTATIONS = 10_000
ACTIONS = (
    "servo-stuck",
    "servo-slow",
    "servo-silent",
    "servo-noisy",
    "servo-intermittent",
    "servo-wrong-sign",
    "servo-offline",
    "servo-clear",
    "can-bus-off",
    "can-error-burst",
    "sensor-dropout",
    "sensor-bias",
    "sensor-saturation",
    "gps-loss",
    "link-drop",
    "link-latency",
    "gust",
    "wind",
    "command",
    "ignition-fails",
    "separation-late",
    "end",
)
STAGE_ACTIONS = ("ignition-fails", "separation-late")  # a staged rocket's faults
SENSORS = ("imu", "baro", "mag", "gps", "pitot")
# per-tick quantities for conditions and continuous expectations
QUANTITIES = (
    "altitude",
    "altitude_m",
    "mach",
    "speed",
    "speed_mps",
    "alpha",
    "alpha_deg",
    "roll_rate",
    "roll_rate_dps",
    "q_dps",
    "t",
)
# summary keys an [[expect]] may name (dotted for a table's entry: "realtime.overrun_pct"):
# the flight figures, the session's, and those a mission adds
FLIGHT_KEYS = (
    "apogee_m",
    "t_apogee_s",
    "max_speed_mps",
    "max_mach",
    "max_accel_mps2",
    "max_alpha_deg",
    "min_static_margin_cal",
    "rail_exit_speed_mps",
    "t_rail_exit_s",
    "burnout_time_s",
    "t_landing_s",
    "landing_north_m",
    "landing_east_m",
    "chutes_deployed_s",
    "events",
    "outside_envelope",
    "validity_warnings",
    "rocket",
    "chutes_fired_by",
    "t_end_s",
    "static_margin_negative",
    "static_margin_preflight_cal",
    "energy_audit",  # e.g. key = "energy_audit.max_rise_j_per_kg"
    "warnings",
    # a staged rocket's: stage_events.ignition.by (the first entry of that event),
    # stage_fired_by.separation, the sustainer's ignition figures
    "stage_events",
    "dropped_stages",
    "booster",
    "stage_fired_by",
    "separation_t_s",
    "separation_altitude_m",
    "ignition_t_s",
    "sustainer_ignition_tilt_deg",
    "sustainer_ignition_altitude_m",
    "sustainer_lit",
)
SESSION_KEYS = (
    "ended",
    "flew",
    "run_dir",
    "clock",
    "ticks",
    "sim_time_s",
    "t_launch_s",
    "fc_armed",
    "t_fc_armed_s",
    "wall_time_s",
    "real_time_factor",
    "realtime",
    "realtime_held",
    "messages",
    "rates_hz",
    "round_trip_ms",
    "tick_work",
    "clock_rebased",
    "link",
    "actuator_map",
    "fc_events",
    "fc_drogue_minus_apogee_s",
    "final_attitude_deg",
    "can",
    "fc_rejected",
    "fc_statustexts",
    "events_log",
)
MISSION_KEYS = (
    "mission",
    "mission_events",
    "max_roll_rate_dps",
    "link_loss_s",
    "no_unhandled_servo_fault",
    "landing_distance_m",
    "overruns",
    "servo_health_counts",
    "sensor_dropped",
    "sensor_biased",
    "imu_saturated_samples",
    "gps_no_fix_messages",
    "gps_fix_lost_s",
    "link_fault_dropped",
    "link_fault_delayed",
    "link_max_delay_s",
    "fc_answer_lag_max_s",
    "wind_overlays",
    "drift_m",
    "can_error_frames",
    # the flight computer's own fate (a command-started FC): fc_fate is "ok", "crashed",
    # "hung" or "refused"; each as a flag too, and what it last wrote
    "fc_fate",
    "fc_crashed",
    "fc_hung",
    "fc_refused",
    "fc_exit_code",
    "fc_stderr_tail",
    # per chute (name -> value): the true altitude above the pad and airspeed at deployment
    "deployment_altitude_m",
    "deployment_speed_mps",
)
# the scorecard's figures (hil.scorecard), added when an [[expect]] names one
SCORECARD_KEYS = (
    "fc_altitude_error_m",
    "fc_vertical_speed_error_mps",
    "fc_attitude_error_deg",
    "fc_nose_direction_error_deg",
    "fc_position_error_m",
    "fc_estimator_invalid_s",
    "fc_apogee_detect_delay_s",
)
SCORE_ENTRIES = ("max", "rms", "mean", "n", "t_max_s", "by_phase")
SUMMARY_KEYS = FLIGHT_KEYS + SESSION_KEYS + MISSION_KEYS + SCORECARD_KEYS + ("scorecard_error",)
# (the entries of the tables whose entries are known before the flight; the other
# tables, such as link, can and fc_events, take any entry)
REALTIME_KEYS = (
    "ticks",
    "overruns",
    "overrun_pct",
    "stalls",
    "longest_stall_ticks",
    "lateness_us",
    "held",
    "thresholds",
    "gc_collections",
    "fine_timer_slack",
    "rt",
    "max_catch_up_s",
    "clock_rebased",
    "rebased_s",
    "longest_rebase_s",
    "missed_deadlines",
)
MESSAGE_KEYS = ("hil_sensor", "hil_gps", "hil_actuator_controls")
HEALTH_KINDS = (
    *health.FAULT_KINDS,
    health.RECOVERED,
    health.NODE_WARNING,
    health.NODE_MODE,
    health.NODE_RESTART,
    health.ERROR_FRAMES,
    health.BUS_STATE,
    health.TX_ERROR,
    health.NODE_ID_COLLISION,
    health.SECOND_COMMANDER,
    health.COMMANDER,
    health.MAPPING,
    health.POLICY,
)
TABLE_ENTRIES = {
    "realtime": REALTIME_KEYS,
    "messages": MESSAGE_KEYS,
    "rates_hz": MESSAGE_KEYS,
    "round_trip_ms": ("p50", "p99", "n"),
    "tick_work": (
        "ticks",
        "mean_us",
        "p50_us",
        "p99_us",
        "max_us",
        "slow_threshold_us",
        "slow_ticks",
    ),  # fmt: skip
    "actuator_map": ("nan", "inf", "clamped", "nonfinite_by_channel"),
    "stage_fired_by": ("separation", "ignition"),
    "stage_events": ("separation", "ignition"),
    "sensor_dropped": SENSORS,
    "sensor_biased": SENSORS,
    "servo_health_counts": HEALTH_KINDS,
    **{
        k: SCORE_ENTRIES
        for k in SCORECARD_KEYS
        if k not in ("fc_estimator_invalid_s", "fc_apogee_detect_delay_s")
    },
}
# MAVLink commands a mission's "command" event may name (or give the number)
MAV_CMDS = {
    "MAV_CMD_COMPONENT_ARM_DISARM": 400,
    "MAV_CMD_DO_PARACHUTE": 208,
    "MAV_CMD_DO_SET_SERVO": 183,
}


def _nearest(word: str, choices) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_summary_key(t: Table, key: str) -> None:
    """Refuse an [[expect]] key the summary will not have, naming the nearest one."""
    head, _, rest = key.partition(".")
    if head not in SUMMARY_KEYS:
        raise t.error(
            "key",
            "not a summary key" + _nearest(head, SUMMARY_KEYS),
            key,
            "one of " + ", ".join(sorted(SUMMARY_KEYS)),
        )
    entries = TABLE_ENTRIES.get(head)
    if rest and entries is not None:
        entry = rest.split(".")[0]
        if entry not in entries:
            raise t.error(
                "key",
                f"{head} has no entry {entry!r}" + _nearest(entry, entries),
                key,
                f"{head}." + f", {head}.".join(entries),
            )


# "t = 3.2", "after burnout + 0.5", "altitude > 1500", "mach > 0.9", "apogee", "on arm",
# "after start + 0.5" (session time, before launch too)
_T = re.compile(r"^t\s*=\s*([0-9.eE+-]+)$")
_AFTER = re.compile(
    r"^after\s+(start|launch|burnout|apogee|main|rail exit|arm)\s*(?:\+\s*([0-9.eE+-]+))?$"
)
_CMP = re.compile(r"^(altitude|mach|speed|alpha|roll_rate|t)\s*(>|<|>=|<=)\s*([0-9.eE+-]+)$")


@dataclass(frozen=True)
class Condition:
    """When an event fires: at a flight time (s after launch), after a flight event plus
    a delay (``start`` counts session time, so it can fire on the pad), or when a
    quantity crosses a value (``altitude`` m above the pad, ``mach``, ``speed`` m/s,
    ``alpha`` deg, ``roll_rate`` deg/s, ``t`` flight time s)."""

    kind: str  # time | after | compare | apogee | arm
    ref: str = ""
    value: float = 0.0
    op: str = ">"
    text: str = ""


@dataclass(frozen=True)
class MissionEvent:
    """One [[events]] entry: when, what, with which parameters."""

    when: Condition
    action: str
    params: dict[str, Any]
    index: int


@dataclass(frozen=True)
class Expectation:
    """A bound on a summary key (``min``/``max``/``equals``; ``contains``: a text the
    value, or one of a list's texts, holds), checked at the end, or on a per-tick
    quantity when ``continuous`` (the worst value seen is reported)."""

    name: str
    key: str
    min: float | None = None
    max: float | None = None
    equals: Any = None
    continuous: bool = False
    contains: str | None = None


@dataclass(frozen=True)
class FcSpec:
    """[fc]: the flight computer (a URL, or the loopback mock with its gains)."""

    url: str = "mock"  # "mock": the loopback FC in this process; else a URL for `run`
    listen: str = "tcpin:127.0.0.1:0"  # where we listen when the FC is the mock
    kp: float = 0.05
    kq: float = 0.0
    kr: float = 0.0
    placement: str = "tail"
    fins: tuple[tuple[int, float, float], ...] = ()  # (channel, azimuth deg, sign)
    drogue_channel: int | None = None
    main_channel: int | None = None
    main_alt: float | None = None
    arm_after: float | None = 1.0
    lockstep: bool = True
    telemetry_hz: float = 0.0  # the mock's estimate sent as telemetry (for the scorecard)
    telemetry_url: str = ""  # the FC's ground-station port, recorded (run --fc-telemetry)
    # the mock answers once before its HEARTBEAT, so the session waits for every answer
    # from the first HIL_SENSOR on: the flight does not depend on when its thread runs
    announce_lockstep: bool = False
    # url = "command": this program is the flight computer, started for the mission with
    # {port} (where the mission listens), {instance}, {workdir} and {seed} filled in
    command: str = ""
    instance: int = 0
    startup_timeout_s: float = 30.0  # it must connect within this long (else "refused")
    answer_timeout_s: float = 10.0  # no answer for this long in flight: "hung"
    # the loopback FC stages a staged rocket (None: if the rocket is staged), on the
    # rocket's [events.separation]/[events.ignition] channels and stage delays unless set
    stage: bool | None = None
    max_tilt_deg: float | None = None
    separation_delay_s: float | None = None
    ignition_delay_s: float | None = None


@dataclass(frozen=True)
class CanSpec:
    """[can]: the servo bus of a mission."""

    url: str = ""
    mode: str = "sim-drives"
    mock_servos: bool = True


@dataclass(frozen=True)
class Mission:
    """A mission file, checked: rocket, overrides, events, expectations."""

    path: str
    name: str
    rocket: Path
    clock: str
    duration: float | None
    launch_on: str
    seed: int
    rate_hz: float | None
    sensor_rate_hz: float | None
    fc: FcSpec
    can: CanSpec | None
    overrides: dict[str, Any]
    events: tuple[MissionEvent, ...]
    expectations: tuple[Expectation, ...]
    ground_truth: bool = False
    extra: dict[str, Any] = field(default_factory=dict)
    scorecard: bool = False  # the scorecard's figures in the summary whatever is expected


def parse_condition(t: Table, key: str) -> Condition:
    """An event's ``when`` text as a Condition."""
    text = " ".join(str(t.get(key, str)).strip().lower().split())
    if m := _T.match(text):
        return Condition("time", value=float(m.group(1)), text=text)
    if m := _AFTER.match(text):
        ref = m.group(1).replace(" ", "_")
        return Condition("after", ref=ref, value=float(m.group(2) or 0.0), text=text)
    if m := _CMP.match(text):
        return Condition(
            "compare", ref=m.group(1), op=m.group(2), value=float(m.group(3)), text=text
        )
    if text == "apogee":
        return Condition("after", ref="apogee", text=text)
    if text == "on arm":
        return Condition("after", ref="arm", text=text)
    raise t.error(
        key,
        "not a condition",
        text,
        '"t = 3.2", "after burnout + 0.5", "after start + 0.5", "altitude > 1500", '
        '"mach > 0.9", "apogee" or "on arm"',
    )


def _event(t: Table, i: int) -> MissionEvent:
    when = parse_condition(t, "when")
    action = t.get("do", str, choices=ACTIONS)
    params: dict[str, Any] = {}
    for k in list(t.data):
        if k in ("when", "do"):
            continue
        params[k] = t.raw(k)
    if action.startswith("servo-") and "servo" not in params:
        raise t.error("servo", "missing: which servo", None, '"canards[0]" (fin set and index)')
    if action.startswith("sensor-") and params.get("sensor") not in SENSORS:
        raise t.error(
            "sensor",
            "missing or unknown sensor",
            params.get("sensor"),
            "one of " + ", ".join(SENSORS),
        )
    if action == "command":
        cmd = params.get("command")
        if cmd is None:
            raise t.error("command", "missing: the MAVLink command (id or MAV_CMD_ name)")
        if isinstance(cmd, bool) or not isinstance(cmd, int | str):
            raise t.error("command", "wrong type", cmd, "a command number or MAV_CMD_ name")
        if isinstance(cmd, str) and cmd not in MAV_CMDS:
            raise t.error(
                "command",
                "unknown command" + _nearest(cmd, MAV_CMDS),
                cmd,
                "a command number or one of " + ", ".join(MAV_CMDS),
            )
        if isinstance(cmd, int) and not 0 <= cmd <= 65535:
            raise t.error("command", "out of range", cmd, "a MAV_CMD number 0..65535")
        cp = params.get("params", [])
        if not isinstance(cp, list) or len(cp) > 7 or not all(_is_number(x) for x in cp):
            raise t.error("params", "bad command parameters", cp, "a list of up to 7 numbers")
    if action == "sensor-bias":
        n = 3 if params["sensor"] in ("imu", "mag") else 1
        for k, count in (("value", n), ("gyro_dps", 3)):
            v = params.get(k)
            if v is None:
                continue
            if k == "gyro_dps" and params["sensor"] != "imu":
                raise t.error(k, 'a gyro bias is for sensor = "imu"', v)
            ok = _is_number(v) or (
                isinstance(v, list) and len(v) == count and all(_is_number(x) for x in v)
            )
            if not ok:
                raise t.error(k, "bad bias", v, f"a number or a list of {count} numbers")
    for k in (
        "duration",
        "position_deg",
        "factor",
        "sigma_deg",
        "latency_s",
        "count",
        "period",
        "duty",
        "accel_range_g",
        "speed",
        "direction_deg",
        "down",
        "late_s",
    ):
        if k in params and (isinstance(params[k], bool) or not isinstance(params[k], int | float)):
            raise t.error(k, "wrong type", params[k], "a number")
    t.finish()
    return MissionEvent(when, action, params, i)


def _is_number(x) -> bool:
    import math

    return not isinstance(x, bool) and isinstance(x, int | float) and math.isfinite(x)


def _expect(t: Table) -> Expectation:
    e = Expectation(
        name=t.get("name", str, t.get("key", str)),
        key=t.get("key", str),
        min=t.get("min", float, None),
        max=t.get("max", float, None),
        equals=t.raw("equals", None),
        continuous=t.get("continuous", bool, False),
        contains=t.get("contains", str, None),
    )
    if e.min is None and e.max is None and e.equals is None and e.contains is None:
        raise t.error("key", "an expectation needs min, max or equals (or contains)", e.key)
    if e.continuous and e.key not in QUANTITIES:
        raise t.error(
            "key",
            "not a per-tick quantity" + _nearest(e.key, QUANTITIES),
            e.key,
            "one of " + ", ".join(QUANTITIES),
        )
    if not e.continuous:
        check_summary_key(t, e.key)
    if e.continuous and e.equals is not None:
        raise t.error("equals", "a continuous expectation takes min and/or max", e.equals)
    if e.continuous and e.contains is not None:
        raise t.error("contains", "a continuous expectation takes min and/or max", e.contains)
    t.finish()
    return e


def _fins(t: Table) -> tuple[tuple[int, float, float], ...]:
    raw = t.raw("fins", "")
    if isinstance(raw, str):
        out = []
        for item in (x for x in raw.split(",") if x.strip()):
            parts = item.split(":")
            try:
                out.append(
                    (int(parts[0]), float(parts[1]), float(parts[2]) if len(parts) > 2 else 1.0)
                )
            except (ValueError, IndexError):
                raise t.error("fins", "bad fin", item, "CH:AZDEG[:SIGN],...") from None
        return tuple(out)
    rows = t.rows("fins", 3)
    return tuple((int(c), a, s) for c, a, s in rows)


def _arm_after(t: Table, default: float | None) -> float | None:
    # "never" (or false): the FC stays disarmed until a mission command arms it
    raw = t.raw("arm_after", default)
    if raw is False or raw == "never":
        return None
    return t.get("arm_after", float, default, nonneg=True)


def _capped(top: Table, name: str, most: int) -> list[Table]:
    """The [[name]] tables, refused past ``most`` before any is read."""
    raw = top.raw(name, [])
    if isinstance(raw, list) and len(raw) > most:
        raise top.error(name, f"{len(raw)} [[{name}]] tables, too many", None, f"at most {most}")
    return top.tables(name)


def load_mission(path: str | Path) -> Mission:
    """Read and check a mission file (UserError naming what is wrong)."""
    path = Path(path)
    top = Table(load_toml(path), path)
    m = top.table("mission", required=True)
    rocket = (path.parent / m.get("rocket", str)).resolve()
    if not rocket.is_file():
        raise m.error(
            "rocket", "no such rocket file", str(rocket), "a path relative to the mission"
        )
    name = m.get("name", str, path.stem)
    clock = m.get("clock", str, "fast", choices=CLOCKS)
    duration = m.get("duration", float, None, positive=True)
    launch_on = m.get("launch_on", str, "now")
    seed = m.get("seed", int, 1, lo=0)
    rate = m.get("rate_hz", float, None, positive=True)
    srate = m.get("sensor_rate_hz", float, None, positive=True)
    truth = m.get("ground_truth", bool, False)
    scorecard = m.get("scorecard", bool, False)
    m.finish()
    ft = top.table("fc")
    d = FcSpec()
    fc = FcSpec(
        url=ft.get("url", str, d.url),
        listen=ft.get("listen", str, d.listen),
        kp=ft.get("kp", float, d.kp, nonneg=True),
        kq=ft.get("kq", float, d.kq, nonneg=True),
        kr=ft.get("kr", float, d.kr, nonneg=True),
        placement=ft.get("placement", str, d.placement, choices=("tail", "canard")),
        fins=_fins(ft),
        drogue_channel=ft.get("drogue_channel", int, None, lo=0, hi=15),
        main_channel=ft.get("main_channel", int, None, lo=0, hi=15),
        main_alt=ft.get("main_alt", float, None, positive=True),
        arm_after=_arm_after(ft, d.arm_after),
        lockstep=ft.get("lockstep", bool, True),
        telemetry_hz=ft.get("telemetry_hz", float, 0.0, nonneg=True),
        telemetry_url=ft.get("telemetry_url", str, ""),
        announce_lockstep=ft.get("announce_lockstep", bool, False),
        command=ft.get("command", str, ""),
        instance=ft.get("instance", int, 0, lo=0, hi=1000),
        startup_timeout_s=ft.get("startup_timeout_s", float, d.startup_timeout_s, positive=True),
        answer_timeout_s=ft.get("answer_timeout_s", float, d.answer_timeout_s, positive=True),
        stage=ft.get("stage", bool, None),
        max_tilt_deg=ft.get("max_tilt_deg", float, None, lo=0.0, hi=180.0),
        separation_delay_s=ft.get("separation_delay_s", float, None, lo=0.0, hi=60.0),
        ignition_delay_s=ft.get("ignition_delay_s", float, None, lo=0.0, hi=60.0),
    )
    if (fc.url == "command") != bool(fc.command):
        raise ft.error(
            "command",
            'url = "command" and command = "..." go together',
            fc.command or None,
            'url = "command" with command = "PROGRAM --port {port}"',
        )
    ft.finish()
    can = None
    if top.has("can"):
        ct = top.table("can")
        can = CanSpec(
            url=ct.get("url", str),
            mode=ct.get(
                "mode", str, "sim-drives", choices=("sim-drives", "fc-drives", "simulated")
            ),
            mock_servos=ct.get("mock_servos", bool, True),
        )
        ct.finish()
    overrides = dict(top.raw("rocket_overrides", {}))
    if not isinstance(overrides, dict):
        raise top.error("rocket_overrides", "must be a table", overrides)
    env = top.table("environment")
    for key, (table, field_name) in {
        "wind_speed": ("wind", "speed"),
        "wind_direction_deg": ("wind", "direction_deg"),
        "turbulence": ("wind", "turbulence"),
        "wind_profile": ("wind", "profile"),
        "temperature_offset": ("environment", "temperature_offset"),
        "ground_temperature": ("environment", "ground_temperature"),
        "ground_pressure": ("environment", "ground_pressure"),
    }.items():
        if env.has(key):
            overrides.setdefault(table, {})[field_name] = env.raw(key)
    # the mission's air replaces the rocket's: its temperature one way or the other
    # (None: the merge drops the rocket's key)
    for key, other in (
        ("temperature_offset", "ground_temperature"),
        ("ground_temperature", "temperature_offset"),
    ):
        if env.has(key) and not env.has(other):
            overrides["environment"][other] = None
    env.finish()
    if top.has("launch"):
        overrides.setdefault("launch", {}).update(top.raw("launch"))
    overrides.setdefault("environment", {})["seed"] = seed
    events = tuple(_event(t, i) for i, t in enumerate(_capped(top, "event", MAX_EVENTS)))
    expectations = tuple(_expect(t) for t in _capped(top, "expect", MAX_EXPECTATIONS))
    top.finish()
    return Mission(
        path=str(path),
        name=name,
        rocket=rocket,
        clock=clock,
        duration=duration,
        launch_on=launch_on,
        seed=seed,
        rate_hz=rate,
        sensor_rate_hz=srate,
        fc=fc,
        can=can,
        overrides=overrides,
        events=events,
        expectations=expectations,
        ground_truth=truth,
        scorecard=scorecard,
    )


SERVO_ACTIONS = tuple(a for a in ACTIONS if a.startswith("servo-") or a.startswith("can-"))
# what the simulated servo model (no CAN bus) can be made to do
MODEL_SERVO_ACTIONS = ("servo-stuck", "servo-clear")


def model_servo_names(rocket) -> dict[str, int]:
    """The simulated servos, ``fins[index]`` (as CAN servos are named) -> the fin's place
    in the flat deflection tuple (every fin of a movable set)."""
    out: dict[str, int] = {}
    i = 0
    for fins in rocket.airframe.fins:
        for k in range(fins.count):
            if fins.movable:
                out[f"{fins.name}[{k}]"] = i
            i += 1
    return out


def check_against_rocket(mission: Mission, rocket) -> None:
    """What a mission asks of its rocket, checked before anything opens or waits: servo
    and CAN faults need loopback servos on a virtual bus, servo names exist, the clock
    suits the servos. UserError (exit 2) naming the mission file, the event and the key."""
    from links.errors import UserError

    where = mission.path
    can = mission.can
    bus_cfg = rocket.can
    interface = None
    if can is not None and can.mode != "simulated":
        if bus_cfg is None:
            raise UserError(
                f"{where}: [can] is set but {mission.rocket} has no [can] table with its "
                "[[can.servos]]"
            )
        interface = (can.url.partition(":")[0] if can.url else bus_cfg.interface).strip()
        if can.mock_servos and interface != "virtual":
            raise UserError(
                f"{where}: [can] mock_servos = true needs a virtual: bus (the loopback servos "
                f"run in this process), not {can.url or bus_cfg.url}"
            )
        if interface != "virtual" and mission.clock != "realtime":
            raise UserError(
                f'{where}: [mission] clock = "{mission.clock}" with CAN servos on '
                f"{can.url or bus_cfg.url}: servos on a real bus (anything but virtual:, "
                'udp_multicast included) run in real time only; expected clock = "realtime"'
            )
    for ev in mission.events:
        if ev.action in STAGE_ACTIONS and not rocket.stages:
            raise UserError(
                f"{where}: event[{ev.index}] (do = {ev.action!r}): a staging fault needs a "
                f"staged rocket; {mission.rocket} has no [[stages]]"
            )
        late = ev.params.get("late_s", 1.0)
        if ev.action == "separation-late" and not 0.0 < late <= 60.0:
            raise UserError(
                f"{where}: event[{ev.index}] (do = 'separation-late'): late_s = {late!r}; "
                "expected 0 < late_s <= 60 s"
            )
    names = [s.name for s in bus_cfg.servos] if bus_cfg is not None else []
    for ev in mission.events:
        if ev.action not in SERVO_ACTIONS:
            continue
        label = f"{where}: event[{ev.index}] (do = {ev.action!r})"
        if interface is None and ev.action in MODEL_SERVO_ACTIONS:
            # no CAN bus: the fault is put on the simulated servo model
            models = model_servo_names(rocket)
            if ev.params.get("servo") not in models:
                raise UserError(
                    f"{label}: servo = {ev.params.get('servo')!r} is not a movable fin of "
                    f"{mission.rocket}; expected one of {', '.join(models) or '(none)'}"
                )
            continue
        if interface is None or not can.mock_servos:
            raise UserError(
                f"{label}: servo and CAN faults are injected into loopback servos; expected "
                "a [can] table with a virtual: url, mode sim-drives or fc-drives and "
                "mock_servos = true (without CAN, the simulated servo model takes "
                f"{' and '.join(MODEL_SERVO_ACTIONS)} only)"
            )
        name = ev.params.get("servo")
        if ev.action.startswith("servo-") and name not in names:
            raise UserError(
                f"{label}: servo = {name!r} is not a CAN servo of {mission.rocket} "
                f"([[can.servos]]); expected one of {', '.join(names)}"
            )

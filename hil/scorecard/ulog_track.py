"""The flight computer's estimate and decisions from its own ULog (PX4 writes one every
armed flight), read with pyulog (the ``ulog`` extra).

Topics: ``vehicle_local_position`` (x, y, z, vz, xy_valid, z_valid), ``vehicle_attitude``
(q), ``vehicle_global_position`` (alt, when there is no local position),
``sensor_combined`` (accelerometer_clipping, gyro_clipping: the IMU clipping time),
``vehicle_status`` (arming_state, nav_state, failsafe: events and warnings),
``vehicle_command`` (the parachute and servo commands), ``actuator_outputs`` (output[N]:
the rocket file's deployment channels crossing their threshold), and the logged strings
(PX4's console warnings).

Time: a ULog's timestamps are µs of PX4's clock. In lockstep that clock is the HIL_SENSOR
time_usec the run sent: session t = (timestamp - time_base_us) / 1e6, exact to 1 µs.
Otherwise the board's clock is its own, and it is paired with ours through the
HIL_ACTUATOR_CONTROLS time_usec in the tlog (``hil.scorecard.clock_pairing``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from hil.errors import UserError
from hil.runs.lockstep_time import lockstep_session_time
from hil.scorecard.clock_pairing import ClockPairing
from hil.scorecard.fc_track import (
    EST_POS_HORIZ_ABS,
    EST_POS_VERT_ABS,
    Alignment,
    FcTrack,
    Series,
)

ESTIMATE_TOPICS = ["vehicle_local_position", "vehicle_attitude", "vehicle_global_position"]
TOPICS = [
    *ESTIMATE_TOPICS,
    "sensor_combined",
    "vehicle_status",
    "vehicle_command",
    "actuator_outputs",
]
WARNING_SEVERITY = 4  # MAV_SEVERITY_WARNING and worse (the ULog log levels are the same)
ARMING_STATE_ARMED = 2  # PX4 vehicle_status.arming_state
# the deployment and servo commands (MAV_CMD) a rocket's flight computer sends
COMMANDS = {
    183: "MAV_CMD_DO_SET_SERVO",
    185: "MAV_CMD_DO_FLIGHTTERMINATION",
    187: "MAV_CMD_DO_SET_ACTUATOR",
    208: "MAV_CMD_DO_PARACHUTE",
}
PARACHUTE_RELEASE = 2
NAV_STATES = {
    0: "MANUAL",
    1: "ALTCTL",
    2: "POSCTL",
    3: "AUTO_MISSION",
    4: "AUTO_LOITER",
    5: "AUTO_RTL",
    10: "ACRO",
    12: "DESCEND",
    13: "TERMINATION",
    14: "OFFBOARD",
    15: "STAB",
    17: "AUTO_TAKEOFF",
    18: "AUTO_LAND",
    19: "AUTO_FOLLOW_TARGET",
    20: "AUTO_PRECLAND",
    21: "ORBIT",
}
PWM_LIKE = 100.0  # an output channel above this is in µs of PWM: (v - 1500) / 500
CLIP_GAP_FACTOR = 5.0  # a clipped sample counts until the next, at most 5 median periods


def _topic(ulog, name: str) -> dict | None:
    """The first instance (multi_id 0 first) of a topic's data, or None."""
    found = sorted((d for d in ulog.data_list if d.name == name), key=lambda d: d.multi_id)
    return found[0].data if found else None


def _open(path: Path):
    from hil.scorecard.ulog_bounds import open_ulog

    return open_ulog(path, TOPICS)


def read_ulog_track(
    path: Path,
    time_base_us: int | None,
    lockstep: bool,
    *,
    pairing: Callable[[], ClockPairing] | None = None,
    mono_s: np.ndarray | None = None,
    t_s: np.ndarray | None = None,
    deploy: Sequence = (),
) -> FcTrack:
    """The FC's estimate and decisions from a ULog, on the run's session clock.

    In lockstep the time base is ``time_base_us``; otherwise ``pairing()`` pairs the FC's
    clock with ours and ``mono_s``/``t_s`` (the state log) map ours to session time.
    ``deploy``: the rocket file's flight-computer events (``FcEventMap``), to name the
    deployment commands and channels.
    """
    if lockstep and time_base_us is not None:
        base = int(time_base_us)

        def t_of_us(us: np.ndarray) -> np.ndarray:
            return lockstep_session_time(np.asarray(us).astype(np.int64), base, False)

        align = Alignment(
            "lockstep_ulog_timestamp",
            1e-6,
            "ULog timestamps are PX4's clock, in lockstep the HIL_SENSOR time_usec the run "
            f"sent: session t = (timestamp - time_base_us {time_base_us}) / 1e6",
        )
        ulog = _open(path)
    else:
        if pairing is None or mono_s is None or t_s is None or len(mono_s) < 2:
            raise UserError(
                f"--ulog {path}: the run was not in lockstep and there is nothing to pair "
                "the flight computer's clock with (the tlog's HIL_ACTUATOR_CONTROLS and the "
                "state log's mono_s)"
            )
        ulog = _open(path)
        try:
            pair = pairing()
        except UserError as exc:
            raise UserError(f"--ulog {path}: {exc}") from None
        mono, ts = np.asarray(mono_s, float), np.asarray(t_s, float)

        def t_of_us(us: np.ndarray) -> np.ndarray:
            return pair.session_time(us, mono, ts)

        align = Alignment(
            "ulog_paired_by_hil_actuator_controls",
            pair.uncertainty_s,
            pair.detail(),
            pair.figures(),
        )

    def t_of(d: dict) -> np.ndarray:
        return t_of_us(d["timestamp"])

    empty1 = Series(np.zeros(0), np.zeros(0))
    lpos, att, gpos = (_topic(ulog, n) for n in ESTIMATE_TOPICS)
    alt = vz = ne = status = empty1
    alt_src = "none"
    if lpos is not None:
        t = t_of(lpos)
        alt, alt_src = Series(t, -lpos["z"].astype(float)), "vehicle_local_position.z"
        if "vz" in lpos:
            vz = Series(t, -lpos["vz"].astype(float))
        if "x" in lpos and "y" in lpos:
            ne = Series(t, np.stack([lpos["x"], lpos["y"]], axis=1).astype(float))
        if "xy_valid" in lpos and "z_valid" in lpos:
            flags = np.where(lpos["xy_valid"] != 0, EST_POS_HORIZ_ABS, 0) | np.where(
                lpos["z_valid"] != 0, EST_POS_VERT_ABS, 0
            )
            status = Series(t, flags.astype(float))
    elif gpos is not None:
        g = gpos["alt"].astype(float)
        alt, alt_src = Series(t_of(gpos), g - g[0]), "vehicle_global_position.alt (from its first)"
    q = empty1
    if att is not None:
        q = Series(t_of(att), np.stack([att[f"q[{i}]"] for i in range(4)], axis=1).astype(float))
    if ne.v.ndim == 1:
        ne = Series(np.zeros(0), np.zeros((0, 2)))
    if q.v.ndim == 1:
        q = Series(np.zeros(0), np.zeros((0, 4)))
    sensors = _topic(ulog, "sensor_combined")
    vstatus = _topic(ulog, "vehicle_status")
    commands = _topic(ulog, "vehicle_command")
    outputs = _topic(ulog, "actuator_outputs")
    events: list[dict] = []
    warnings: list[dict] = []
    if vstatus is not None:
        _status_events(vstatus, t_of(vstatus), events, warnings)
    if commands is not None:
        events += _command_events(commands, t_of(commands), deploy)
    if outputs is not None:
        events += _output_events(outputs, t_of(outputs), deploy)
    for lm in getattr(ulog, "logged_messages", []):
        level = lm.log_level - 48 if lm.log_level >= 48 else lm.log_level
        if level <= WARNING_SEVERITY:
            warnings.append(
                {
                    "t_s": float(t_of_us(np.array([lm.timestamp]))[0]),
                    "severity": int(level),
                    "text": str(lm.message),
                    "source": "ulog logged message",
                }
            )
    counts = {
        n: (0 if d is None else len(d["timestamp"]))
        for n, d in zip(TOPICS, (lpos, att, gpos, sensors, vstatus, commands, outputs), strict=True)
    }
    return FcTrack(
        source=str(path),
        alignment=align,
        altitude=alt,
        altitude_source=alt_src,
        vertical_speed=vz,
        position_ne=ne,
        attitude=q,
        status=status,
        counts=counts,
        clipping=None if sensors is None else _clipping(sensors, t_of(sensors)),
        log_events=sorted(events, key=lambda e: e["t_s"]),
        log_warnings=sorted(warnings, key=lambda e: e["t_s"]),
    )


def _clipping(d: dict, t: np.ndarray) -> Series:
    """1 where any accelerometer or gyro axis clipped (PX4's per-axis bit fields)."""
    clipped = np.zeros(len(t), dtype=bool)
    for key in ("accelerometer_clipping", "gyro_clipping"):
        if key in d:
            clipped |= np.asarray(d[key]).astype(np.int64) != 0
    return Series(t, clipped.astype(float))


def clipping_time(clip: Series, t0: float, t1: float, phase_of=None) -> tuple[float, dict]:
    """Seconds in [t0, t1] the IMU clipped: each clipped sample counts until the next one
    (a gap longer than ``CLIP_GAP_FACTOR`` median periods counts as that much only), and
    the same split by ``phase_of(t) -> names`` when given."""
    t, v = clip.t, clip.v
    if len(t) == 0:
        return 0.0, {}
    dt = np.diff(t)
    med = float(np.median(dt)) if len(dt) else 0.0
    dt = np.append(dt, med)
    dt = np.minimum(dt, CLIP_GAP_FACTOR * med) if med > 0 else dt
    a = np.clip(t, t0, t1)
    b = np.clip(t + dt, t0, t1)
    span = np.where(v != 0, b - a, 0.0)
    by: dict[str, float] = {}
    if phase_of is not None and span.any():
        for name, s in zip(phase_of(t[span > 0]), span[span > 0], strict=True):
            by[name] = by.get(name, 0.0) + float(s)
    return float(np.sum(span)), by


def _status_events(d: dict, t: np.ndarray, events: list, warnings: list) -> None:
    """Arming, navigation-state and failsafe changes from vehicle_status."""
    arming = d.get("arming_state")
    nav = d.get("nav_state")
    fs = d.get("failsafe")
    for i in range(1, len(t)):
        ti = float(t[i])
        if arming is not None and arming[i] != arming[i - 1]:
            armed = int(arming[i]) == ARMING_STATE_ARMED
            events.append(
                {
                    "what": "armed" if armed else "disarmed",
                    "t_s": ti,
                    "source": "ulog vehicle_status.arming_state",
                    "detail": f"arming_state {int(arming[i - 1])} -> {int(arming[i])}",
                }
            )
        if nav is not None and nav[i] != nav[i - 1]:
            name = NAV_STATES.get(int(nav[i]), str(int(nav[i])))
            events.append(
                {
                    "what": f"nav_state {name}",
                    "t_s": ti,
                    "source": "ulog vehicle_status.nav_state",
                    "detail": f"nav_state {int(nav[i - 1])} -> {int(nav[i])}",
                }
            )
        if fs is not None and bool(fs[i]) != bool(fs[i - 1]):
            on = bool(fs[i])
            nav_name = "" if nav is None else NAV_STATES.get(int(nav[i]), str(int(nav[i])))
            events.append(
                {
                    "what": "failsafe on" if on else "failsafe off",
                    "t_s": ti,
                    "source": "ulog vehicle_status.failsafe",
                    "detail": f"nav_state {nav_name}" if nav_name else "",
                }
            )
            if on:
                warnings.append(
                    {
                        "t_s": ti,
                        "severity": WARNING_SEVERITY,
                        "text": f"failsafe (vehicle_status; nav_state {nav_name or '?'})",
                        "source": "ulog vehicle_status.failsafe",
                    }
                )


def _command_events(d: dict, t: np.ndarray, deploy: Sequence) -> list[dict]:
    """Each parachute, servo, actuator or termination command the FC issued, named by the
    rocket file's event it fires when one does."""
    out = []
    cmd = np.asarray(d["command"]).astype(np.int64)
    p = [np.asarray(d.get(f"param{i}", np.full(len(t), np.nan)), dtype=float) for i in (1, 2)]
    for i in np.flatnonzero(np.isin(cmd, list(COMMANDS))):
        c, p1, p2 = int(cmd[i]), float(p[0][i]), float(p[1][i])
        servo = f"servo:{int(p1)}" if math.isfinite(p1) and abs(p1) < 1e6 else None
        what = f"{COMMANDS[c]} ({p1:g}, {p2:g})"
        for ev in deploy:
            if (c == 208 and ev.command == "parachute" and p1 == PARACHUTE_RELEASE) or (
                c == 183 and servo is not None and ev.command == servo and p2 >= ev.pwm_threshold
            ):
                what = ev.name
                break
        out.append(
            {
                "what": what,
                "t_s": float(t[i]),
                "source": "ulog vehicle_command",
                "detail": f"{COMMANDS[c]} param1 {p1:g} param2 {p2:g}",
            }
        )
    return out


def _output_events(d: dict, t: np.ndarray, deploy: Sequence) -> list[dict]:
    """The first time each deployment channel of the rocket file crosses its threshold
    in actuator_outputs (µs of PWM normalised as (v - 1500) / 500)."""
    out = []
    for ev in deploy:
        key = f"output[{ev.channel}]"
        if ev.channel < 0 or key not in d:
            continue
        v = np.asarray(d[key], dtype=float)
        finite = v[np.isfinite(v)]
        pwm = len(finite) > 0 and float(np.max(np.abs(finite))) > PWM_LIKE
        x = (v - 1500.0) / 500.0 if pwm else v
        hit = np.flatnonzero(np.isfinite(x) & (x >= ev.threshold))
        if len(hit):
            i = int(hit[0])
            out.append(
                {
                    "what": ev.name,
                    "t_s": float(t[i]),
                    "source": f"ulog actuator_outputs {key}",
                    "detail": f"{v[i]:g}{' us' if pwm else ''} >= threshold {ev.threshold:g}",
                }
            )
    return out

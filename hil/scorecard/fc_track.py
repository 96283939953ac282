"""The flight computer's estimate as time series on the run's session clock.

Read from the run's ``telemetry.tlog``: ATTITUDE_QUATERNION, LOCAL_POSITION_NED,
ALTITUDE, GLOBAL_POSITION_INT and ESTIMATOR_STATUS the flight computer sent.

Time alignment. In lockstep (``--clock lockstep`` or ``fast``) the flight computer's
clock is the HIL_SENSOR time_usec the run sent, and session time is
``(time_usec - time_base_us) / 1e6`` exactly (``time_base_us`` is the run's first
time_usec, in events.jsonl); the only uncertainty is the message's resolution (1 ms for
time_boot_ms, 1 µs for time_usec) and the one sensor period between the sample the
estimate used and the answer. Otherwise the flight computer's own stamps are put on our
clock by pairing its clock with ours through the HIL_ACTUATOR_CONTROLS time_usec in the
tlog (``hil.scorecard.clock_pairing``; PX4 stamps its telemetry and its answers with one
clock), when that pairing holds for the telemetry: 99 % of the messages must arrive after
the time they are stamped with, to within the pairing's uncertainty, and within 1 s (a
flight computer whose telemetry runs on another clock fails that). Failing that, the
tlog's receive stamp (the machine's monotonic clock) is mapped to session time through the
state log's ``mono_s`` column; the uncertainty is then the link's latency, bounded by the
median round trip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.errors import UserError
from hil.runs.lockstep_time import lockstep_session_time

TELEMETRY_TYPES = [
    "ATTITUDE_QUATERNION",
    "LOCAL_POSITION_NED",
    "ALTITUDE",
    "GLOBAL_POSITION_INT",
    "ESTIMATOR_STATUS",
]
# ESTIMATOR_STATUS flags that say the position is usable
EST_POS_HORIZ_ABS = 16
EST_POS_VERT_ABS = 32


@dataclass
class Series:
    """One estimated quantity: session times (s) and values (rows for vectors)."""

    t: np.ndarray
    v: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


def _series(rows: list[tuple[float, ...]], width: int) -> Series:
    if not rows:
        return Series(np.zeros(0), np.zeros((0, width)) if width > 1 else np.zeros(0))
    a = np.asarray(rows, dtype=float)
    order = np.argsort(a[:, 0], kind="stable")
    a = a[order]
    return Series(a[:, 0], a[:, 1:] if width > 1 else a[:, 1])


@dataclass
class Alignment:
    """How FC time was put on the session clock, and how well."""

    method: str  # "lockstep_time_usec" or "tlog_receive_time" (see the README for all)
    uncertainty_s: float
    detail: str
    extra: dict = field(default_factory=dict)  # the method's own figures

    def as_dict(self) -> dict:
        """The alignment for the JSON: method, offset, uncertainty, detail."""
        return {
            "method": self.method,
            "uncertainty_s": self.uncertainty_s,
            "detail": self.detail,
            **self.extra,
        }


@dataclass
class FcTrack:
    """The flight computer's estimate, each quantity on the session clock."""

    source: str
    alignment: Alignment
    altitude: Series  # m above its origin (up)
    altitude_source: str
    vertical_speed: Series  # m/s, up positive
    position_ne: Series  # m north, east of its origin
    attitude: Series  # quaternion w, x, y, z (body FRD to NED)
    status: Series  # ESTIMATOR_STATUS flags
    counts: dict = field(default_factory=dict)
    clipping: Series | None = None  # 1 while the IMU clipped (None: the source cannot say)
    # what the FC's own log says it did and warned of, each {"t_s", ...} on the session clock
    log_events: list[dict] = field(default_factory=list)
    log_warnings: list[dict] = field(default_factory=list)

    def empty(self) -> bool:
        """Whether the track holds no estimate at all."""
        return not (len(self.altitude) or len(self.attitude) or len(self.position_ne))


def read_tlog_track(
    tlog: Path,
    time_base_us: int | None,
    lockstep: bool,
    mono_s: np.ndarray,
    t_s: np.ndarray,
    round_trip: dict | None = None,
) -> FcTrack:
    """The FC's estimate from a run's tlog (see the module docstring for the time base);
    ``round_trip``: the run summary's ``round_trip_ms`` (its percentiles, ms)."""
    import tempfile

    from pymavlink import mavutil

    source = tlog
    picked = None
    if lockstep and time_base_us is not None:
        # the answers' times are not needed: decode the estimate (and the first
        # HIL_SENSOR of each sender, for whose the run's own messages are) only
        from hil.scorecard.tlog_filter import pick

        ids = {getattr(mavutil.mavlink, f"MAVLINK_MSG_ID_{k}") for k in TELEMETRY_TYPES}
        try:
            kept = pick(tlog, ids, {mavutil.mavlink.MAVLINK_MSG_ID_HIL_SENSOR})
        except OSError as exc:
            raise UserError(f"{tlog}: unreadable: {exc.strerror}") from None
        if kept is not None:
            picked = tempfile.NamedTemporaryFile(prefix="rocket-hil-tlog-", suffix=".tlog")
            picked.write(kept)
            picked.flush()
            source = Path(picked.name)
    try:
        mlog = mavutil.mavlink_connection(str(source), robust_parsing=True)
    except OSError as exc:
        raise UserError(f"{tlog}: unreadable: {exc.strerror}") from None
    sim_sys: set[tuple[int, int]] = set()
    raw: dict[str, list] = {k: [] for k in TELEMETRY_TYPES}
    fc_times: list[tuple[float, int]] = []  # (receive stamp s, FC time_usec)
    try:
        while True:
            m = mlog.recv_match(type=[*TELEMETRY_TYPES, "HIL_SENSOR", "HIL_ACTUATOR_CONTROLS"])
            if m is None:
                break
            mtype = m.get_type()
            if mtype == "HIL_SENSOR":
                sim_sys.add((m.get_srcSystem(), m.get_srcComponent()))
                continue
            if mtype == "HIL_ACTUATOR_CONTROLS":
                fc_times.append((m._timestamp, m.time_usec))
                continue
            raw[mtype].append(m)
    finally:
        mlog.close()
        if picked is not None:
            picked.close()
    counts = {k: len(v) for k, v in raw.items()}
    for k in raw:  # what the run itself sent is not the FC's estimate
        raw[k] = [m for m in raw[k] if (m.get_srcSystem(), m.get_srcComponent()) not in sim_sys]

    if lockstep and time_base_us is not None:
        align = Alignment(
            "lockstep_time_usec",
            1e-3,
            "FC time is the HIL_SENSOR time_usec the run sent: session t = (time_usec - "
            f"time_base_us {time_base_us}) / 1e6; resolution 1 ms (time_boot_ms)",
        )

        def t_ms(m, ms: int) -> float:
            return lockstep_session_time(ms, time_base_us, True)

        def t_us(m, us: int) -> float:
            return lockstep_session_time(us, time_base_us, False)
    elif (paired := _paired(raw, fc_times, round_trip, mono_s, t_s)) is not None:
        align, t_ms, t_us = paired
    else:
        if len(mono_s) < 2:
            raise UserError(f"{tlog.parent}: the state log has no mono_s to align the tlog")
        p50 = (round_trip or {}).get("p50")
        rt = float(p50) if isinstance(p50, (int, float)) else float("nan")
        align = Alignment(
            "tlog_receive_time",
            rt / 1000.0 if math.isfinite(rt) else float("nan"),
            "no lockstep: each message's tlog receive stamp (monotonic clock) mapped to "
            "session time through the state log's mono_s; it lags the FC's estimate by the "
            "link latency (bounded by the median round trip)",
        )

        def t_ms(m, ms: int) -> float:
            return float(np.interp(m._timestamp, mono_s, t_s))

        t_us = t_ms  # type: ignore[assignment]

    att = [(t_ms(m, m.time_boot_ms), m.q1, m.q2, m.q3, m.q4) for m in raw["ATTITUDE_QUATERNION"]]
    lpos = raw["LOCAL_POSITION_NED"]
    if lpos:
        alt = [(t_ms(m, m.time_boot_ms), -m.z) for m in lpos]
        alt_src = "LOCAL_POSITION_NED.z"
    elif raw["ALTITUDE"]:
        alt = [(t_us(m, m.time_usec), m.altitude_local) for m in raw["ALTITUDE"]]
        alt_src = "ALTITUDE.altitude_local"
    else:
        alt = [(t_ms(m, m.time_boot_ms), m.relative_alt * 1e-3) for m in raw["GLOBAL_POSITION_INT"]]
        alt_src = "GLOBAL_POSITION_INT.relative_alt"
    if lpos:
        vz = [(t_ms(m, m.time_boot_ms), -m.vz) for m in lpos]
    else:
        vz = [(t_ms(m, m.time_boot_ms), -m.vz * 0.01) for m in raw["GLOBAL_POSITION_INT"]]
    ne = [(t_ms(m, m.time_boot_ms), m.x, m.y) for m in lpos]
    st = [(t_us(m, m.time_usec), float(m.flags)) for m in raw["ESTIMATOR_STATUS"]]
    finite = [r for r in alt if all(math.isfinite(x) for x in r)]
    return FcTrack(
        source=str(tlog),
        alignment=align,
        altitude=_series(finite, 1),
        altitude_source=alt_src,
        vertical_speed=_series([r for r in vz if math.isfinite(r[1])], 1),
        position_ne=_series([r for r in ne if math.isfinite(r[1] + r[2])], 2),
        attitude=_series([r for r in att if all(math.isfinite(x) for x in r)], 4),
        status=_series(st, 1),
        counts=counts,
    )


PAIRING_SLACK_S = 2e-3  # time_boot_ms resolution (1 ms) and a margin
PAIRED_LAG_MAX_S = 1.0  # a paired message arriving later than this: not the same clock
PAIRED_SHARE = 0.99  # the share of messages that must hold for the pairing to be used


def _paired(raw: dict, fc_times: list, round_trip: dict | None, mono_s, t_s):
    """(Alignment, t_ms, t_us) from the FC's stamps paired with our clock, or None when
    there is nothing to pair or the telemetry is not on the clock of its answers."""
    from hil.scorecard.clock_pairing import MIN_ANSWERS, pair_from_answers, round_trip_bound

    if len(fc_times) < MIN_ANSWERS or len(mono_s) < 2:
        return None
    rx = np.array([r for r, _ in fc_times], dtype=float)
    fc = np.array([u for _, u in fc_times], dtype=float)
    bound, source = round_trip_bound(round_trip)
    pair = pair_from_answers(rx, fc, bound, source)
    stamps = [
        (m._timestamp, m.time_boot_ms * 1000.0)
        for k in TELEMETRY_TYPES
        if k != "ALTITUDE" and k != "ESTIMATOR_STATUS"
        for m in raw[k]
    ]
    stamps += [(m._timestamp, float(m.time_usec)) for k in ("ALTITUDE", "ESTIMATOR_STATUS")
               for m in raw[k]]  # fmt: skip
    if not stamps:
        return None
    a = np.array(stamps)
    lag = a[:, 0] - pair.mono_of(a[:, 1])
    slack = (pair.uncertainty_s if math.isfinite(pair.uncertainty_s) else 0.0) + PAIRING_SLACK_S
    held = (lag >= -slack) & (lag <= PAIRED_LAG_MAX_S)
    if np.mean(held) < PAIRED_SHARE:  # (a stray bad stamp does not undo the pairing)
        return None
    mono, ts = np.asarray(mono_s, float), np.asarray(t_s, float)

    def on_session(us: float) -> float:
        return float(pair.session_time(np.array([us]), mono, ts)[0])

    def t_ms(m, ms: int) -> float:
        return on_session(ms * 1000.0)

    def t_us(m, us: int) -> float:
        return on_session(float(us))

    align = Alignment(
        "tlog_fc_time_paired",
        pair.uncertainty_s + 1e-3,
        pair.detail() + "; every message's own FC time stamp mapped so (1 ms resolution "
        f"for time_boot_ms); its arrival {float(np.median(lag)) * 1e3:.3f} ms later (median)",
        {**pair.figures(), "median_arrival_lag_s": float(np.median(lag))},
    )
    return align, t_ms, t_us

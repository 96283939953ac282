"""The scorecard: the flight computer's estimate against the truth, overall and per phase.

Errors are estimate minus truth; ``max`` is the largest magnitude, ``rms`` the root mean
square, ``mean`` the signed mean (a bias), each over the estimate's samples (the truth
interpolated to their times). Altitudes and positions are from each side's own origin:
the flight computer's local origin, the state log's first row (the rocket on the pad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.errors import UserError
from hil.runs.plain_file import regular_file
from hil.runs.tlog_check import check_tlog
from hil.scorecard.fc_track import EST_POS_HORIZ_ABS, EST_POS_VERT_ABS, FcTrack, read_tlog_track
from hil.scorecard.truth import LANDED, PHASES, Truth, truth_from_state
from hil.scorecard.ulog_track import clipping_time

WARNING_SEVERITY = 4  # MAV_SEVERITY_WARNING and worse
NO_TELEMETRY = (
    "no flight-computer telemetry in {where} (ATTITUDE_QUATERNION, LOCAL_POSITION_NED, "
    "ALTITUDE, GLOBAL_POSITION_INT): the run's telemetry.tlog records what the flight "
    "computer sends on the simulator link. A HITL board over USB sends it by itself; the "
    "loopback FC sends it with `rocket-hil mock-fc --telemetry-hz 20`; PX4 SITL sends it on "
    "its ground-station port: record it with `run --fc-telemetry udpout:127.0.0.1:18570`; "
    "or score the flight computer's own log with --ulog FILE.ulg"
)


@dataclass
class Scorecard:
    """The scorecard's numbers (``report`` is the JSON) and the series behind them."""

    report: dict
    truth: Truth
    track: FcTrack


def error_stats(err: np.ndarray, t: np.ndarray, phase: np.ndarray) -> dict:
    """{max, rms, mean, n, t_max_s, by_phase: {phase: {max, rms, mean, n}}} of ``err``."""

    def one(e: np.ndarray) -> dict:
        if len(e) == 0:
            return {"max": None, "rms": None, "mean": None, "n": 0}
        return {
            "max": float(np.max(np.abs(e))),
            "rms": float(np.sqrt(np.mean(e * e))),
            "mean": float(np.mean(e)),
            "n": int(len(e)),
        }

    out = one(err)
    out["t_max_s"] = float(t[np.argmax(np.abs(err))]) if len(err) else None
    out["by_phase"] = {name: one(err[phase == i]) for i, name in enumerate(PHASES)}
    return out


def quat_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation angle (deg) between unit quaternions, row by row: 2 acos |a.b|."""
    dot = np.abs(np.sum(a * b, axis=1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def body_x_ned(q: np.ndarray) -> np.ndarray:
    """The body x axis (the rocket's nose) in NED: the rotation's first column."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack(
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)], axis=1
    )


def invalid_time(track: FcTrack, t0: float, t1: float) -> tuple[float | None, list]:
    """Seconds in [t0, t1] the last ESTIMATOR_STATUS said the position (vertical or
    horizontal absolute) was invalid, and those intervals; None without any status."""
    st = track.status
    if len(st) == 0:
        return None, []
    need = EST_POS_VERT_ABS | EST_POS_HORIZ_ABS
    edges = np.append(st.t, max(t1, st.t[-1]))
    total, spans = 0.0, []
    for i, flags in enumerate(st.v):
        if (int(flags) & need) == need:
            continue
        a, b = max(edges[i], t0), min(edges[i + 1], t1)
        if b > a:
            total += b - a
            if spans and abs(spans[-1][1] - a) < 1e-9:
                spans[-1][1] = float(b)
            else:
                spans.append([float(a), float(b)])
    return total, spans


def score_run(run_dir: str | Path, ulog: str | Path | None = None) -> Scorecard:
    """Score a run folder (its tlog, or ``ulog``) against its state log."""
    from hil.runs import read_state
    from hil.runs.run_folder import load_run

    d = Path(run_dir)
    rec = load_run(d)
    columns, data = read_state(d)
    truth = truth_from_state(columns, data, rec.events)
    base = next((e.get("time_base_us") for e in rec.events if e.get("event") == "time_base"), None)
    clock = (rec.summary or {}).get("clock") or next(
        (e.get("clock") for e in rec.events if e.get("event") == "start"), None
    )
    lockstep = clock in ("lockstep", "fast")
    tlog = d / "telemetry.tlog"
    if regular_file(tlog) is not None:  # its size against what the run logged, then its records
        link = (rec.summary or {}).get("link")
        frames = link.get("tlog_frames") if isinstance(link, dict) else None
        ok = isinstance(frames, int) and not isinstance(frames, bool) and frames >= 0
        check_tlog(tlog, frames if ok else None)
    if ulog is not None:
        from hil.scorecard.clock_pairing import pair_from_tlog
        from hil.scorecard.ulog_track import read_ulog_track

        rt = (rec.summary or {}).get("round_trip_ms")
        track = read_ulog_track(
            Path(ulog),
            base,
            lockstep,
            pairing=lambda: pair_from_tlog(tlog, rt),
            mono_s=data[:, columns.index("mono_s")],
            t_s=truth.t,
            deploy=_deployment_events(rec),
        )
        where = str(ulog)
    else:
        if not tlog.is_file():
            raise UserError(f"{d}: no telemetry.tlog; " + NO_TELEMETRY.format(where="this run"))
        rtt = (rec.summary or {}).get("round_trip_ms") or {}
        mono = data[:, columns.index("mono_s")]
        track = read_tlog_track(tlog, base, lockstep, mono, truth.t, round_trip=rtt)
        where = str(tlog)
    if track.empty():
        raise UserError(NO_TELEMETRY.format(where=where))
    report = _report(d, truth, track, rec.events)
    return Scorecard(report, truth, track)


def _deployment_events(rec) -> tuple:
    """The rocket file's flight-computer events (channels, commands), from the run's
    snapshot; none if it cannot be read (the ULog's commands are then named by MAV_CMD)."""
    from hil.runs.run_rocket import recorded_rocket

    try:
        return tuple(recorded_rocket(rec).hil.events)
    except UserError:
        return ()


def _report(d: Path, truth: Truth, track: FcTrack, events: list[dict]) -> dict:
    t_end = float(truth.t[-1])
    out: dict = {
        "run_dir": str(d),
        "source": track.source,
        "time_alignment": track.alignment.as_dict(),
        "altitude_source": track.altitude_source,
        "samples": {
            "altitude": len(track.altitude),
            "vertical_speed": len(track.vertical_speed),
            "position": len(track.position_ne),
            "attitude": len(track.attitude),
            "estimator_status": len(track.status),
        },
        "phases_s": _phase_times(truth),
    }

    def within(s):
        keep = (s.t >= truth.t[0]) & (s.t <= t_end)
        return s.t[keep], s.v[keep]

    t, v = within(track.altitude)
    tr = truth.at(t)
    out["fc_altitude_error_m"] = error_stats(v - tr["alt"], t, tr["phase"])
    t, v = within(track.vertical_speed)
    tr = truth.at(t)
    out["fc_vertical_speed_error_mps"] = error_stats(v - tr["vz_up"], t, tr["phase"])
    t, v = within(track.position_ne)
    tr = truth.at(t)
    if len(t):
        horiz = np.hypot(v[:, 0] - tr["n"], v[:, 1] - tr["e"])
    else:
        horiz = np.zeros(0)
    out["fc_position_error_m"] = error_stats(horiz, t, tr["phase"])
    t, v = within(track.attitude)
    tr = truth.at(t)
    if len(t):
        qe = v / np.linalg.norm(v, axis=1, keepdims=True)
        ang = quat_angle_deg(qe, tr["q"])
        dot = np.sum(body_x_ned(qe) * body_x_ned(tr["q"]), axis=1)
        tilt = np.degrees(np.arccos(np.clip(dot, -1.0, 1.0)))
    else:
        ang = tilt = np.zeros(0)
    out["fc_attitude_error_deg"] = error_stats(ang, t, tr["phase"])
    out["fc_nose_direction_error_deg"] = error_stats(tilt, t, tr["phase"])
    t0 = truth.t_launch_s
    out["t_launch_s"] = t0  # session time of the launch: flight time = t_s - t_launch_s
    landed = truth.t[truth.phase == LANDED]
    t1 = float(landed[0]) if len(landed) else t_end
    if t0 is None:
        out["fc_estimator_invalid_s"], spans = None, []
    else:
        out["fc_estimator_invalid_s"], spans = invalid_time(track, t0, t1)
    out["fc_estimator_invalid_intervals_s"] = spans
    if track.clipping is None:
        out["fc_clipping_s"], out["fc_clipping_by_phase_s"] = None, None
    else:
        out["fc_clipping_s"], out["fc_clipping_by_phase_s"] = clipping_time(
            track.clipping,
            float(truth.t[0]),
            t_end,
            lambda t: [PHASES[int(i)] for i in truth.at(t)["phase"]],
        )
    out.update(_apogee(truth, events))
    in_run = [e for e in track.log_events if truth.t[0] <= e["t_s"] <= t_end]
    out["fc_events"] = sorted(
        _fc_events(truth, events) + _with_truth(truth, in_run), key=lambda e: e["t_s"]
    )
    warnings = [
        {
            "t_s": e.get("t_s"),
            "severity": e.get("severity"),
            "text": e.get("text"),
            "source": "STATUSTEXT",
        }
        for e in events
        if e.get("event") == "statustext"
        and isinstance(e.get("severity"), int)
        and e["severity"] <= WARNING_SEVERITY
    ]
    warnings += [w for w in track.log_warnings if truth.t[0] <= w["t_s"] <= t_end]
    out["fc_warnings"] = sorted(warnings, key=lambda w: w["t_s"])
    return out


def _apogee(truth: Truth, events: list[dict]) -> dict:
    """When the flight computer said it detected apogee (its first STATUSTEXT naming
    apogee: the loopback FC's "apogee detected"), against the true apogee."""
    said = next(
        (
            e
            for e in events
            if e.get("event") == "statustext"
            and isinstance(e.get("t_s"), (int, float))
            and "apogee" in str(e.get("text", "")).lower()
        ),
        None,
    )
    t = None if said is None else float(said["t_s"])
    true_t = truth.t_apogee_s
    return {
        "fc_apogee_detected_s": t,
        "fc_apogee_detect_delay_s": None if t is None or true_t is None else t - true_t,
        "true_apogee_s": true_t,
        "fc_apogee_detect_source": None if said is None else f"STATUSTEXT {said.get('text')!r}",
    }


def _phase_times(truth: Truth) -> dict:
    """[start, end] session time of each phase present."""
    out = {}
    for i, name in enumerate(PHASES):
        t = truth.t[truth.phase == i]
        out[name] = [float(t[0]), float(t[-1])] if len(t) else None
    return out


def _fc_events(truth: Truth, events: list[dict]) -> list[dict]:
    """Each decision of the flight computer the run saw on its link (fc_event records)."""
    seen = [
        {
            "what": e.get("what"),
            "t_s": float(e["t_s"]),
            "source": "run",
            "detail": e.get("how", ""),
        }
        for e in events
        if e.get("event") == "fc_event" and isinstance(e.get("t_s"), (int, float))
    ]
    return _with_truth(truth, seen)


def _with_truth(truth: Truth, found: list[dict]) -> list[dict]:
    """Each event ({what, t_s, source, detail}) with the truth at that moment."""
    out = []
    for e in found:
        t = np.array([float(e["t_s"])])
        tr = truth.at(t)
        out.append(
            {
                "what": e.get("what"),
                "t_s": float(t[0]),
                "t_flight_s": None if truth.t_launch_s is None else float(t[0]) - truth.t_launch_s,
                "true_altitude_m": float(tr["alt"][0]),
                "true_vertical_speed_mps": float(tr["vz_up"][0]),
                "true_phase": PHASES[int(tr["phase"][0])],
                "source": e.get("source"),
                "detail": e.get("detail", ""),
            }
        )
    return out


def _fmt(x, unit: str) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g} {unit}"


def _when(t: float, t_launch: float | None) -> str:
    """An event time as flight time, with the session time the logs carry beside it."""
    if t_launch is None:
        return f"{t:.3f} s session time"
    return f"{t - t_launch:.3f} s flight time ({t:.3f} s session time)"


def text_report(r: dict) -> str:
    """The scorecard for a terminal (event times in flight time, session time beside)."""
    t0 = r.get("t_launch_s")
    a = r["time_alignment"]
    lines = [
        f"scorecard of {r['run_dir']}",
        f"  estimate: {r['source']} (altitude from {r['altitude_source']})",
        f"  time base: {a['method']}, uncertainty {_fmt(a['uncertainty_s'], 's')}",
        "",
        f"  {'error (estimate - truth)':<28}{'max':>10}{'rms':>10}{'mean':>10}  by phase (rms)",
    ]
    rows = [
        ("altitude", "fc_altitude_error_m", "m"),
        ("vertical speed", "fc_vertical_speed_error_mps", "m/s"),
        ("horizontal position", "fc_position_error_m", "m"),
        ("attitude (angle)", "fc_attitude_error_deg", "deg"),
        ("nose direction", "fc_nose_direction_error_deg", "deg"),
    ]
    for label, key, unit in rows:
        s = r[key]
        phases = " ".join(
            f"{p}={s['by_phase'][p]['rms']:.3g}" for p in PHASES if s["by_phase"][p]["n"]
        )
        lines.append(
            f"  {label + ' (' + unit + ')':<28}"
            + "".join(
                f"{'-' if s[k] is None else format(s[k], '.3g'):>10}"
                for k in ("max", "rms", "mean")
            )
            + f"  {phases or '(no samples)'}"
        )
    inv = r["fc_estimator_invalid_s"]
    lines.append("")
    lines.append(
        "  position declared invalid in flight: "
        + ("no ESTIMATOR_STATUS" if inv is None else f"{inv:.3g} s")
    )
    if r.get("fc_clipping_s") is not None:
        by = r.get("fc_clipping_by_phase_s") or {}
        split = ", ".join(f"{p} {by[p]:.3g} s" for p in PHASES if p in by)
        split = f" ({split})" if split else ""
        lines.append(f"  IMU clipping: {r['fc_clipping_s']:.3g} s{split}")
    if r["fc_apogee_detected_s"] is not None:
        d = r["fc_apogee_detect_delay_s"]
        lines.append(
            f"  FC apogee detected at {_when(r['fc_apogee_detected_s'], t0)}"
            + ("" if d is None else f", {d:+.3f} s from the true apogee")
        )
    for e in r["fc_events"]:
        src = "" if e.get("source") in (None, "run") else f" [{e['source']}]"
        lines.append(
            f"  FC {e['what']} at {_when(e['t_s'], t0)}: true altitude "
            f"{e['true_altitude_m']:.1f} m, "
            f"vertical speed {e['true_vertical_speed_mps']:.1f} m/s ({e['true_phase']}){src}"
        )
    for w in r["fc_warnings"]:
        lines.append(f"  FC warning at {_when(w['t_s'], t0)}: {w['text']}")
    return "\n".join(lines)

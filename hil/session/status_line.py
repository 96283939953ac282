"""The live status line of a run: labelled fields, fitted to a terminal's 120 columns.

Fields, in order: flight time, real-time factor, phase, altitude, airspeed, Mach; in
degrees the angle of attack (free flight only) and the fins of each driven set (named,
as the physics flies them; a faulted servo's fin marked "!"); the rate of the flight
computer's HIL_ACTUATOR_CONTROLS per second of sim time; the flight computer's altitude
error (its telemetry's estimate minus the truth, when its telemetry comes in); real-time
overruns (only when there are some); the CAN servos' health. When it does not all fit,
the line sheds width (see ``format_status``) rather than wrap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hil.runs.lockstep_time import lockstep_session_time

WIDTH = 120


@dataclass
class StatusFields:
    """What one status line shows; angles in degrees."""

    t: float
    real_time_factor: float | None
    phase: str
    altitude_m: float
    airspeed_mps: float
    mach: float
    alpha_deg: float | None  # None outside free flight (on the rail, under a chute)
    # (set name, deflection of each fin, each fin's servo in fault)
    fins: list[tuple[str, tuple[float, ...], tuple[bool, ...]]] = field(default_factory=list)
    fc_rate: float = 0.0  # HIL_ACTUATOR_CONTROLS per second of sim time, lately
    fc_alt_error_m: float | None = None  # the FC's altitude estimate minus the truth
    overruns: int = 0
    fc_refused: int = 0  # values from the flight computer refused so far
    can: bool = False
    can_age_s: float = math.inf  # the oldest servo feedback (inf: none yet)
    can_faults: list[str] = field(default_factory=list)  # the kinds active: "stuck", ...


def format_status(f: StatusFields, width: int = WIDTH) -> str:
    """The status line, at most ``width`` characters.

    Shed in this order until it fits: fin deflections in whole degrees, "real time"
    shortened to "rt" (and the FC's altitude error in whole metres), the kinds of CAN
    fault (their count stays), the FC's altitude error, then the fin field cut.
    """
    line = ""
    for level in range(5):
        rtf = "x-.--" if f.real_time_factor is None else f"x{f.real_time_factor:.2f}"
        parts = [
            f"t {f.t:.2f}s {rtf} {'real time' if level < 2 else 'rt'} {f.phase} "
            f"alt {f.altitude_m:.0f}m V {f.airspeed_mps:.0f}m/s M{f.mach:.2f}",
            _angles(f, whole=level >= 1),
            f"FC {f.fc_rate:.0f}/s",
        ]
        if f.fc_alt_error_m is not None and level < 4:
            e = f.fc_alt_error_m
            parts[-1] += f" alt err {e:+.1f}m" if level < 2 else f" alt err {e:+.0f}m"

        if f.overruns:
            parts.append(f"overruns {f.overruns}")
        if f.fc_refused:
            parts.append(f"FC refused {f.fc_refused}")
        if f.can:
            parts.append(_can(f, names=level < 3 or len(f.can_faults) == 1))
        line = "  ".join(parts)
        if len(line) <= width:
            return line
    # still too wide (many fins): cut the fin field, keep what follows it
    cut = len(parts[1]) - (len(line) - width) - 3
    parts[1] = parts[1][: max(0, cut)] + "..."
    line = "  ".join(parts)
    return line if len(line) <= width else line[: width - 3] + "..."


STALE_S = 1.0  # an estimate older than this is not compared with the truth now


def fc_altitude_error(
    est,
    *,
    lockstep: bool,
    time_base_us: int,
    t_now: float,
    age_s: float,
    alt_now: float,
    vz_up_now: float,
) -> float | None:
    """The FC's altitude estimate ``est`` (``links.mavlink.fc_estimate.AltitudeEstimate``)
    minus the truth at the estimate's time, or None when it is stale.

    The estimate's time: in lockstep its own stamp on the run's clock (time_usec less
    ``time_base_us``); in real time ``age_s`` before now (its arrival). The truth then is
    the truth now less the vertical speed times that lag (first order: the lag is at most
    ``STALE_S``, a few ms in practice).
    """
    if est is None:
        return None
    if lockstep:
        stamp = est.fc_time_us // 1000 if est.ms_clock else est.fc_time_us
        lag = t_now - lockstep_session_time(stamp, time_base_us, est.ms_clock)
    else:
        lag = age_s
    if not -0.01 <= lag <= STALE_S:
        return None
    return est.altitude_m - (alt_now - vz_up_now * lag)


def _angles(f: StatusFields, whole: bool) -> str:
    """Angle of attack and each movable fin set by name, in degrees."""
    fmt = "{:+.0f}" if whole else "{:+.1f}"
    sets = [
        f"{name} "
        + " ".join(
            fmt.format(x) + ("!" if bad else "") for x, bad in zip(defl, faulted, strict=True)
        )
        for name, defl, faulted in f.fins
    ]
    aoa = "--" if f.alpha_deg is None else f"{f.alpha_deg:+.1f}"
    return "  ".join([f"deg: aoa {aoa}", *sets])


def _can(f: StatusFields, names: bool) -> str:
    """The CAN servos: healthy, no feedback yet, or in fault (the faulted fins carry a !
    in the fin field; here the kinds of fault, or how many kinds)."""
    if math.isinf(f.can_age_s):
        return "CAN no feedback yet"
    if not f.can_faults:
        return "CAN ok"
    if names:
        return "CAN fault (!): " + ", ".join(f.can_faults)
    return f"CAN fault (!): {len(f.can_faults)} kinds"

"""Reference conditions to linearise about: a point of a flown trajectory, or user-given.

A rocket is never in trim (it accelerates or decelerates all the time), so the reference
is a frozen snapshot: state, time (for thrust and mass properties) and control positions.
The linear model describes perturbations about it; it holds while the reference changes
little over the time of interest (coast, not the first tenths of a second of boost).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dynamics import state as sv
from dynamics.flight import FREE, FlightModel
from dynamics.quaternion import from_euler

MIN_AIRSPEED = 5.0  # m/s: below this the aerodynamic derivatives (~1/V) are meaningless


class ConditionError(ValueError):
    """The requested reference condition does not exist (off the flight, bad values)."""


@dataclass(frozen=True)
class ReferenceCondition:
    """State ``s`` (13 floats, as ``FlightModel``), time ``t`` and control positions."""

    t: float
    s: tuple[float, ...]
    deflections: tuple[float, ...]
    tvc_pitch: float = 0.0
    tvc_yaw: float = 0.0


def _free_rows(rows) -> list:
    free = [r for r in rows if r.phase == FREE and r.airspeed >= MIN_AIRSPEED]
    if len(free) < 2:
        raise ConditionError("the trajectory has no free flight above 5 m/s to linearise about")
    return free


def reference_at_time(rows, t: float) -> ReferenceCondition:
    """The state of a ``fly`` trajectory at time ``t``, interpolated between samples.

    Only free flight (off the rail, before any chute) at an airspeed of at least
    ``MIN_AIRSPEED`` qualifies; anything else is a ``ConditionError`` naming the range.
    """
    free = _free_rows(rows)
    t0, t1 = free[0].t, free[-1].t
    if not (math.isfinite(t) and t0 <= t <= t1):
        raise ConditionError(
            f"t = {t:g} s is outside the free flight of this trajectory "
            f"({t0:.3f} .. {t1:.3f} s, off the rail and above {MIN_AIRSPEED:g} m/s)"
        )
    lo, hi = 0, len(free) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if free[mid].t <= t:
            lo = mid
        else:
            hi = mid
    a, b = free[lo], free[hi]
    f = 0.0 if b.t == a.t else (t - a.t) / (b.t - a.t)
    s = [x + f * (y - x) for x, y in zip(a.s, b.s, strict=True)]
    qn = math.sqrt(s[sv.Q0] ** 2 + s[sv.Q1] ** 2 + s[sv.Q2] ** 2 + s[sv.Q3] ** 2)
    s[sv.QUATERNION] = [c / qn for c in s[sv.QUATERNION]]
    return ReferenceCondition(t, tuple(s), tuple(a.deflections))


def crossing_times(rows, key: str, value: float) -> list[float]:
    """Times in free flight where sample attribute ``key`` (e.g. "mach") crosses ``value``.

    ``key`` may also be "altitude" (height of the CG above the pad).
    """
    free = _free_rows(rows)

    def get(r) -> float:
        return -r.s[sv.D] if key == "altitude" else getattr(r, key)

    out = []
    for a, b in zip(free, free[1:], strict=False):
        ya, yb = get(a), get(b)
        if (ya - value) * (yb - value) <= 0.0 and ya != yb:
            out.append(a.t + (value - ya) / (yb - ya) * (b.t - a.t))
    return out


def user_reference(
    model: FlightModel,
    mach: float,
    altitude: float,
    pitch_deg: float = 90.0,
    heading_deg: float = 0.0,
    cg_time: float | None = None,
) -> ReferenceCondition:
    """Flight at ``mach`` along the body axis, ``altitude`` m above the pad, no rates.

    Attitude: body x ``pitch_deg`` above the horizon (90 = vertical, the default) toward
    ``heading_deg``. Mass properties and thrust are the motor's at ``cg_time`` (default:
    burnout, i.e. a coasting rocket).
    """
    if not (math.isfinite(mach) and mach > 0.0):
        raise ConditionError(f"Mach {mach:g}: expected a positive Mach number")
    if not (math.isfinite(altitude) and altitude >= 0.0):
        raise ConditionError(f"altitude {altitude:g} m: expected a height above the pad >= 0")
    if not -90.0 <= pitch_deg <= 90.0:
        raise ConditionError(f"pitch {pitch_deg:g} deg: expected -90 .. 90")
    t = model.motor.burnout_time if cg_time is None else cg_time
    if not (math.isfinite(t) and t >= 0.0):
        raise ConditionError(f"CG time {t:g} s: expected a time >= 0 s")
    try:
        a_snd = model.atmosphere.at(model.site.altitude + altitude)[3]
    except ValueError as exc:
        raise ConditionError(f"altitude {altitude:g} m: {exc}") from None
    speed = mach * a_snd
    if speed < MIN_AIRSPEED:
        raise ConditionError(f"Mach {mach:g} is {speed:.2f} m/s: below {MIN_AIRSPEED:g} m/s")
    q = from_euler(0.0, math.radians(pitch_deg), math.radians(heading_deg))
    s = (0.0, 0.0, -altitude, speed, 0.0, 0.0, *q, 0.0, 0.0, 0.0)
    return ReferenceCondition(t, s, model.neutral)


def flight_condition(model: FlightModel, ref: ReferenceCondition):
    """The ``FlightCondition`` scalars at ``ref`` (one evaluation of the flight model)."""
    from dynamics.linear.statespace import FlightCondition

    _, d = model.evaluate(ref.t, list(ref.s), _inputs(ref))
    m, x_cg, ixx, iyy, izz = model.mass.state(ref.t)[:5]
    q0, q1, q2, q3 = ref.s[sv.QUATERNION]
    # body x in NED is the first column of R; its elevation is asin(-x_d)
    x_down = 2.0 * (q1 * q3 - q0 * q2)
    return FlightCondition(
        t=ref.t,
        altitude=-ref.s[sv.D],
        airspeed=d.airspeed,
        mach=d.mach,
        qbar=d.qbar,
        rho=d.rho,
        alpha=d.alpha,
        beta=d.beta,
        mass=m,
        x_cg=x_cg,
        ixx=ixx,
        iyy=iyy,
        izz=izz,
        thrust=d.thrust,
        pitch=math.asin(max(-1.0, min(1.0, -x_down))),
        gravity=d.gravity,
    )


def _inputs(ref: ReferenceCondition):
    from dynamics.flight import Inputs

    return Inputs(ref.deflections, ref.tvc_pitch, ref.tvc_yaw, phase=FREE)

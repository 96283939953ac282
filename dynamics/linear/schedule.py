"""Gain-schedule tables: derivatives, modes and transfer functions along a trajectory.

Points are taken at a fixed time step through free flight, together with the events a
schedule must not straddle (rail exit, burnout, max q, the transonic band's Mach 0.8, 1
and 1.2, apogee), or where the flight crosses given Mach numbers (on the way up and,
past the peak, on the way down). Each point
carries the numerical linear model, the aerodynamic and control derivatives, the modes
and the scheduled transfer functions; ``table_row`` flattens it to the scalar columns a
flight computer interpolates (the writers live in ``hil.reports.linear_output``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dynamics.aero.controls import ControlDerivatives, fin_set_control_derivatives
from dynamics.aero.derivatives import AeroDerivatives, aero_derivatives
from dynamics.flight import FlightModel
from dynamics.linear.inputs import ControlInputs
from dynamics.linear.jacobian import numerical_model
from dynamics.linear.modes import Mode, find_mode, modes
from dynamics.linear.statespace import LinearModel, P, Q, R, V, W
from dynamics.linear.transfer import TransferFunction, transfer_function
from dynamics.linear.trim import MIN_AIRSPEED, ConditionError, crossing_times, reference_at_time

SCHEDULE_CHANNELS = (("q", "de"), ("alpha", "de"), ("theta", "de"), ("p", "da"), ("r", "dr"))


TRANSONIC_MACH = (0.8, 1.0, 1.2)  # the band where the derivatives change fastest
EVENT_MERGE_S = 1e-6  # a grid time this close to an event is the event


@dataclass(frozen=True)
class SchedulePoint:
    """One breakpoint of the schedule (``event``: the event it is at, or "")."""

    model: LinearModel
    derivatives: AeroDerivatives
    controls: ControlDerivatives | None
    modes: tuple[Mode, ...]
    transfer: dict[str, TransferFunction]
    event: str = ""


@dataclass(frozen=True)
class Segment:
    """Rows ``first`` .. ``last`` (inclusive, time order) over which the index column
    ``index`` is monotonic (``increasing`` or not): one part of the flight that flight
    code may interpolate by that column."""

    name: str
    first: int
    last: int
    index: str
    increasing: bool


def event_times(model: FlightModel, rows) -> list[tuple[float, str]]:
    """(time, name) of the events in free flight: rail exit, burnout, max q, max Mach
    (before the end of the flight), the transonic band's Mach crossings, apogee (the end
    of the free flight)."""
    free = [r for r in rows if r.phase == "free" and r.airspeed >= MIN_AIRSPEED]
    if len(free) < 2:
        raise ConditionError("the trajectory has no free flight to schedule")
    t0, t1 = free[0].t, free[-1].t
    out = [(t0, "rail exit")]
    tb = model.motor.burnout_time
    if t0 < tb < t1:
        out.append((tb, "burnout"))
    out.append((_peak_time(free, "qbar"), "max q"))
    t_m = _peak_time(free, "mach")
    if t0 < t_m < t1:  # where a Mach-indexed table turns
        out.append((t_m, "max Mach"))
    for m in TRANSONIC_MACH:
        out += [(t, f"Mach {m:g}") for t in crossing_times(rows, "mach", m)]
    out.append((t1, "apogee"))
    return sorted(out)


def _peak_time(free, key: str) -> float:
    """The time of the largest ``key`` of the rows, refined by the parabola through the
    peak sample and its neighbours."""
    i = max(range(len(free)), key=lambda k: getattr(free[k], key))
    t_peak = free[i].t
    if 0 < i < len(free) - 1:
        (ta, qa), (tm, qm), (tc, qc) = (
            (free[j].t, getattr(free[j], key)) for j in (i - 1, i, i + 1)
        )
        den = (ta - tm) * (ta - tc) * (tm - tc)
        a = (tc * (qm - qa) + tm * (qa - qc) + ta * (qc - qm)) / den
        b = (tc * tc * (qa - qm) + tm * tm * (qc - qa) + ta * ta * (qm - qc)) / den
        if a < 0.0:
            t_peak = min(max(-b / (2.0 * a), ta), tc)
    return t_peak


def merge_events(
    times: list[float], events: list[tuple[float, str]]
) -> tuple[list[float], list[str]]:
    """(times, labels): the grid ``times`` with the event times added, in order; a grid
    time within ``EVENT_MERGE_S`` of an event becomes that event."""
    items: list[list] = [[t, ""] for t in times]
    for t, name in events:
        for it in items:
            if abs(it[0] - t) <= EVENT_MERGE_S:
                it[0] = t
                it[1] = f"{it[1]} + {name}" if it[1] else name
                break
        else:
            items.append([t, name])
    items.sort(key=lambda it: it[0])
    return [it[0] for it in items], [it[1] for it in items]


def times_every(rows, every: float) -> list[float]:
    """Times every ``every`` s through the free flight of ``rows`` (ends included)."""
    if not (math.isfinite(every) and every > 0.0):
        raise ConditionError(f"step {every:g} s: expected a positive time step")
    free = [r for r in rows if r.phase == "free" and r.airspeed >= MIN_AIRSPEED]
    if len(free) < 2:
        raise ConditionError("the trajectory has no free flight to schedule")
    t0, t1 = free[0].t, free[-1].t
    n = int(math.floor((t1 - t0) / every + 1e-9))
    return [t0 + i * every for i in range(n + 1)]


def times_at_mach(rows, machs: list[float]) -> list[float]:
    """Times where the free flight crosses each Mach number in ``machs``, in time order."""
    out = []
    for m in machs:
        if not (math.isfinite(m) and m > 0.0):
            raise ConditionError(f"Mach point {m:g}: expected a positive Mach number")
        found = crossing_times(rows, "mach", m)
        if not found:
            raise ConditionError(f"the flight never reaches Mach {m:g} in free flight")
        out += found
    return sorted(out)


def schedule_point(
    model: FlightModel, rows, t: float, controls: ControlInputs, event: str = ""
) -> SchedulePoint:
    """The schedule entry at time ``t`` of the trajectory ``rows``."""
    lin = numerical_model(model, reference_at_time(rows, t), controls)
    cond = lin.condition
    der = aero_derivatives(model.airframe, cond.mach, cond.x_cg)
    ctl = None
    if controls.fin_index is not None:
        ctl = fin_set_control_derivatives(model.airframe, controls.fin_index, cond.mach, cond.x_cg)
    tfs = {}
    for out, inp in SCHEDULE_CHANNELS:
        if lin.has_input(inp):
            tf = transfer_function(lin, out, inp)
            tfs[tf.key] = tf
    return SchedulePoint(lin, der, ctl, tuple(modes(lin)), tfs, event)


def build_schedule(
    model: FlightModel,
    rows,
    times: list[float],
    controls: ControlInputs,
    events: list[str] | None = None,
) -> list[SchedulePoint]:
    """Schedule entries at ``times`` (from ``times_every`` or ``times_at_mach``, with
    ``merge_events``' labels as ``events``)."""
    labels = events or [""] * len(times)
    return [schedule_point(model, rows, t, controls, e) for t, e in zip(times, labels, strict=True)]


INDEX_COLUMNS = {"time": "t_s", "qbar": "qbar_pa", "mach": "mach"}


def segments(points: list[SchedulePoint], index: str, burnout_t: float | None) -> list[Segment]:
    """The parts of the schedule over which ``index`` ("time", "qbar" or "mach") is
    monotonic: boost (up to burnout) and coast (from it), the burnout breakpoint shared,
    each split again where the index turns (qbar peaks at max q, which may come before
    burnout), the turning breakpoint shared."""
    col = INDEX_COLUMNS[index]
    n = len(points)
    if n == 0:
        return []
    values = [float(table_row(p)[col]) for p in points]
    if index == "time":
        return [Segment("flight", 0, n - 1, col, True)]
    times = [p.model.condition.t for p in points]
    phases = []
    if burnout_t is not None and times[0] < burnout_t:
        last_boost = max(i for i, t in enumerate(times) if t <= burnout_t + EVENT_MERGE_S)
        phases.append(("boost", 0, last_boost))
        if last_boost < n - 1:
            phases.append(("coast", last_boost, n - 1))
    else:
        phases.append(("coast", 0, n - 1))
    out = []
    for name, a, b in phases:
        runs = []
        start = a
        for i in range(a + 1, b):
            if (values[i] - values[i - 1]) * (values[i + 1] - values[i]) < 0.0:
                runs.append((start, i))
                start = i
        runs.append((start, b))
        for k, (lo, hi) in enumerate(runs):
            label = name if len(runs) == 1 else f"{name} {k + 1}"
            out.append(Segment(label, lo, hi, col, values[hi] >= values[lo]))
    return out


def table_row(point: SchedulePoint) -> dict[str, float]:
    """The scalar columns of one breakpoint (SI units, per rad; NaN where undefined)."""
    lin, cond, der = point.model, point.model.condition, point.derivatives
    a, b = lin.A, lin.B
    nan = float("nan")
    row = {
        "t_s": cond.t,
        "altitude_m": cond.altitude,
        "airspeed_mps": cond.airspeed,
        "mach": cond.mach,
        "qbar_pa": cond.qbar,
        "mass_kg": cond.mass,
        "x_cg_m": cond.x_cg,
        "thrust_n": cond.thrust,
        "CN_alpha": der.CN_alpha,
        "Cm_alpha": der.Cm_alpha,
        "Cm_q": der.Cm_q,
        "Cl_p": der.Cl_p,
        "static_margin_cal": der.static_margin,
        "Z_w": a[W, W],
        "M_w": a[Q, W],
        "M_q": a[Q, Q],
        "Y_v": a[V, V],
        "N_v": a[R, V],
        "N_r": a[R, R],
        "L_p": a[P, P],
    }
    if point.controls is not None:
        c = point.controls
        row.update(
            {
                "CN_delta_e": c.CN_delta_e,
                "Cm_delta_e": c.Cm_delta_e,
                "Cl_delta_a": c.Cl_delta_a,
                "Cn_delta_r": c.Cn_delta_r,
                "Z_de": b[W, lin.input_index("de")],
                "M_de": b[Q, lin.input_index("de")],
                "L_da": b[P, lin.input_index("da")],
                "N_dr": b[R, lin.input_index("dr")],
            }
        )
    for key, name in (("sp", "short period"), ("wc", "weathercock"), ("roll", "roll")):
        m = find_mode(list(point.modes), name)
        if key == "roll":
            row["roll_tau_s"] = m.tau_s if m is not None and m.tau_s is not None else nan
        else:
            row[f"{key}_wn_rad_s"] = m.wn_rad_s if m is not None else nan
            row[f"{key}_zeta"] = m.zeta if m is not None else nan
    row["powered"] = 1.0 if cond.thrust > 0.0 else 0.0
    for key, tf in point.transfer.items():
        tag = key.replace("/", "_")
        # a DC gain through an unstable or near-zero pole is no steady state: NaN, so
        # that flight code never interpolates it (transfer.dc_gain_or_reason)
        dc, _ = tf.dc_gain_or_reason()
        row[f"{tag}_gain"] = tf.gain
        row[f"{tag}_dc_gain"] = dc if dc is not None and math.isfinite(dc) else nan
    return row


def column_kind(name: str) -> str:
    """What a schedule column is: "force coefficient" (C_N, C_Y, C_Z, C_X, C_D: a capital
    after the C), "moment coefficient" (C_l, C_m, C_n), "force derivative" (X_, Y_, Z_),
    "moment derivative" (L_, M_, N_), else "other"."""
    if len(name) > 1 and name[0] == "C" and name[1].isalpha():
        return "force coefficient" if name[1].isupper() else "moment coefficient"
    head = name.split("_")[0]
    if head in ("X", "Y", "Z"):
        return "force derivative"
    if head in ("L", "M", "N"):
        return "moment derivative"
    return "other"

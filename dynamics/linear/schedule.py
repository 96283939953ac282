"""Gain-schedule tables: derivatives, modes and transfer functions along a trajectory.

Points are taken at a fixed time step through free flight, or where the flight crosses
given Mach numbers (on the way up and, past the peak, on the way down). Each point
carries the numerical linear model, the aerodynamic and control derivatives, the modes
and the scheduled transfer functions; ``table_row`` flattens it to the scalar columns a
flight computer interpolates (the writers live in ``hil.linear_output``).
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


@dataclass(frozen=True)
class SchedulePoint:
    """One breakpoint of the schedule."""

    model: LinearModel
    derivatives: AeroDerivatives
    controls: ControlDerivatives | None
    modes: tuple[Mode, ...]
    transfer: dict[str, TransferFunction]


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


def schedule_point(model: FlightModel, rows, t: float, controls: ControlInputs) -> SchedulePoint:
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
    return SchedulePoint(lin, der, ctl, tuple(modes(lin)), tfs)


def build_schedule(
    model: FlightModel, rows, times: list[float], controls: ControlInputs
) -> list[SchedulePoint]:
    """Schedule entries at ``times`` (from ``times_every`` or ``times_at_mach``)."""
    return [schedule_point(model, rows, t, controls) for t in times]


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
    for key, tf in point.transfer.items():
        tag = key.replace("/", "_")
        # a DC gain through an unstable or near-zero pole is no steady state: NaN, so
        # that flight code never interpolates it (transfer.dc_gain_or_reason)
        dc, _ = tf.dc_gain_or_reason()
        row[f"{tag}_gain"] = tf.gain
        row[f"{tag}_dc_gain"] = dc if dc is not None and math.isfinite(dc) else nan
    return row

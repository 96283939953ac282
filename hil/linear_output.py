"""Reports of linear models (JSON-ready dicts, text) and gain-schedule files (CSV, JSON, C)."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np

from dynamics.linear.margins import margins
from dynamics.linear.modes import Mode
from dynamics.linear.schedule import SchedulePoint, table_row
from dynamics.linear.statespace import STATE_NAMES, STATE_UNITS, LinearModel
from dynamics.linear.subsystems import split
from dynamics.linear.transfer import TransferFunction
from hil.errors import UserError


def _num(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _complex(z: complex) -> list[float]:
    return [float(np.real(z)), float(np.imag(z))]


def _matrix(m: np.ndarray) -> list[list[float]]:
    return [[float(x) for x in row] for row in m]


def mode_dict(m: Mode) -> dict:
    """A mode as JSON: eigenvalue as [re, im]; null where a figure is undefined."""
    return {
        "name": m.name,
        "subsystem": m.subsystem,
        "eigenvalue": _complex(m.eigenvalue),
        "wn_rad_s": _num(m.wn_rad_s),
        "zeta": _num(m.zeta),
        "tau_s": _num(m.tau_s),
        "time_to_half_s": _num(m.time_to_half_s),
        "time_to_double_s": _num(m.time_to_double_s),
        "approx_wn_rad_s": _num(m.approx_wn_rad_s),
        "approx_zeta": _num(m.approx_zeta),
        "approx_tau_s": _num(m.approx_tau_s),
    }


def tf_dict(tf: TransferFunction, loop_gain: float | None = None) -> dict:
    """A transfer function as JSON (zeros and poles as [re, im] pairs)."""
    out = {
        "zeros": [_complex(z) for z in tf.zeros],
        "poles": [_complex(p) for p in tf.poles],
        "gain": float(tf.gain),
        "num": [float(c) for c in tf.num],
        "den": [float(c) for c in tf.den],
        "dc_gain": _num(tf.dc_gain()),
    }
    if loop_gain is not None and tf.gain != 0.0:
        mg = margins(tf, loop_gain)
        out["margins"] = {
            "loop_gain": mg.loop_gain,
            "gain_margin": _num(mg.gain_margin),
            "gain_margin_db": _num(mg.gain_margin_db),
            "phase_crossover_rad_s": _num(mg.phase_crossover_rad_s),
            "phase_margin_deg": _num(mg.phase_margin_deg),
            "gain_crossover_rad_s": _num(mg.gain_crossover_rad_s),
            "open_loop_unstable_poles": mg.open_loop_unstable_poles,
            "closed_loop_stable": mg.closed_loop_stable,
        }
    return out


def model_report(
    lin: LinearModel,
    modes: list[Mode],
    tfs: dict[str, TransferFunction],
    analytic: LinearModel | None = None,
    loop_gain: float = 1.0,
) -> dict:
    """Everything ``linearize --json`` prints."""
    c = lin.condition
    parts = split(lin)
    out = {
        "method": lin.method,
        "fin_set": lin.fin_set or None,
        "condition": {
            "t_s": c.t,
            "altitude_m": c.altitude,
            "airspeed_mps": c.airspeed,
            "mach": c.mach,
            "qbar_pa": c.qbar,
            "alpha_deg": math.degrees(c.alpha),
            "pitch_deg": math.degrees(c.pitch),
            "mass_kg": c.mass,
            "x_cg_m": c.x_cg,
            "thrust_n": c.thrust,
        },
        "state_names": list(STATE_NAMES),
        "state_units": list(STATE_UNITS),
        "input_names": list(lin.input_names),
        "A": _matrix(lin.A),
        "B": _matrix(lin.B),
        "coupling": {
            "longitudinal_lateral": parts.coupling,
            "eigenvalue_shift": parts.eigenvalue_shift,
            "position_feedback": parts.position_feedback,
            "decoupled": parts.decoupled,
        },
        "modes": [mode_dict(m) for m in modes],
        "transfer_functions": {k: tf_dict(tf, loop_gain) for k, tf in tfs.items()},
    }
    if analytic is not None:
        out["analytic"] = {
            "A": _matrix(analytic.A),
            "B": _matrix(analytic.B),
            "max_abs_difference_A": float(np.max(np.abs(analytic.A - lin.A))),
            "max_abs_difference_B": float(np.max(np.abs(analytic.B - lin.B), initial=0.0)),
        }
    return out


def _fmt_c(z: list[float]) -> str:
    re_, im = z
    return f"{re_:.4g}" if im == 0.0 else f"{re_:.4g}{im:+.4g}j"


def format_report(rep: dict) -> str:
    """The human-readable summary of a ``model_report``."""
    c = rep["condition"]
    lines = [
        f"linear model ({rep['method']}) at t {c['t_s']:.3f} s: altitude {c['altitude_m']:.1f} m, "
        f"{c['airspeed_mps']:.1f} m/s, Mach {c['mach']:.3f}, qbar {c['qbar_pa']:.0f} Pa, "
        f"pitch {c['pitch_deg']:.1f} deg, thrust {c['thrust_n']:.1f} N",
        f"  states  {' '.join(rep['state_names'])}",
        f"  inputs  {' '.join(rep['input_names']) or '(none: no movable fins)'}"
        + (f"  (fin set {rep['fin_set']})" if rep["fin_set"] else ""),
        f"  coupling long/lat {rep['coupling']['longitudinal_lateral']:.2e}",
        "  modes",
    ]
    for m in rep["modes"]:
        approx = ""
        if m["approx_wn_rad_s"] is not None:
            approx = f"  (approx wn {m['approx_wn_rad_s']:.3f}"
            approx += f", zeta {m['approx_zeta']:.3f})" if m["approx_zeta"] is not None else ")"
        elif m["approx_tau_s"] is not None:
            approx = f"  (approx tau {m['approx_tau_s']:.4f} s)"
        tau = "inf" if m["tau_s"] is None else f"{m['tau_s']:.4g}"
        lines.append(
            f"    {m['name']:<26} {_fmt_c(m['eigenvalue']):>18}  wn {m['wn_rad_s']:8.3f} rad/s"
            f"  zeta {m['zeta']:6.3f}  tau {tau} s{approx}"
        )
    lines.append("  transfer functions (gain * prod(s - z) / prod(s - p))")
    for key, tf in rep["transfer_functions"].items():
        z = ", ".join(_fmt_c(x) for x in tf["zeros"]) or "-"
        p = ", ".join(_fmt_c(x) for x in tf["poles"]) or "-"
        dc = "inf" if tf["dc_gain"] is None else f"{tf['dc_gain']:.4g}"
        lines.append(f"    {key:<16} K {tf['gain']:.4g}  dc {dc}  zeros [{z}]  poles [{p}]")
    loops = {k: tf["margins"] for k, tf in rep["transfer_functions"].items() if "margins" in tf}
    if loops:
        k = next(iter(loops.values()))["loop_gain"]
        lines.append(f"  margins of the loop delta = -{k:g} y (smallest over all crossovers)")
    for key, m in loops.items():
        gm = "inf" if m["gain_margin_db"] is None else f"{m['gain_margin_db']:.1f} dB"
        if m["phase_crossover_rad_s"] is not None:
            gm += f" at {m['phase_crossover_rad_s']:.3g} rad/s"
        pm = "inf" if m["phase_margin_deg"] is None else f"{m['phase_margin_deg']:.1f} deg"
        if m["gain_crossover_rad_s"] is not None:
            pm += f" at {m['gain_crossover_rad_s']:.3g} rad/s"
        closed = "stable" if m["closed_loop_stable"] else "UNSTABLE"
        lines.append(
            f"    {key:<16} GM {gm}  PM {pm}  closed loop {closed}"
            f"  ({m['open_loop_unstable_poles']} open-loop RHP poles)"
        )
    if "analytic" in rep:
        a = rep["analytic"]
        lines.append(
            f"  analytic model: max |A_num - A_an| {a['max_abs_difference_A']:.3g}, "
            f"max |B_num - B_an| {a['max_abs_difference_B']:.3g}"
        )
    return "\n".join(lines)


def _write(path: Path, text: str) -> None:
    try:
        path.write_text(text)
    except OSError as exc:
        raise UserError(f"cannot write {path}: {exc.strerror or exc}") from None


def schedule_tables(points: list[SchedulePoint]) -> tuple[list[str], list[dict[str, float]]]:
    """(columns, rows) of the flat schedule table."""
    rows = [table_row(p) for p in points]
    columns = list(rows[0]) if rows else []
    return columns, rows


def schedule_json(points: list[SchedulePoint], rocket: str) -> dict:
    """The schedule as JSON: the table plus each point's modes and transfer functions."""
    columns, rows = schedule_tables(points)
    return {
        "rocket": rocket,
        "columns": columns,
        "points": [
            {
                "row": {k: _num(v) for k, v in row.items()},
                "modes": [mode_dict(m) for m in p.modes],
                "transfer_functions": {k: tf_dict(tf) for k, tf in p.transfer.items()},
            }
            for row, p in zip(rows, points, strict=True)
        ],
    }


def c_float_literal(x: float) -> str:
    """``x`` as a C float literal: ``NAN`` unless finite, always with a point or exponent.

    The digits are the shortest that read back to the float nearest ``x`` (so the compiler
    rounds once, not twice); zero of either sign is ``0.0f``; beyond the float range,
    ``INFINITY`` with its sign.
    """
    if not math.isfinite(x):
        return "NAN"
    if x == 0.0:
        return "0.0f"
    with np.errstate(over="ignore"):
        f = np.float32(x)
    if not np.isfinite(f):
        return "INFINITY" if x > 0.0 else "-INFINITY"
    if 1e-4 <= abs(f) < 1e7:
        return np.format_float_positional(f, unique=True, trim="0") + "f"
    mantissa, exp = np.format_float_scientific(f, unique=True, trim="0", exp_digits=2).split("e")
    return f"{mantissa}e{exp}f"


def c_header(points: list[SchedulePoint], rocket: str, prefix: str = "RH_SCHED") -> str:
    """A C header: one float array per column, indexed by breakpoint (time order)."""
    columns, rows = schedule_tables(points)
    guard = f"{prefix}_H"
    lines = [
        f"/* Gain-schedule tables for {rocket}, generated by rocket-hil schedule. */",
        "/* SI units, angles in rad; NAN where a figure is undefined. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#include <math.h>",
        "",
        f"#define {prefix}_N {len(rows)}",
        "",
    ]
    for col in columns:
        name = re.sub(r"[^A-Za-z0-9_]", "_", col).upper()
        vals = ", ".join(c_float_literal(r[col]) for r in rows)
        lines.append(f"static const float {prefix}_{name}[{prefix}_N] = {{{vals}}};")
    lines += ["", f"#endif /* {guard} */", ""]
    return "\n".join(lines)


def write_schedule(points: list[SchedulePoint], out_dir: str, rocket: str) -> list[Path]:
    """Write schedule.csv, schedule.json and schedule.h into ``out_dir``."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create {out}: {exc.strerror or exc}") from None
    columns, rows = schedule_tables(points)
    csv_path = out / "schedule.csv"
    try:
        with csv_path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(columns)
            for r in rows:
                w.writerow([f"{r[c]:.9g}" for c in columns])
    except OSError as exc:
        raise UserError(f"cannot write {csv_path}: {exc.strerror or exc}") from None
    json_path = out / "schedule.json"
    _write(json_path, json.dumps(schedule_json(points, rocket), indent=1, allow_nan=False) + "\n")
    h_path = out / "schedule.h"
    _write(h_path, c_header(points, rocket))
    return [csv_path, json_path, h_path]

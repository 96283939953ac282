"""Reports of linear models (JSON-ready dicts, text) and gain-schedule files (CSV, JSON, C)."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np

from dynamics.linear.compare import TOLERANCE, differences
from dynamics.linear.loop import LoopSetup
from dynamics.linear.loop_design import PlannedLoop, plan_loops
from dynamics.linear.loop_margins import LoopMargins
from dynamics.linear.margins import ATTITUDE_LOOPS, closed_loop_poles, design_loop_gains, margins
from dynamics.linear.mimo import MimoMargin, mimo_margin
from dynamics.linear.modes import Mode
from dynamics.linear.schedule import SchedulePoint, Segment, column_kind, table_row
from dynamics.linear.statespace import STATE_NAMES, STATE_UNITS, LinearModel
from dynamics.linear.subsystems import split
from dynamics.linear.transfer import TransferFunction, negligible_channels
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
        "approx_eigenvalue": None if m.approx_eigenvalue is None else _complex(m.approx_eigenvalue),
        "subsystem_eigenvalue": (
            None if m.subsystem_eigenvalue is None else _complex(m.subsystem_eigenvalue)
        ),
    }


def _unstable_closed_loop(tf: TransferFunction, k: float) -> list[complex]:
    """Closed-loop poles not in the stable region, as s-plane values (ln z / dt for G(z))."""
    cl = closed_loop_poles(tf, k)
    if tf.dt is None:
        return [p for p in cl if p.real >= 0.0 and p.imag >= 0.0]
    out = [complex(np.log(complex(z))) / tf.dt for z in cl if abs(z) >= 1.0]
    return [p for p in out if p.imag >= 0.0]


def _crossover_dict(c) -> dict:
    key = "phase_margin_deg" if c.kind == "gain" else "gain_margin_db"
    return {"kind": c.kind, "rad_s": c.rad_s, key: _num(c.margin), "design": c.design}


def _margins_dict(tf: TransferFunction, mg, rule: str) -> dict:
    return {
        "loop_gain": mg.loop_gain,
        "loop_gain_rule": rule,
        "gain_margin": _num(mg.gain_margin),
        "gain_margin_db": _num(mg.gain_margin_db),
        "phase_crossover_rad_s": _num(mg.phase_crossover_rad_s),
        "phase_margin_deg": _num(mg.phase_margin_deg),
        "gain_crossover_rad_s": _num(mg.gain_crossover_rad_s),
        "open_loop_unstable_poles": mg.open_loop_unstable_poles,
        "closed_loop_stable": mg.closed_loop_stable,
        "closed_loop_rhp_poles": [_complex(p) for p in _unstable_closed_loop(tf, mg.loop_gain)],
        "design_crossover_rad_s": mg.design_rad_s,
        "crossovers": [_crossover_dict(c) for c in mg.crossovers],
        "floor_rad_s": mg.floor_rad_s,
        "below_floor": mg.below_floor,
        "disk_margin": _num(mg.disk_margin),
        "disk_gain_margin_db": _num(mg.disk_gain_margin_db),
        "disk_phase_margin_deg": _num(mg.disk_phase_margin_deg),
    }


def loop_margins_dict(lm: LoopMargins, rule: str) -> dict:
    """The margins of a loop as flown (the contract's keys), with ``loop`` (what it is
    flown through), ``warnings``, and the ``plant`` (and ``continuous``) loops' margins."""
    out = _margins_dict(lm.flown_tf, lm.flown, rule)
    out["loop"] = lm.description
    out["sampled"] = lm.discrete is not None
    out["warnings"] = list(lm.warnings)
    out["plant"] = _margins_dict(lm.loops["plant"], lm.plant, rule)
    if lm.continuous is not None and lm.discrete is not None:
        out["continuous"] = _margins_dict(lm.loops["continuous"], lm.continuous, rule)
    return out


def mimo_dict(mm: MimoMargin, setup: LoopSetup) -> dict:
    """The fin loops' joint disk margin as JSON."""
    return {
        "loops": list(mm.keys),
        "loop_gains": list(mm.gains),
        "loop": setup.describe(),
        "sampled": mm.sampled,
        "closed_loop_stable": mm.closed_loop_stable,
        "disk_margin": mm.disk_margin,
        "disk_gain_margin_db": _num(mm.disk_gain_margin_db),
        "disk_phase_margin_deg": mm.disk_phase_margin_deg,
        "peak_rad_s": mm.peak_rad_s,
        "perturbation": "unstructured, at the plant inputs de da dr",
    }


def setup_dict(setup: LoopSetup) -> dict:
    """What the margins' loop is flown through, as JSON."""
    s = setup.servo
    return {
        "description": setup.describe(),
        "servo": None
        if s is None
        else {
            "order": s.order,
            "wn_rad_s": s.wn_rad_s if s.order == 2 else None,
            "zeta": s.zeta if s.order == 2 else None,
            "tau_s": s.tau_s if s.order == 1 else None,
            "bandwidth_rad_s": s.bandwidth_rad_s,
            "source": s.source,
        },
        "delay_s": setup.delay_s if setup.has_delay else 0.0,
        "pade_order": setup.pade_order if setup.has_delay else 0,
        "rate_hz": setup.rate_hz or None,
        "nyquist_rad_s": setup.nyquist_rad_s,
    }


def tf_dict(
    tf: TransferFunction,
    loop_gain: float | None = None,
    rule: str = "",
    negligible: bool = False,
    loop: dict | None = None,
) -> dict:
    """A transfer function as JSON (zeros and poles as [re, im] pairs).

    ``negligible``: the channel is round-off (``negligible_channels``): gain 0, no zeros.
    ``loop``: the margins already computed (``loop_margins_dict``), used as they are.
    """
    if negligible:
        out = {
            "zeros": [],
            "poles": [_complex(p) for p in tf.poles],
            "gain": 0.0,
            "num": [0.0],
            "den": [float(c) for c in tf.den],
            "dc_gain": 0.0,
            "dc_gain_reason": None,
            "negligible": True,
        }
        return out
    dc, reason = tf.dc_gain_or_reason()
    out = {
        "zeros": [_complex(z) for z in tf.zeros],
        "poles": [_complex(p) for p in tf.poles],
        "gain": float(tf.gain),
        "num": [float(c) for c in tf.num],
        "den": [float(c) for c in tf.den],
        "dc_gain": _num(dc),
        "dc_gain_reason": reason,
        "negligible": False,
    }
    if loop is not None:
        out["margins"] = loop
    elif loop_gain is not None and tf.gain != 0.0:
        out["margins"] = _margins_dict(tf, margins(tf, loop_gain), rule)
    return out


def loop_gains(
    tfs: dict[str, TransferFunction],
    found: list[Mode],
    loop_gain: float | None,
    lin: LinearModel | None = None,
    setup: LoopSetup | None = None,
    successive: bool = False,
) -> dict[str, tuple[float, str]]:
    """(k, rule) of each loop with margins: every live channel at ``loop_gain`` when given,
    else the rate and attitude loops at their design gains (``design_loop_gains``), each
    putting the crossover of the loop as flown (``setup``) at its stated frequency."""
    if lin is None:
        dead = negligible_channels(tfs)
        if loop_gain is not None:
            return {k: (loop_gain, "--loop-gain") for k in tfs if k not in dead}
        return {k: (g.k, g.rule) for k, g in design_loop_gains(tfs, found).items() if k not in dead}
    plan = plan_loops(lin, tfs, found, loop_gain, setup or LoopSetup(), successive)
    return {k: (p.k, p.rule) for k, p in plan.items()}


def model_report(
    lin: LinearModel,
    modes: list[Mode],
    tfs: dict[str, TransferFunction],
    analytic: LinearModel | None = None,
    loop_gain: float | None = None,
    user_condition: bool = False,
    setup: LoopSetup | None = None,
    plan: dict[str, PlannedLoop] | None = None,
    successive: bool = False,
) -> dict:
    """Everything ``linearize --json`` prints.

    ``loop_gain`` None: margins of the rate and attitude loops at their design gains;
    a number: margins of every channel at that gain. ``user_condition``: the condition
    was given (--mach), so its time is only where the mass properties were taken.
    ``setup``: what the loops are flown through (servo, delay, rate; default the plant
    alone); the margins are those of that loop, the plant's beside them. ``plan``: the
    loops already planned (``plan_loops``); ``successive``: attitude loops around the
    closed rate loops.
    """
    c = lin.condition
    parts = split(lin)
    dead = negligible_channels(tfs)
    setup = setup or LoopSetup()
    if plan is None:
        plan = plan_loops(lin, tfs, modes, loop_gain, setup, successive)
    loops = {}
    for key, pl in plan.items():
        d = loop_margins_dict(pl.margins, pl.rule)
        d["around"] = None if pl.inner is None else pl.inner[0]
        d["inner_loop_gain"] = None if pl.inner is None else pl.inner[1]
        loops[key] = d
    out = {
        "method": lin.method,
        "fin_set": lin.fin_set or None,
        "condition": {
            "source": "user" if user_condition else "trajectory",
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
        "loop": setup_dict(setup),
        "transfer_functions": {
            k: tf_dict(tf, negligible=k in dead, loop=loops.get(k)) for k, tf in tfs.items()
        },
    }
    mm = mimo_margin(lin, {k: p.k for k, p in plan.items()}, setup)
    out["mimo"] = None if mm is None else mimo_dict(mm, setup)
    if analytic is not None:
        num, ana = (lin, analytic) if lin.method == "numerical" else (analytic, lin)
        diffs = differences(num, ana)
        warning = None
        if diffs:
            listed = ", ".join(
                f"{d.entry} {d.numerical:.4g} vs {d.analytic:.4g}"
                + (f" ({100 * d.relative:+.0f} %)" if d.relative is not None else "")
                for d in diffs[:4]
            )
            more = f" and {len(diffs) - 4} more" if len(diffs) > 4 else ""
            warning = (
                f"WARNING: the analytic and numerical models differ beyond {100 * TOLERANCE:g} % "
                f"of a block: {listed}{more} (numerical vs analytic); the margins use the "
                f"{lin.method} model"
                + (" (--analytic for the other)" if lin.method == "numerical" else "")
            )
        out["analytic"] = {
            "A": _matrix(analytic.A),
            "B": _matrix(analytic.B),
            "max_abs_difference_A": float(np.max(np.abs(analytic.A - lin.A))),
            "max_abs_difference_B": float(np.max(np.abs(analytic.B - lin.B), initial=0.0)),
            "tolerance": TOLERANCE,
            "differences": [
                {
                    "entry": d.entry,
                    "numerical": d.numerical,
                    "analytic": d.analytic,
                    "relative": _num(d.relative),
                }
                for d in diffs
            ],
            "warning": warning,
            "margins_model": lin.method,
        }
    return out


CLEAN = 1e-9  # a figure below this fraction of its scale is round-off: printed as 0


def _clean(x: float, scale: float) -> float:
    """``x``, or 0.0 below ``CLEAN`` * ``scale``; never -0."""
    return 0.0 if abs(x) <= CLEAN * scale else x + 0.0


def _g(x: float | None, digits: int = 4, scale: float | None = None) -> str:
    """``x`` to ``digits`` significant figures, clean zeros, "inf" for None."""
    if x is None:
        return "inf"
    v = _clean(x, abs(x) if scale is None else scale)
    text = f"{v:.{digits}g}"
    return "0" if text in ("-0", "0") else text


def _fmt_c(z: list[float], scale: float = 0.0) -> str:
    re_, im = z
    scale = max(scale, math.hypot(re_, im))
    re_, im = _clean(re_, scale), _clean(im, scale)
    if im == 0.0:
        return _g(re_, scale=0.0)
    text = f"{re_:.4g}{im:+.4g}j" if re_ != 0.0 else f"{im:.4g}j"
    return text.replace("-0+", "0+").replace("-0-", "0-")


def _radius(tf: dict) -> float:
    return max([math.hypot(*x) for x in tf["poles"] + tf["zeros"]] + [1e-12])


def _mode_line(m: dict, radius: float) -> str:
    lam = m["eigenvalue"]
    approx = []
    if m.get("subsystem_eigenvalue") is not None:
        approx.append(f"subsystem {_fmt_c(m['subsystem_eigenvalue'], radius)}")
    if m["approx_wn_rad_s"] is not None:
        closed = f"closed form wn {m['approx_wn_rad_s']:.3f}"
        if m["approx_zeta"] is not None:
            closed += f", zeta {m['approx_zeta']:.3f}"
        approx.append(closed)
    elif m["approx_tau_s"] is not None:
        approx.append(f"closed form tau {m['approx_tau_s']:.4f} s")
    elif m.get("approx_eigenvalue") is not None:
        what = "g sin(gamma)/V" if m["name"] in ("pitch drift", "spiral") else "closed form"
        approx.append(f"{what} {_fmt_c(m['approx_eigenvalue'])}")
    tail = f"  (approx.: {'; '.join(approx)})" if approx else ""
    tau = "inf" if m["tau_s"] is None else _g(m["tau_s"])
    return (
        f"    {m['name']:<26} {_fmt_c(lam, radius):>18}  wn {m['wn_rad_s']:8.3f} rad/s"
        f"  zeta {_clean(m['zeta'], 1.0):6.3f}  tau {tau} s{tail}"
    )


def _gm_pm(m: dict) -> tuple[str, str]:
    gm = "inf" if m["gain_margin_db"] is None else f"{m['gain_margin_db']:.1f} dB"
    if m["phase_crossover_rad_s"] is not None:
        gm += f" at {m['phase_crossover_rad_s']:.3g} rad/s"
    pm = "inf" if m["phase_margin_deg"] is None else f"{m['phase_margin_deg']:.1f} deg"
    if m["gain_crossover_rad_s"] is not None:
        pm += f" at {m['gain_crossover_rad_s']:.3g} rad/s"
    return gm, pm


def _loop_lines(key: str, m: dict) -> list[str]:
    """A loop's head line, one line per crossover (design first), the left-out count,
    the plant's margins and the warnings."""
    closed = "stable"
    if not m["closed_loop_stable"]:
        rhp = ", ".join(_fmt_c(x) for x in m["closed_loop_rhp_poles"])
        closed = f"UNSTABLE (poles {rhp})"
    rule = "" if m["loop_gain_rule"] == "--loop-gain" else f", {m['loop_gain_rule']}"
    around = f", around {m['around']} at k {m['inner_loop_gain']:.4g}" if m.get("around") else ""
    disk = ""
    if m.get("disk_margin") is not None and m["closed_loop_stable"]:
        dg = m["disk_gain_margin_db"]
        disk = (
            f"; disk margin {m['disk_margin']:.3g} (+-{'inf' if dg is None else f'{dg:.1f}'}"
            f" dB, +-{m['disk_phase_margin_deg']:.1f} deg together)"
        )
    out = [
        f"    {key:<9} k {m['loop_gain']:.4g}{rule}{around}: closed loop {closed}"
        f"  ({m['open_loop_unstable_poles']} open-loop RHP poles){disk}"
    ]
    if "crossovers" not in m:
        gm, pm = _gm_pm(m)
        out.append(f"      GM {gm}  PM {pm}")
    for c in m.get("crossovers", []):
        tag = "design " if c["design"] else ""
        if c["kind"] == "gain":
            pm = c["phase_margin_deg"]
            text = f"PM {pm:.1f} deg" if pm is not None else "PM -"
        else:
            gm = c["gain_margin_db"]
            text = f"GM {gm:.1f} dB" if gm is not None else "GM inf"
        out.append(f"      {tag}{c['kind']} crossover {c['rad_s']:.4g} rad/s: {text}")
    if not m.get("crossovers"):
        out.append("      no crossover: GM inf, PM inf")
    if m.get("below_floor"):
        n = m["below_floor"]
        out.append(
            f"      ({n} crossover{'s' if n > 1 else ''} below {m['floor_rad_s']:g} rad/s "
            "left out: the drift poles', where no loop is closed)"
        )
    if m.get("plant") is not None and m.get("loop") not in (None, "plant only"):
        pgm, ppm = _gm_pm(m["plant"])
        out.append(f"      [plant alone: GM {pgm}  PM {ppm}]")
    out += [f"      {w}" for w in m.get("warnings", [])]
    return out


def format_report(rep: dict) -> str:
    """The human-readable summary of a ``model_report``."""
    c = rep["condition"]
    if c.get("source") == "user":
        where = f"at the given condition (mass, CG and thrust of t {c['t_s']:.3f} s)"
    else:
        where = f"at t {c['t_s']:.3f} s of the trajectory"
    cp = rep["coupling"]
    lines = [
        f"linear model ({rep['method']}) {where}: altitude {c['altitude_m']:.1f} m, "
        f"{c['airspeed_mps']:.1f} m/s, Mach {c['mach']:.3f}, qbar {c['qbar_pa']:.0f} Pa, "
        f"pitch {c['pitch_deg']:.1f} deg, thrust {_g(c['thrust_n'], 4, 1e-6)} N",
        f"  states  {' '.join(rep['state_names'])}",
        f"  inputs  {' '.join(rep['input_names']) or '(none: no movable fins)'}"
        + (f"  (fin set {rep['fin_set']})" if rep["fin_set"] else ""),
        f"  coupling long/lat {cp['longitudinal_lateral']:.2e}; largest relative shift of a "
        f"rigid-body eigenvalue from the planes' coupling {cp['eigenvalue_shift']:.2e}, "
        f"from the altitude feedback {cp['position_feedback']:.2e}",
        "  modes (eigenvalues of A above, named from their eigenvectors; approximations "
        "beside: the subsystem without altitude feedback, closed forms)",
    ]
    radius = max([math.hypot(*m["eigenvalue"]) for m in rep["modes"]] + [1.0])
    lines += [_mode_line(m, radius) for m in rep["modes"]]
    lines.append("  transfer functions (gain * prod(s - z) / prod(s - p)), on their subsystems")
    for key, tf in rep["transfer_functions"].items():
        if tf.get("negligible"):
            lines.append(f"    {key:<16} 0 (no path from the input to this output)")
            continue
        r = _radius(tf)
        z = ", ".join(_fmt_c(x, r) for x in tf["zeros"]) or "-"
        p = ", ".join(_fmt_c(x, r) for x in tf["poles"]) or "-"
        if tf["dc_gain"] is not None:
            dc = _g(tf["dc_gain"], scale=abs(tf["gain"]) * CLEAN)
        else:
            why = tf.get("dc_gain_reason") or ""
            dc = "- (" + why.split(":")[0] + ")" if why else "inf"
        lines.append(f"    {key:<16} K {_g(tf['gain'])}  dc {dc}  zeros [{z}]  poles [{p}]")
    loops = {k: tf["margins"] for k, tf in rep["transfer_functions"].items() if "margins" in tf}
    if loops:
        rules = {m["loop_gain_rule"] for m in loops.values()}
        floor = next(iter(loops.values())).get("floor_rad_s")
        listed = (
            "every crossover listed"
            + (f" down to {floor:g} rad/s" if floor else "")
            + ", the design crossover first"
        )
        if rules == {"--loop-gain"}:
            k = next(iter(loops.values()))["loop_gain"]
            lines.append(
                f"  margins of every channel at k = {k:g} (--loop-gain), loop delta = -k y "
                f"({listed})"
            )
        else:
            lines.append(
                "  margins of the rate and attitude loops delta = -k y, each at the gain k that "
                "puts its gain crossover at the stated frequency (--loop-gain K for one k; "
                f"{listed})"
            )
        if any(m.get("around") for m in loops.values()):
            lines.append("  attitude loops closed around their closed rate loops (--successive)")
        elif any(k in ATTITUDE_LOOPS for k in loops):
            lines.append(
                "  attitude loops are attitude feedback alone, the rate loop open "
                "(--successive closes it first)"
            )
    if loops and "loop" in rep:
        lines.append(
            f"  loop as flown: plant, {rep['loop']['description']} (the margins; the plant "
            "alone in brackets; --plant-only for the bare plant)"
        )
    for key, m in loops.items():
        lines += _loop_lines(key, m)
    mm = rep.get("mimo")
    if mm:
        if mm["closed_loop_stable"]:
            dg = mm["disk_gain_margin_db"]
            text = (
                f"disk margin {mm['disk_margin']:.3g} (+-{'inf' if dg is None else f'{dg:.1f}'} "
                f"dB, +-{mm['disk_phase_margin_deg']:.1f} deg on all three inputs at once, "
                f"peak at {mm['peak_rad_s']:.3g} rad/s)"
            )
        else:
            text = "closed loop UNSTABLE"
        lines.append(
            f"  the fin loops {', '.join(mm['loops'])} closed together"
            f"{' (sampled)' if mm['sampled'] else ''}: {text}"
        )
    if "analytic" in rep:
        a = rep["analytic"]
        other = "numerical" if rep["method"] == "analytic" else "analytic"
        lines.append(
            f"  {other} model: max |A_num - A_an| {a['max_abs_difference_A']:.3g}, "
            f"max |B_num - B_an| {a['max_abs_difference_B']:.3g}"
            + (
                ""
                if a.get("warning")
                else f" (within {100 * a.get('tolerance', 0.01):g} % of each block)"
            )
        )
        if a.get("warning"):
            lines.append(f"    {a['warning']}")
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


def _segment_dict(g: Segment) -> dict:
    return {
        "name": g.name,
        "first": g.first,
        "last": g.last,
        "index": g.index,
        "increasing": g.increasing,
    }


def _point_models(p: SchedulePoint, dt: float | None) -> dict:
    from dynamics.linear.loop import zoh

    out = {"A": _matrix(p.model.A), "B": _matrix(p.model.B)}
    if dt:
        ad, bd = zoh(p.model.A, p.model.B, dt)
        out["discrete"] = {"dt_s": dt, "A": _matrix(ad), "B": _matrix(bd)}
    return out


def schedule_json(
    points: list[SchedulePoint],
    rocket: str,
    parts: list[Segment] | None = None,
    dt: float | None = None,
) -> dict:
    """The schedule as JSON: the table plus each point's event, A and B (and the ZOH
    model at ``dt``), modes and transfer functions, what each column is, and the
    monotonic parts (``segments``)."""
    columns, rows = schedule_tables(points)
    return {
        "rocket": rocket,
        "state_names": list(STATE_NAMES),
        "input_names": list(points[0].model.input_names) if points else [],
        "columns": columns,
        "column_kinds": {c: column_kind(c) for c in columns},
        "segments": [_segment_dict(g) for g in parts or []],
        "points": [
            {
                "row": {k: _num(v) for k, v in row.items()},
                "event": p.event or None,
                **_point_models(p, dt),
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


def _c_name(col: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", col).upper()


def c_header(
    points: list[SchedulePoint],
    rocket: str,
    prefix: str = "RH_SCHED",
    parts: list[Segment] | None = None,
) -> str:
    """A C header: one float array per column, indexed by breakpoint (time order).

    Upper case loses C_N (normal force) against C_n (yaw moment): every coefficient and
    dimensional derivative also gets an alias macro that says which it is
    (``PREFIX_FORCE_CN_DELTA_E``, ``PREFIX_MOMENT_CN_DELTA_R``). Each part of ``parts``
    gets ``PREFIX_SEG_<NAME>_FIRST``/``_LAST``/``_INCREASING`` and the index column.
    """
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
        name = _c_name(col)
        vals = ", ".join(c_float_literal(r[col]) for r in rows)
        lines.append(f"static const float {prefix}_{name}[{prefix}_N] = {{{vals}}};")
    aliases = []
    for col in columns:
        kind = column_kind(col)
        if kind != "other":
            what = "FORCE" if kind.startswith("force") else "MOMENT"
            aliases.append(f"#define {prefix}_{what}_{_c_name(col)} {prefix}_{_c_name(col)}")
    if aliases:
        lines += ["", "/* force or moment: the coefficient and derivative columns by kind */"]
        lines += aliases
    if parts:
        lines += ["", "/* parts of the table over which the index column is monotonic */"]
        lines.append(f"#define {prefix}_INDEX {prefix}_{_c_name(parts[0].index)}")
        lines.append(f"#define {prefix}_SEG_N {len(parts)}")
        for g in parts:
            seg = f"{prefix}_SEG_{_c_name(g.name)}"
            lines += [
                f"#define {seg}_FIRST {g.first}",
                f"#define {seg}_LAST {g.last}",
                f"#define {seg}_INCREASING {1 if g.increasing else 0}",
            ]
    lines += ["", f"#endif /* {guard} */", ""]
    return "\n".join(lines)


def write_schedule(
    points: list[SchedulePoint],
    out_dir: str,
    rocket: str,
    parts: list[Segment] | None = None,
    dt: float | None = None,
) -> list[Path]:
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
    doc = schedule_json(points, rocket, parts, dt)
    _write(json_path, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    h_path = out / "schedule.h"
    _write(h_path, c_header(points, rocket, parts=parts))
    return [csv_path, json_path, h_path]

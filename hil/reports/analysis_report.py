"""The `analyze` result: aerodynamics at a flight condition plus mass and drag, and its text."""

from __future__ import annotations

import math

from hil.config import RocketFile

DERIVATIVE_UNITS = {
    "CZ_alpha": "/rad",
    "CY_beta": "/rad",
    "Cm_alpha": "/rad",
    "Cn_beta": "/rad",
    "Cl_beta": "/rad",
    "CZ_q": "/(qd/2V)",
    "CY_r": "/(rd/2V)",
    "Cm_q": "/(qd/2V)",
    "Cn_r": "/(rd/2V)",
    "Cl_p": "/(pd/2V)",
    "CN_delta_e": "/rad",
    "Cm_delta_e": "/rad",
    "CY_delta_r": "/rad",
    "Cn_delta_r": "/rad",
    "Cl_delta_a": "/rad",
}


def analysis(rocket: RocketFile, mach: float, altitude: float, t: float, alpha: float) -> dict:
    """Every figure `analyze` reports, as a JSON-ready dict."""
    from dynamics.aero.analysis import analyze_airframe
    from dynamics.aero.drag import zero_lift_drag
    from dynamics.atmosphere import Atmosphere
    from dynamics.mass import MassModel
    from dynamics.stability import StabilityCheck

    if rocket.stages:  # the whole stack, its bottom stage lit at 0
        from dynamics.staging import stack_model
        from hil.config.flight_setup import stack_spec

        mass, x_cg, inertia = stack_model(stack_spec(rocket), len(rocket.stages), 0.0).mass.at(t)
    else:
        mass, x_cg, inertia = MassModel(rocket.structure, rocket.motor).at(t)
    out = analyze_airframe(rocket.airframe, mach, x_cg, alpha)
    env = rocket.environment  # the site's air: the run's atmosphere, not the standard day
    h_msl = rocket.launch.altitude + altitude
    temp, _p, rho, a, mu = Atmosphere(env.temperature_offset, env.pressure_scale).at(h_msl)
    speed = mach * a
    re_per_m = rho * speed / mu
    drag = zero_lift_drag(rocket.airframe, mach, re_per_m)
    result = {
        "rocket": rocket.airframe.name,
        "mach": mach,
        "altitude_m": altitude,
        "altitude_msl_m": h_msl,
        "time_s": t,
        "alpha_deg": math.degrees(alpha),
        "mass_kg": mass,
        "inertia_kg_m2": [list(row) for row in inertia],
        "reynolds_per_m": re_per_m,
        "cd0": drag.cd0,
        "cd0_parts": {
            "friction": drag.friction,
            "pressure": drag.pressure,
            "base": drag.base,
            "wave": drag.wave,
        },
        # of friction and pressure above: the launch lugs' and rail buttons' share
        "cd0_protuberance": drag.protuberance,
    }
    result.update(out)
    result["x_cg_m"] = x_cg
    fins = bool(rocket.airframe.fins)
    check = StabilityCheck(out["static_margin_cal"], t, x_cg, out["x_cp_m"], fins, mach)
    # stability first: the warning a user must not miss
    result["warnings"] = check.warnings() + list(result["warnings"])
    result["static_margin_negative"] = check.negative
    if rocket.stages:
        result["configurations"] = configurations(rocket, mach, t)
        for c in result["configurations"]:
            if min(c["static_margin_cal"], c["static_margin_burnout_cal"]) < 0.0:
                result["warnings"].append(
                    f"{c['configuration']}: negative static margin "
                    f"{min(c['static_margin_cal'], c['static_margin_burnout_cal']):.2f} cal "
                    f"at Mach {mach:g}: statically unstable"
                )
                result["static_margin_negative"] = True
    return result


def configurations(rocket: RocketFile, mach: float, t: float) -> list[dict]:
    """A staged rocket's configurations at ``mach``: the stack at ``t`` s, then after each
    separation the stack that flies on (full at its ignition, and at its burnout) and
    the stage that dropped (burnt out): mass, CG, CN_alpha, CP and static margin."""
    from dynamics.staging import dropped_model, stack_model, stage_label
    from hil.config.flight_setup import stack_spec

    spec = stack_spec(rocket)
    n = len(rocket.stages)

    def row(name: str, model, t0: float, t1: float) -> dict:
        m, x_cg = model.mass.state(t0)[:2]
        aero = model.aero
        return {
            "configuration": name,
            "mass_kg": m,
            "x_cg_m": x_cg,
            "cn_alpha": aero.cn_alpha_total(mach),
            "x_cp_m": aero.x_cp(mach),
            "static_margin_cal": aero.static_margin(mach, x_cg),
            "static_margin_burnout_cal": aero.static_margin(mach, model.mass.state(t1)[1]),
        }

    stack = stack_model(spec, n, 0.0)
    out = [row(stage_label(rocket.stages), stack, t, stack.motor.burnout_time)]
    for k in range(n - 1, 0, -1):
        # stations: a sub-stack keeps the stack's; a dropped stage's from its own fore end
        upper = stack_model(spec, k, 0.0)
        out.append(row(stage_label(rocket.stages[:k]), upper, 0.0, upper.motor.burnout_time))
        low = dropped_model(spec, k, 0.0)
        end = low.motor.burnout_time
        out.append(row(rocket.stages[k].name + " (dropped)", low, end, end))
    return out


def format_report(r: dict) -> str:
    """A readable multi-section report of one analysis result."""
    lines = [
        f"{r['rocket']}: Mach {r['mach']:.3f}, {r['altitude_m']:.0f} m above the pad "
        f"({r['altitude_msl_m']:.0f} m MSL), "
        f"t = {r['time_s']:.2f} s, alpha {r['alpha_deg']:.1f} deg",
        "",
        f"{'component':<22} {'kind':<11} {'CN_alpha /rad':>13} {'X_cp m':>9}",
    ]
    for c in r["components"]:
        lines.append(f"{c['name']:<22} {c['kind']:<11} {c['cn_alpha']:13.4f} {c['x_cp_m']:9.4f}")
    lines += [
        f"{'total':<22} {'':<11} {r['cn_alpha']:13.4f} {r['x_cp_m']:9.4f}",
        "",
        f"mass {r['mass_kg']:.3f} kg, CG {r['x_cg_m']:.4f} m, "
        f"static margin {r['static_margin_cal']:.3f} cal",
        f"CD0 {r['cd0']:.4f} (friction {r['cd0_parts']['friction']:.4f}, "
        f"pressure {r['cd0_parts']['pressure']:.4f}, base {r['cd0_parts']['base']:.4f}, "
        f"wave {r['cd0_parts']['wave']:.4f}"
        + (
            f"; of these, lugs and buttons {r['cd0_protuberance']:.4f}"
            if r.get("cd0_protuberance")
            else ""
        )
        + f"), Re {r['reynolds_per_m']:.3g} /m",
        "",
        "derivatives (body FRD, moments about the CG, reference S and d):",
    ]
    if r.get("configurations"):
        at = lines.index("derivatives (body FRD, moments about the CG, reference S and d):")
        block = [
            "configurations (a dropped stage's stations from its own fore end):",
            f"{'':<24} {'mass kg':>8} {'CG m':>7} {'CP m':>7} {'SM cal':>7} {'at burnout':>10}",
        ]
        for c in r["configurations"]:
            block.append(
                f"{c['configuration']:<24} {c['mass_kg']:8.3f} {c['x_cg_m']:7.4f} "
                f"{c['x_cp_m']:7.4f} {c['static_margin_cal']:7.3f} "
                f"{c['static_margin_burnout_cal']:10.3f}"
            )
        lines[at:at] = [*block, ""]
    control = r.get("control") or []
    for key, value in r["derivatives"].items():
        if control and key in _CONTROL_KEYS:
            continue  # printed per set below
        lines.append(f"  {key:<14} {value:12.5f} {DERIVATIVE_UNITS.get(key, '')}")
    lines += _control_lines(control)
    for key in ("higher_order", "hinge"):
        block = r.get(key)
        if isinstance(block, dict) and block:
            lines.append(f"{key.replace('_', ' ')}:")
            for k, v in block.items():
                lines.append(f"  {k:<22} {_fmt(v)}")
    if r.get("warnings"):
        lines.append("warnings:")
        lines += [f"  - {w}" for w in r["warnings"]]
    return "\n".join(lines)


_CONTROL_KEYS = ("CN_delta_e", "Cm_delta_e", "CY_delta_r", "Cn_delta_r", "Cl_delta_a")


def _control_lines(control: list[dict]) -> list[str]:
    """Each movable set's control derivatives alone (per rad of de, da, dr on that set)."""
    if not control:
        return []
    lines = ["control derivatives of each movable set alone (arm = (X_cp - X_cg)/d):"]
    for c in control:
        lines.append(
            f"  {c['set']} ({c['control']}, tau {c['tau']:.3f}, arm {c['arm_cal']:+.3f} cal)"
        )
        for key in _CONTROL_KEYS:
            lines.append(f"    {key:<12} {c[key]:12.5f} {DERIVATIVE_UNITS[key]}")
    return lines


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.5g}"
    if isinstance(v, dict):
        return ", ".join(f"{k} {_fmt(x)}" for k, x in v.items())
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)

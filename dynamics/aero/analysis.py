"""One JSON-ready report of an airframe's aerodynamics at a flight condition."""

from __future__ import annotations

from dynamics.aero.controls import (
    all_moving_hinge_arm,
    fin_set_control_derivatives,
    flap_hinge_coefficients,
)
from dynamics.aero.derivatives import aero_derivatives
from dynamics.aero.fins import fin_geometry
from dynamics.aero.nonlinear import (
    alpha_derivatives,
    beta_derivatives,
    fit_normal_force,
    mach_derivatives,
    mixed_alpha_mach,
)
from dynamics.aero.validity import validity_issues
from dynamics.rocket import Airframe

_STATIC = ("CZ_alpha", "CY_beta", "Cm_alpha", "Cn_beta", "Cl_beta")
_DYNAMIC = ("CZ_q", "CY_r", "Cm_q", "Cn_r", "Cl_p")
_CONTROL = ("CN_delta_e", "Cm_delta_e", "CY_delta_r", "Cn_delta_r", "Cl_delta_a")


def _hinge_info(airframe: Airframe) -> list[dict]:
    out = []
    for fin in airframe.fins:
        if not fin.movable:
            continue
        geom = fin_geometry(fin)
        item = {"fin_set": fin.name, "control": fin.control, "tau": geom.tau}
        if fin.control == "all-moving":
            item["hinge_to_cp_m"] = all_moving_hinge_arm(geom, fin.hinge)
        else:
            cha, chd = flap_hinge_coefficients(fin.flap_chord_ratio)
            item["Ch_alpha"] = cha
            item["Ch_delta"] = chd
        out.append(item)
    return out


def _control_by_set(airframe: Airframe, mach: float, x_cg: float) -> list[dict]:
    """Control derivatives of each movable fin set alone (de, da, dr drive one set)."""
    out = []
    for i, fin in enumerate(airframe.fins):
        if not fin.movable:
            continue
        geom = fin_geometry(fin)
        ctrl = fin_set_control_derivatives(airframe, i, mach, x_cg)
        item = {
            "set": fin.name,
            "control": fin.control,
            "tau": geom.tau,
            "x_cp_m": geom.x_cp,
            "arm_cal": (geom.x_cp - x_cg) / airframe.diameter,
        }
        item.update({k: getattr(ctrl, k) for k in _CONTROL})
        out.append(item)
    return out


def analyze_airframe(airframe: Airframe, mach: float, x_cg: float, alpha_rad: float = 0.0) -> dict:
    """Components, totals, derivatives (per rad), higher-order terms, hinge data, fit, warnings.

    ``control`` lists the control derivatives of each movable fin set alone (the sets are
    never summed: the control laws and ``linearize`` drive one set with de, da, dr); the
    flat control keys in ``derivatives`` are the first movable set's, as ``linearize``'s
    default ``--fins``.
    """
    der = aero_derivatives(airframe, mach, x_cg)
    derivs = {k: getattr(der, k) for k in _STATIC + _DYNAMIC}
    derivs["Cl_0"] = der.Cl_0
    control = _control_by_set(airframe, mach, x_cg)
    if control:
        derivs.update({k: control[0][k] for k in _CONTROL})
    fit_hi = min(0.8, airframe.aero.mach_lo - 0.05)
    return {
        "mach": mach,
        "alpha_rad": alpha_rad,
        "components": [
            {"name": c.name, "kind": c.kind, "cn_alpha": c.cn_alpha, "x_cp_m": c.x_cp_m}
            for c in der.components
        ],
        "cn_alpha": der.CN_alpha,
        "x_cp_m": der.X_cp,
        "x_cg_m": x_cg,
        "static_margin_cal": der.static_margin,
        "derivatives": derivs,
        "control": control,
        "higher_order": {
            "alpha": alpha_derivatives(airframe, mach, x_cg, alpha_rad),
            "beta": beta_derivatives(airframe, mach, x_cg, alpha_rad),
            "mach_cn_alpha": mach_derivatives(airframe, mach),
            "d2CN_dalpha_dM": mixed_alpha_mach(airframe, mach, alpha_rad),
        },
        "hinge": _hinge_info(airframe),
        "polynomial_fit": fit_normal_force(airframe, x_cg, mach_range=(0.0, fit_hi)),
        "warnings": [msg for _, msg in validity_issues(airframe, mach, alpha_rad, 0.0)],
    }

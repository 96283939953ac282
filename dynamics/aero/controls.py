"""Fin deflection mixing, control derivatives, TVC derivatives, fin stall and hinge moments.

Sign conventions (conventions page): fin k of a set sits at azimuth
phi_k = roll_offset + 2 pi k / N from body +y toward body +z, its normal is
n_k = (0, -sin phi_k, cos phi_k), and a positive deflection makes the fin's normal force
act along +n_k (toward positive roll). The mix is aileron delta_k = da, elevator
delta_k = -de cos phi_k, rudder delta_k = -dr sin phi_k.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from dynamics.aero.fins import FinGeometry, fin_geometry, slope_table
from dynamics.rocket import Airframe, FinSet


def fin_deflections(fin: FinSet, de: float, da: float, dr: float) -> tuple[float, ...]:
    """Per-fin deflections (rad) of ``fin`` for elevator, aileron and rudder commands (rad)."""
    out = []
    for k in range(fin.count):
        phi = math.radians(fin.roll_offset_deg) + 2.0 * math.pi * k / fin.count
        out.append(da - de * math.cos(phi) - dr * math.sin(phi))
    return tuple(out)


@dataclass(frozen=True)
class ControlDerivatives:
    """Control derivatives per radian of the elevator, aileron and rudder commands.

    Coefficients on S and d; moments about the CG given when they were computed.
    """

    CN_delta_e: float = 0.0
    CZ_delta_e: float = 0.0
    CY_delta_e: float = 0.0
    Cl_delta_e: float = 0.0
    Cm_delta_e: float = 0.0
    Cn_delta_e: float = 0.0
    CY_delta_r: float = 0.0
    CZ_delta_r: float = 0.0
    Cl_delta_r: float = 0.0
    Cm_delta_r: float = 0.0
    Cn_delta_r: float = 0.0
    Cl_delta_a: float = 0.0
    CY_delta_a: float = 0.0
    CZ_delta_a: float = 0.0

    def __add__(self, other: ControlDerivatives) -> ControlDerivatives:
        return ControlDerivatives(
            **{f.name: getattr(self, f.name) + getattr(other, f.name) for f in fields(self)}
        )

    def as_dict(self) -> dict[str, float]:
        """The derivatives by field name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _response(
    geom: FinGeometry, slope: float, dx: float, d: float, weights: tuple[float, ...]
) -> tuple[float, float, float, float, float]:
    """(C_Y, C_Z, C_l, C_m, C_n) per rad of a deflection pattern delta_k = weights[k] * u.

    ``slope`` is tau K_T(B) (C_N_alpha)_1; ``dx`` = X_T - X_cg. A fin force F along n_k
    at (x_cg - X_T, Y_T cos phi, Y_T sin phi) gives F_y = -F sin phi, F_z = F cos phi,
    L = F Y_T, M = dx F cos phi, N = dx F sin phi.
    """
    cy = cz = cl = cm = cn = 0.0
    for phi, wk in zip(geom.azimuths, weights, strict=True):
        f = slope * wk
        c, s = math.cos(phi), math.sin(phi)
        cy -= f * s
        cz += f * c
        cl += f * geom.y_cp / d
        cm += f * c * dx / d
        cn += f * s * dx / d
    return cy, cz, cl, cm, cn


def fin_set_control_derivatives(
    airframe: Airframe, index: int, mach: float, x_cg: float
) -> ControlDerivatives:
    """Control derivatives of fin set ``airframe.fins[index]`` (zero for a fixed set).

    For N >= 3 this gives C_N_delta_e = tau K_T(B) (N/2) (C_N_alpha)_1 (eq 81) and
    C_l_delta_a = N tau K_T(B) (C_N_alpha)_1 Y_T / d (eq 85 with interference and the arm of
    eq 46); the same interference factor is applied to deflection as to incidence.
    """
    fin = airframe.fins[index]
    geom = fin_geometry(fin)
    if not fin.movable:
        return ControlDerivatives()
    ref_area, d = airframe.reference_area, airframe.diameter
    slope = geom.tau * geom.k_tb * slope_table(geom, ref_area, airframe.aero).value(mach)
    dx = geom.x_cp - x_cg
    cos_w = tuple(-math.cos(p) for p in geom.azimuths)
    sin_w = tuple(-math.sin(p) for p in geom.azimuths)
    ones = tuple(1.0 for _ in geom.azimuths)
    ey, ez, el, em, en = _response(geom, slope, dx, d, cos_w)
    ry, rz, rl, rm, rn = _response(geom, slope, dx, d, sin_w)
    ay, az, al, _, _ = _response(geom, slope, dx, d, ones)
    return ControlDerivatives(
        CN_delta_e=-ez,
        CZ_delta_e=ez,
        CY_delta_e=ey,
        Cl_delta_e=el,
        Cm_delta_e=em,
        Cn_delta_e=en,
        CY_delta_r=ry,
        CZ_delta_r=rz,
        Cl_delta_r=rl,
        Cm_delta_r=rm,
        Cn_delta_r=rn,
        Cl_delta_a=al,
        CY_delta_a=ay,
        CZ_delta_a=az,
    )


def control_derivatives(airframe: Airframe, mach: float, x_cg: float) -> ControlDerivatives:
    """Sum of the control derivatives of every movable fin set (each driven by de, da, dr)."""
    total = ControlDerivatives()
    for i in range(len(airframe.fins)):
        total = total + fin_set_control_derivatives(airframe, i, mach, x_cg)
    return total


@dataclass(frozen=True)
class TvcDerivatives:
    """Thrust-vector control derivatives per radian (eqs 90-93 with errata 20)."""

    CZ_delta_Ty: float
    Cm_delta_Ty: float
    CY_delta_Tz: float
    Cn_delta_Tz: float


def tvc_derivatives(
    thrust: float, qbar: float, ref_area: float, diameter: float, arm: float
) -> TvcDerivatives:
    """TVC derivatives for thrust T (N), dynamic pressure (Pa) and arm X_T - X_cg > 0 (m).

    Gimbal delta_T,y gives dF_z = -T delta (nose-down), delta_T,z gives dF_y = +T delta
    (nose-left): C_Z = -T/(q S), C_m = C_Z arm/d, C_Y = T/(q S), C_n = -C_Y arm/d.
    """
    cz = -thrust / (qbar * ref_area)
    cy = thrust / (qbar * ref_area)
    return TvcDerivatives(cz, cz * arm / diameter, cy, -cy * arm / diameter)


def flap_hinge_coefficients(chord_ratio: float) -> tuple[float, float]:
    """Thin-airfoil flap hinge-moment coefficients (C_h_alpha, C_h_delta) per rad.

    Glauert's thin-airfoil loading of a flat plate at incidence alpha,
    gamma = 2 V alpha (1 + cos th)/sin th, and of a plain flap deflected delta
    (hinge at th_h = arccos(2 E - 1), E = c_f/c),
    gamma = 2 V delta [(1 - th_h/pi)(1 + cos th)/sin th
                       + ln|sin((th + th_h)/2) / sin((th - th_h)/2)| / pi],
    integrated over the flap for the moment about the hinge line. C_h is referred to
    q c_f^2 per unit span and is positive trailing edge down (toward increasing delta).
    For E = 1 (hinge at the leading edge) both are -pi/2.
    """
    e = min(max(chord_ratio, 1e-9), 1.0)
    th_h = math.acos(2.0 * e - 1.0)
    xh = 1.0 - e

    def arm(th: float) -> float:  # (x - x_h) dx/dth on a unit chord
        return (0.5 * (1.0 - math.cos(th)) - xh) * 0.5 * math.sin(th)

    def g_alpha(th: float) -> float:
        return 2.0 * (1.0 + math.cos(th)) / math.sin(th) * arm(th)

    def g_delta(th: float) -> float:
        s_minus = math.sin(0.5 * (th - th_h))
        log = math.log(abs(math.sin(0.5 * (th + th_h)) / s_minus)) if s_minus != 0.0 else 0.0
        load = (1.0 - th_h / math.pi) * (1.0 + math.cos(th)) / math.sin(th) + log / math.pi
        return 2.0 * load * arm(th)

    from scipy.integrate import quad  # here: only flap rockets need it, at model build

    lo, hi = th_h, math.pi
    ia = quad(g_alpha, lo, hi, limit=200)[0] if hi > lo else 0.0
    idl = quad(g_delta, lo, hi, limit=200)[0] if hi > lo else 0.0
    return -2.0 * ia / (e * e), -2.0 * idl / (e * e)


def all_moving_hinge_arm(geom: FinGeometry, hinge: float) -> float:
    """Axial distance (m) from the hinge line to the fin CP, positive when the CP is aft.

    The hinge line is spanwise at ``hinge`` x root chord aft of the root leading edge; the
    CP is the fin's own, the quarter-chord point of its mean aerodynamic chord (eq 44).
    """
    return geom.x_cp_le - hinge * geom.root_chord

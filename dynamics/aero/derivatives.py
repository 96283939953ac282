"""Static and dynamic stability derivatives of an airframe at a Mach number and CG station.

Per radian, on S = pi d^2 / 4 and d, rates made dimensionless as p d / (2V). Signs are
the conventions page's table (errata 5, 6, 17, 19): for a stable rocket C_Z_alpha < 0,
C_Y_beta < 0, C_m_alpha < 0, C_n_beta > 0, C_Z_q < 0, C_Y_r > 0, C_m_q = C_n_r < 0,
C_l_p < 0. Rate derivatives C_Z_q, C_Y_r, C_m_q, C_n_r are the fin sets' (section 7.1),
plus the body term (67) on C_m_q and C_n_r when ``body_pitch_damping`` > 0.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dynamics.aero.body import body_components, body_volume
from dynamics.aero.fins import fin_geometry, projection, roll_slope_table, slope_table
from dynamics.rocket import Airframe


@dataclass(frozen=True)
class ComponentSlope:
    """One component's pitch-plane normal-force slope (per rad) and CP station (m)."""

    name: str
    kind: str
    cn_alpha: float
    x_cp_m: float


@dataclass(frozen=True)
class AeroDerivatives:
    """All linear aerodynamic derivatives at (airframe, mach, x_cg)."""

    mach: float
    x_cg: float
    components: tuple[ComponentSlope, ...]
    CN_alpha: float
    X_cp: float
    static_margin: float  # calibres, eq (57)
    CZ_alpha: float
    CY_beta: float
    Cm_alpha: float
    Cn_beta: float
    Cl_beta: float
    Cl_0: float
    Cl_0_by_set: tuple[float, ...]
    CZ_q: float
    CY_r: float
    Cm_q: float
    Cn_r: float
    Cl_p: float
    Cm_q_body: float


def aero_derivatives(airframe: Airframe, mach: float, x_cg: float) -> AeroDerivatives:
    """Derivatives of ``airframe`` at ``mach`` with the CG at station ``x_cg`` (m)."""
    d = airframe.diameter
    ref_area = airframe.reference_area
    opts = airframe.aero
    comps: list[ComponentSlope] = []
    cn = cy = cm = cn_b = cz_q = cy_r = cm_q = cn_r = cl_p = cl_b = 0.0
    for c in body_components(airframe.body, d):
        comps.append(ComponentSlope(c.name, c.kind, c.k_b, c.x_cp))
        dx = (c.x_cp - x_cg) / d
        cn += c.k_b
        cy += c.k_b
        cm -= c.k_b * dx
        cn_b += c.k_b * dx
    cl0_sets = []
    for fin in airframe.fins:
        geom = fin_geometry(fin)
        table = slope_table(geom, ref_area, opts)
        single = table.value(mach)
        pitch, yaw, _ = projection(geom)
        c_pitch = geom.k_tb * pitch * single
        c_yaw = geom.k_tb * yaw * single
        comps.append(ComponentSlope(fin.name, "fins", c_pitch, geom.x_cp))
        dx = (geom.x_cp - x_cg) / d
        cn += c_pitch
        cy += c_yaw
        cm -= c_pitch * dx
        cn_b += c_yaw * dx
        cz_q -= 2.0 * c_pitch * dx  # eq (65)
        cy_r += 2.0 * c_yaw * dx  # errata 6
        cm_q -= 2.0 * c_pitch * dx * dx  # eq (66), errata 6 sign
        cn_r -= 2.0 * c_yaw * dx * dx
        a_f = roll_slope_table(table, opts).value(mach)
        cl_p -= 2.0 * geom.count * a_f * geom.roll_integral / (ref_area * d * d)  # errata 7
        # eq (61) with the FRD (C_Y_beta)_T(B) = -c_yaw
        cl_b += c_yaw * math.sin(math.radians(fin.dihedral_deg)) * geom.y_cp / d
        cl0_sets.append(
            geom.count * geom.k_tb * single * math.radians(fin.cant_deg) * geom.y_cp / d
        )
    cm_q_body = 0.0
    if opts.body_pitch_damping > 0.0:
        cm_q_body = -opts.body_pitch_damping * body_volume(airframe.body) / (ref_area * d)
    x_cp = sum(c.cn_alpha * c.x_cp_m for c in comps) / cn if cn != 0.0 else 0.0
    return AeroDerivatives(
        mach=mach,
        x_cg=x_cg,
        components=tuple(comps),
        CN_alpha=cn,
        X_cp=x_cp,
        static_margin=(x_cp - x_cg) / d,
        CZ_alpha=-cn,
        CY_beta=-cy,
        Cm_alpha=cm,
        Cn_beta=cn_b,
        Cl_beta=cl_b,
        Cl_0=sum(cl0_sets),
        Cl_0_by_set=tuple(cl0_sets),
        CZ_q=cz_q,
        CY_r=cy_r,
        Cm_q=cm_q + cm_q_body,
        Cn_r=cn_r + cm_q_body,
        Cl_p=cl_p,
        Cm_q_body=cm_q_body,
    )

"""Nonlinear terms: derivatives up to third order in alpha, beta and Mach, vortex lift, fits.

Derivatives are exact (analytic), carried by truncated Taylor arithmetic (``Jet``)
through the same expressions the model evaluates: sin-alpha retention on the body
(eqs 94-98), the per-fin local incidence asin(cos phi_k sin alpha) with the fin-stall
saturation, vortex lift (eqs 107-108), and the fin slope's Mach dependence of whichever
form is in use (eqs 47-48, 100-105 for "global-beta", Diederich's otherwise, and the
transonic blend inside mach_lo..mach_hi, errata 10).

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math

import numpy as np

from dynamics.aero.body import body_components, body_planform
from dynamics.aero.fins import (
    SlopeTable,
    fin_geometry,
    hermite,
    slope_table,
    subsonic_slope_formula,
    supersonic_slope_formula,
)
from dynamics.aero.model import AeroModel
from dynamics.rocket import Airframe


class Jet:
    """A value with its first three derivatives, as Taylor coefficients c0..c3."""

    __slots__ = ("c",)

    def __init__(self, c0: float, c1: float = 0.0, c2: float = 0.0, c3: float = 0.0):
        self.c = (float(c0), float(c1), float(c2), float(c3))

    @classmethod
    def variable(cls, x: float) -> Jet:
        """The jet of the independent variable at ``x`` (derivative 1)."""
        return cls(x, 1.0)

    def derivatives(self) -> tuple[float, float, float, float]:
        """(f, f', f'', f''')."""
        a = self.c
        return a[0], a[1], 2.0 * a[2], 6.0 * a[3]

    @staticmethod
    def _lift(x) -> Jet:
        return x if isinstance(x, Jet) else Jet(x)

    def __add__(self, o):
        o = Jet._lift(o)
        return Jet(*(a + b for a, b in zip(self.c, o.c, strict=True)))

    __radd__ = __add__

    def __neg__(self):
        return Jet(*(-a for a in self.c))

    def __sub__(self, o):
        return self + (-Jet._lift(o))

    def __rsub__(self, o):
        return Jet._lift(o) + (-self)

    def __mul__(self, o):
        if not isinstance(o, Jet):
            return Jet(*(a * o for a in self.c))
        a, b = self.c, o.c
        return Jet(
            a[0] * b[0],
            a[0] * b[1] + a[1] * b[0],
            a[0] * b[2] + a[1] * b[1] + a[2] * b[0],
            a[0] * b[3] + a[1] * b[2] + a[2] * b[1] + a[3] * b[0],
        )

    __rmul__ = __mul__

    def reciprocal(self) -> Jet:
        """1 / self, as a jet."""
        x = self.c[0]
        return self.compose(1.0 / x, -1.0 / x**2, 2.0 / x**3, -6.0 / x**4)

    def __truediv__(self, o):
        if not isinstance(o, Jet):
            return self * (1.0 / o)
        return self * o.reciprocal()

    def __rtruediv__(self, o):
        return self.reciprocal() * o

    def compose(self, g0: float, g1: float, g2: float, g3: float) -> Jet:
        """g(self) from g and its derivatives at self's value."""
        _, c1, c2, c3 = self.c
        return Jet(
            g0,
            g1 * c1,
            g1 * c2 + 0.5 * g2 * c1 * c1,
            g1 * c3 + g2 * c1 * c2 + g3 * c1**3 / 6.0,
        )


def jsqrt(x):
    """sqrt for floats and jets."""
    if not isinstance(x, Jet):
        return math.sqrt(x)
    v = x.c[0]
    r = math.sqrt(v)
    return x.compose(r, 0.5 / r, -0.25 / (r * v), 0.375 / (r * v * v))


def jsin(x: Jet) -> Jet:
    """sin of a jet."""
    s, c = math.sin(x.c[0]), math.cos(x.c[0])
    return x.compose(s, c, -s, -c)


def jcos(x: Jet) -> Jet:
    """cos of a jet."""
    s, c = math.sin(x.c[0]), math.cos(x.c[0])
    return x.compose(c, -s, -c, s)


def jasin(x: Jet) -> Jet:
    """asin of a jet."""
    v = x.c[0]
    k = 1.0 - v * v
    return x.compose(math.asin(v), k**-0.5, v * k**-1.5, (1.0 + 2.0 * v * v) * k**-2.5)


def jtanh(x: Jet) -> Jet:
    """tanh of a jet."""
    t = math.tanh(x.c[0])
    g1 = 1.0 - t * t
    return x.compose(t, g1, -2.0 * t * g1, -2.0 * g1 * (1.0 - 3.0 * t * t))


def slope_mach_derivatives(table: SlopeTable, mach: float) -> tuple[float, float, float, float]:
    """(C_N_alpha)_1 and its first three Mach derivatives at ``mach`` (form in use)."""
    m = Jet.variable(mach)
    if mach < table.mach_lo:
        j = subsonic_slope_formula(table.geom, m, table.ref_area, table.form, sqrt=jsqrt)
    elif mach > table.mach_hi:
        j = supersonic_slope_formula(table.geom, m, table.ref_area, sqrt=jsqrt)
    else:
        w = table.mach_hi - table.mach_lo
        t = (m - table.mach_lo) / w
        j = hermite(t, table.lo_value, table.lo_slope, table.hi_value, table.hi_slope, w)
    return j.derivatives()


class _Pieces:
    """Per-component constants of the static coefficients, as the model evaluates them."""

    def __init__(self, airframe: Airframe):
        opts = airframe.aero
        self.d = airframe.diameter
        self.s = airframe.reference_area
        self.body = [(c.k_b, c.x_cp) for c in body_components(airframe.body, self.d)]
        area, x = body_planform(airframe.body)
        self.kv = opts.vortex_lift * area / self.s
        self.kv_x = x
        self.stall = math.radians(opts.fin_stall_deg)
        self.fins = []
        for fin in airframe.fins:
            geom = fin_geometry(fin)
            self.fins.append((geom, slope_table(geom, self.s, opts), math.radians(fin.cant_deg)))

    def fin_shape(self, geom, cant: float, ang: Jet, pitch: bool) -> Jet:
        """G(angle) with C = K_T(B) (C_N_alpha)_1 G: the set's coefficient per unit slope.

        Pitch: C_N from alpha; yaw: -C_Y from beta (both are odd, equal for N >= 3).
        """
        sa = jsin(ang)
        total = Jet(0.0)
        for phi in geom.azimuths:
            proj = math.cos(phi) if pitch else math.sin(phi)
            sign = -1.0 if pitch else 1.0
            inc = jasin(sa * proj) * (-sign) + cant * sign
            total = total + jtanh(inc / self.stall) * (self.stall * proj)
        return total * (-sign)  # pitch: C_N = -sum c tanh(...); yaw: -C_Y = +sum s tanh(...)

    def coefficients(self, ang: float, mach: float, x_cg: float, pitch: bool):
        """(C_N, C_m) in alpha (pitch) or (-C_Y, -C_n) in beta (yaw) as jets in the angle."""
        a = Jet.variable(ang)
        sa, ca = jsin(a), jcos(a)
        force = Jet(0.0)
        moment = Jet(0.0)
        for k_b, x in self.body:
            f = sa * k_b
            force = force + f
            moment = moment + f * ((x_cg - x) / self.d)
        if self.kv > 0.0:
            sign = 1.0 if ang >= 0.0 else -1.0
            f = sa * sa * ca * (self.kv * sign)  # eq (107), odd in the angle
            force = force + f
            moment = moment + f * ((x_cg - self.kv_x) / self.d)
        for geom, table, cant in self.fins:
            kf = geom.k_tb * table.value(mach)
            f = self.fin_shape(geom, cant, a, pitch) * kf
            force = force + f
            moment = moment + f * ((x_cg - geom.x_cp) / self.d)
        return force, moment


def alpha_derivatives(airframe: Airframe, mach: float, x_cg: float, alpha: float) -> dict:
    """C_N, C_m (pitch, about ``x_cg``) and their alpha derivatives 1..3 at ``alpha`` (rad).

    Returns {"CN": [value, d1, d2, d3], "Cm": [...]} per rad^k.
    """
    cn, cm = _Pieces(airframe).coefficients(alpha, mach, x_cg, pitch=True)
    return {"CN": list(cn.derivatives()), "Cm": list(cm.derivatives())}


def beta_derivatives(airframe: Airframe, mach: float, x_cg: float, beta: float) -> dict:
    """C_Y, C_n and their beta derivatives 1..3 at ``beta`` (rad): {"CY": [...], "Cn": [...]}."""
    ny, nn = _Pieces(airframe).coefficients(beta, mach, x_cg, pitch=False)
    return {"CY": [-x for x in ny.derivatives()], "Cn": [-x for x in nn.derivatives()]}


def mach_derivatives(airframe: Airframe, mach: float) -> list[float]:
    """Total C_N_alpha (per rad, at alpha = 0) and its Mach derivatives 1..3.

    Slender-body K_B does not depend on Mach; the fins' slope does.
    """
    pieces = _Pieces(airframe)
    total = [sum(k for k, _ in pieces.body), 0.0, 0.0, 0.0]
    for geom, table, _ in pieces.fins:
        proj = sum(math.cos(p) ** 2 for p in geom.azimuths)
        for i, v in enumerate(slope_mach_derivatives(table, mach)):
            total[i] += geom.k_tb * proj * v
    return total


def mixed_alpha_mach(airframe: Airframe, mach: float, alpha: float) -> float:
    """d^2 C_N / (d alpha d M) at (alpha, mach), eq (106) for the model's fin law."""
    pieces = _Pieces(airframe)
    a = Jet.variable(alpha)
    total = 0.0
    for geom, table, cant in pieces.fins:
        dslope = slope_mach_derivatives(table, mach)[1]
        total += geom.k_tb * dslope * pieces.fin_shape(geom, cant, a, True).c[1]
    return total


def vortex_lift(airframe: Airframe, alpha: float) -> tuple[float, float]:
    """Vortex-lift C_N and dC_N/dalpha (eqs 107-108) with K_v = ``aero.vortex_lift``."""
    area, _ = body_planform(airframe.body)
    k = airframe.aero.vortex_lift * area / airframe.reference_area
    s, c = math.sin(alpha), math.cos(alpha)
    sign = 1.0 if alpha >= 0.0 else -1.0
    return k * sign * s * s * c, k * sign * (2.0 * s * c * c - s**3)


def fit_normal_force(
    airframe: Airframe,
    x_cg: float,
    alpha_max: float = math.radians(10.0),
    mach_range: tuple[float, float] = (0.0, 0.8),
    alpha_degree: int = 3,
    mach_degree: int = 3,
    n_alpha: int = 21,
    n_mach: int = 17,
) -> dict:
    """Least-squares fit C_N(alpha, M) = sum_k a_k(M) alpha^k, a_k = sum_j b_kj M^j (109-110).

    The grid samples ``AeroModel.loads`` (no rates, no deflection). Returns a plain dict:
    ``b`` is b[k][j] (alpha in rad), with the ranges and the rms/max residuals.
    """
    model = AeroModel(airframe)
    zeros = (0.0,) * model.n_fins
    alphas = np.linspace(-alpha_max, alpha_max, n_alpha)
    machs = np.linspace(mach_range[0], mach_range[1], n_mach)
    rows, vals = [], []
    speed, rho = 100.0, 1.0
    qs = 0.5 * rho * speed**2 * airframe.reference_area
    for m in machs:
        for a in alphas:
            fz = model.loads(
                speed * math.cos(a),
                0.0,
                speed * math.sin(a),
                0.0,
                0.0,
                0.0,
                rho,
                float(m),
                x_cg,
                0.0,
                zeros,
            )[2]
            vals.append(-fz / qs)
            powers = range(mach_degree + 1)
            rows.append([a**k * m**j for k in range(alpha_degree + 1) for j in powers])
    mat = np.array(rows)
    y = np.array(vals)
    coef, *_ = np.linalg.lstsq(mat, y, rcond=None)
    resid = mat @ coef - y
    b = coef.reshape(alpha_degree + 1, mach_degree + 1)
    return {
        "model": "CN = sum_k sum_j b[k][j] alpha^k M^j, alpha in rad",
        "alpha_range_rad": [-alpha_max, alpha_max],
        "mach_range": [float(mach_range[0]), float(mach_range[1])],
        "b": [[float(x) for x in row] for row in b],
        "rms_residual": float(np.sqrt(np.mean(resid**2))),
        "max_residual": float(np.max(np.abs(resid))),
    }

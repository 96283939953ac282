"""Trapezoidal fin sets: planform integrals, normal-force slope, projection, interference, CP.

Single-fin slope (C_N_alpha)_1 is per radian, referred to the body reference area S:
Diederich's form (errata 7a, the default) or the text's eq (32) with a global 1/beta
("global-beta"); above ``mach_hi`` the supersonic eq (41) with a finite-span and a sweep
correction; between ``mach_lo`` and ``mach_hi`` a cubic Hermite blend of the two values
and slopes frozen at the ends (errata 10), so that neither formula is evaluated out of
range and the slope is C1 in Mach.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from dynamics.rocket import AeroOptions, FinSet


@dataclass(frozen=True)
class FinGeometry:
    """Derived geometry of one fin set (all fins identical). Lengths in m, areas in m^2.

    Integrals are appendix A's (161)-(164); ``roll_integral`` is errata 7's
    integral of c(y) (r_t + y)^2 dy. ``x_cp_le`` is eq (44) (from the root leading edge),
    ``x_cp`` eq (45) (station), ``y_cp`` eq (46) (distance from the body axis).
    """

    count: int
    root_chord: float
    tip_chord: float
    span: float
    sweep_length: float
    body_radius: float
    chord_slope: float  # m of eq (30)
    area: float  # (161)
    int_yc: float  # (162)
    int_y2c: float  # (163)
    int_c2: float  # (164)
    roll_integral: float
    aspect_ratio: float  # (33)
    tan_le: float
    tan_mid: float
    cos_mid: float
    mac: float  # mean aerodynamic chord, integral c^2 dy / A_f
    x_cp_le: float
    x_cp: float
    y_cp: float
    k_tb: float  # (37)
    azimuths: tuple[float, ...]  # rad, from body +y toward body +z
    thickness_ratio: float  # thickness / mean aerodynamic chord
    tau: float  # control effectiveness: 1 all-moving, eq (80)/errata 8 for a flap, 0 fixed


def flap_effectiveness(chord_ratio: float) -> float:
    """Thin-airfoil flap effectiveness tau = 1 - (theta_f - sin theta_f)/pi (errata 8)."""
    e = min(max(chord_ratio, 0.0), 1.0)
    th = math.acos(2.0 * e - 1.0)
    return 1.0 - (th - math.sin(th)) / math.pi


def fin_geometry(fin: FinSet) -> FinGeometry:
    """Planform integrals, sweep, CP and interference of ``fin``."""
    cr, ct, s, rt = fin.root_chord, fin.tip_chord, fin.span, fin.body_radius
    m = (ct - cr) / s
    area = cr * s + m * s * s / 2.0
    int_yc = cr * s**2 / 2.0 + m * s**3 / 3.0
    int_y2c = cr * s**3 / 3.0 + m * s**4 / 4.0
    int_c2 = cr * cr * s + cr * m * s * s + m * m * s**3 / 3.0
    # errata 7 closed form of integral c(y) (r_t + y)^2 dy
    roll_integral = rt * rt * area + 2.0 * rt * int_yc + int_y2c
    tan_le = fin.sweep_length / s
    tan_mid = (fin.sweep_length + 0.5 * ct - 0.5 * cr) / s
    x_cp_le = (tan_le * int_yc + 0.25 * int_c2) / area  # eq (44)
    if fin.control == "all-moving":
        tau = 1.0
    elif fin.control == "flap":
        tau = flap_effectiveness(fin.flap_chord_ratio)
    else:
        tau = 0.0
    mac = int_c2 / area
    return FinGeometry(
        count=fin.count,
        root_chord=cr,
        tip_chord=ct,
        span=s,
        sweep_length=fin.sweep_length,
        body_radius=rt,
        chord_slope=m,
        area=area,
        int_yc=int_yc,
        int_y2c=int_y2c,
        int_c2=int_c2,
        roll_integral=roll_integral,
        aspect_ratio=2.0 * s * s / area,
        tan_le=tan_le,
        tan_mid=tan_mid,
        cos_mid=1.0 / math.sqrt(1.0 + tan_mid * tan_mid),
        mac=mac,
        x_cp_le=x_cp_le,
        x_cp=fin.position + x_cp_le,
        y_cp=rt + int_yc / area,
        k_tb=1.0 + rt / (s + rt),
        azimuths=tuple(
            math.radians(fin.roll_offset_deg) + 2.0 * math.pi * k / fin.count
            for k in range(fin.count)
        ),
        thickness_ratio=fin.thickness / mac,
        tau=tau,
    )


def projection(geom: FinGeometry) -> tuple[float, float, float]:
    """Sums over the fins of cos^2 phi_k (pitch), sin^2 phi_k (yaw), sin phi_k cos phi_k.

    Eq (34) written for FRD azimuths measured from +y: the pitch-plane normal force of
    the set is (C_N_alpha)_1 times the first sum, its side force from sideslip the second.
    For N >= 3 equally spaced fins the first two are N/2 and the third 0 (eq 35).
    """
    cc = sum(math.cos(p) ** 2 for p in geom.azimuths)
    ss = sum(math.sin(p) ** 2 for p in geom.azimuths)
    sc = sum(math.sin(p) * math.cos(p) for p in geom.azimuths)
    return cc, ss, sc


# --- slope formulas, generic in the number type (float, or a Taylor jet with its sqrt) ---


def subsonic_slope_formula(
    geom: FinGeometry, mach, ref_area: float, form: str, sqrt: Callable = math.sqrt
):
    """Subsonic (C_N_alpha)_1 per rad: Diederich (errata 7a) or the text's (32)."""
    ar = geom.aspect_ratio
    k = 2.0 * math.pi * ar * geom.area / ref_area
    beta = sqrt(1.0 - mach * mach)
    if form == "global-beta":
        x = ar / geom.cos_mid
        return k / (beta * (2.0 + math.sqrt(4.0 + x * x)))
    x = beta * (ar / geom.cos_mid)
    return k / (2.0 + sqrt(4.0 + x * x))


def supersonic_slope_formula(geom: FinGeometry, mach, ref_area: float, sqrt: Callable = math.sqrt):
    """Supersonic (C_N_alpha)_1 per rad, eq (41) with finite-span and sweep corrections.

    4/beta (1 - 1/(2 beta AR)) is Ackeret's slope with the tip-Mach-cone loss of a finite
    fin (errata 10). It is used in the rational form 4 AR / (beta AR + 1/2), equal to it to
    first order in 1/(beta AR) but positive for every beta AR. The sweep factor
    eta = cos(mid-chord sweep) keeps only the flow normal to the mid-chord line.
    """
    ar = geom.aspect_ratio
    beta = sqrt(mach * mach - 1.0)
    return (geom.area / ref_area) * geom.cos_mid * 4.0 * ar / (beta * ar + 0.5)


def subsonic_slope_dmach(geom: FinGeometry, mach: float, ref_area: float, form: str) -> float:
    """d(C_N_alpha)_1/dM of the subsonic form in use (eqs 47-48 for "global-beta")."""
    ar = geom.aspect_ratio
    k = 2.0 * math.pi * ar * geom.area / ref_area
    beta2 = 1.0 - mach * mach
    x2 = (ar / geom.cos_mid) ** 2
    if form == "global-beta":
        return k / (2.0 + math.sqrt(4.0 + x2)) * mach / beta2**1.5  # eq (103)
    root = math.sqrt(4.0 + x2 * beta2)
    return k * x2 * mach / (root * (2.0 + root) ** 2)


def supersonic_slope_dmach(geom: FinGeometry, mach: float, ref_area: float) -> float:
    """d(C_N_alpha)_1/dM of ``supersonic_slope_formula``."""
    ar = geom.aspect_ratio
    beta = math.sqrt(mach * mach - 1.0)
    c = (geom.area / ref_area) * geom.cos_mid * 4.0 * ar
    return -c * ar * (mach / beta) / (beta * ar + 0.5) ** 2


def hermite(t, p0: float, m0: float, p1: float, m1: float, width: float):
    """Cubic Hermite on t in [0, 1]: values p0, p1 and slopes m0, m1 per unit of x = t*width."""
    t2 = t * t
    t3 = t2 * t
    return (
        (2.0 * t3 - 3.0 * t2 + 1.0) * p0
        + (t3 - 2.0 * t2 + t) * (width * m0)
        + (3.0 * t2 - 2.0 * t3) * p1
        + (t3 - t2) * (width * m1)
    )


def hermite_dt(t: float, p0: float, m0: float, p1: float, m1: float, width: float) -> float:
    """d/dt of ``hermite``."""
    t2 = t * t
    return (
        (6.0 * t2 - 6.0 * t) * p0
        + (3.0 * t2 - 4.0 * t + 1.0) * (width * m0)
        + (6.0 * t - 6.0 * t2) * p1
        + (3.0 * t2 - 2.0 * t) * (width * m1)
    )


@dataclass(frozen=True)
class SlopeTable:
    """Precomputed constants to evaluate a fin set's (C_N_alpha)_1(M) with scalar math."""

    geom: FinGeometry
    ref_area: float
    form: str
    mach_lo: float
    mach_hi: float
    lo_value: float
    lo_slope: float
    hi_value: float
    hi_slope: float

    def value(self, mach: float) -> float:
        """(C_N_alpha)_1 per rad at ``mach`` (no interference, no projection)."""
        if mach < self.mach_lo:
            return subsonic_slope_formula(self.geom, max(mach, 0.0), self.ref_area, self.form)
        if mach > self.mach_hi:
            return supersonic_slope_formula(self.geom, mach, self.ref_area)
        w = self.mach_hi - self.mach_lo
        t = (mach - self.mach_lo) / w
        return hermite(t, self.lo_value, self.lo_slope, self.hi_value, self.hi_slope, w)

    def dmach(self, mach: float) -> float:
        """d(C_N_alpha)_1/dM at ``mach``, of the formula or blend in use there."""
        if mach < self.mach_lo:
            return subsonic_slope_dmach(self.geom, max(mach, 0.0), self.ref_area, self.form)
        if mach > self.mach_hi:
            return supersonic_slope_dmach(self.geom, mach, self.ref_area)
        w = self.mach_hi - self.mach_lo
        t = (mach - self.mach_lo) / w
        return hermite_dt(t, self.lo_value, self.lo_slope, self.hi_value, self.hi_slope, w) / w


def slope_table(geom: FinGeometry, ref_area: float, options: AeroOptions) -> SlopeTable:
    """Freeze the blend end values of the single-fin slope for ``options``."""
    form = options.fin_slope
    if form not in ("diederich", "global-beta"):
        raise ValueError(f"unknown fin_slope {form!r}")
    lo, hi = options.mach_lo, options.mach_hi
    return SlopeTable(
        geom=geom,
        ref_area=ref_area,
        form=form,
        mach_lo=lo,
        mach_hi=hi,
        lo_value=subsonic_slope_formula(geom, lo, ref_area, form),
        lo_slope=subsonic_slope_dmach(geom, lo, ref_area, form),
        hi_value=supersonic_slope_formula(geom, hi, ref_area),
        hi_slope=supersonic_slope_dmach(geom, hi, ref_area),
    )


def fin_slope(fin: FinSet, mach: float, ref_area: float, options: AeroOptions) -> float:
    """Single-fin (C_N_alpha)_1 per rad at ``mach``, referred to ``ref_area``."""
    return slope_table(fin_geometry(fin), ref_area, options).value(mach)


def fin_set_cn_alpha(fin: FinSet, mach: float, ref_area: float, options: AeroOptions) -> float:
    """Pitch-plane slope of the set with interference, K_T(B) sum cos^2 phi_k (C_N_alpha)_1.

    Eq (38) with the projection (34) taken from the actual azimuths (N/2 for N >= 3).
    """
    geom = fin_geometry(fin)
    return geom.k_tb * projection(geom)[0] * slope_table(geom, ref_area, options).value(mach)


@dataclass(frozen=True)
class RollSlopeTable:
    """Constants for the strip slope a_f (per rad, on the fin's own planform) of roll damping.

    "finite-span": a_f = (C_N_alpha)_1 S / A_f (errata 7); "2d": 2 pi / beta subsonic,
    4 / sqrt(M^2 - 1) supersonic, Hermite-blended between ``mach_lo`` and ``mach_hi``.
    """

    slope: SlopeTable
    mode: str
    lo_value: float
    lo_slope: float
    hi_value: float
    hi_slope: float

    def value(self, mach: float) -> float:
        """The roll-damping slope at ``mach``."""
        st = self.slope
        if self.mode == "finite-span":
            return st.value(mach) * st.ref_area / st.geom.area
        if mach < st.mach_lo:
            return 2.0 * math.pi / math.sqrt(1.0 - max(mach, 0.0) ** 2)
        if mach > st.mach_hi:
            return 4.0 / math.sqrt(mach * mach - 1.0)
        w = st.mach_hi - st.mach_lo
        t = (mach - st.mach_lo) / w
        return hermite(t, self.lo_value, self.lo_slope, self.hi_value, self.hi_slope, w)


def roll_slope_table(slope: SlopeTable, options: AeroOptions) -> RollSlopeTable:
    """Freeze the constants of the roll-damping strip slope for ``options``."""
    mode = options.roll_damping_slope
    if mode not in ("finite-span", "2d"):
        raise ValueError(f"unknown roll_damping_slope {mode!r}")
    lo, hi = slope.mach_lo, slope.mach_hi
    b_lo = math.sqrt(1.0 - lo * lo)
    b_hi = math.sqrt(hi * hi - 1.0)
    return RollSlopeTable(
        slope=slope,
        mode=mode,
        lo_value=2.0 * math.pi / b_lo,
        lo_slope=2.0 * math.pi * lo / b_lo**3,
        hi_value=4.0 / b_hi,
        hi_slope=-4.0 * hi / b_hi**3,
    )

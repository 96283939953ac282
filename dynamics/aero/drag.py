"""Zero-lift drag coefficient C_D0 by component buildup, referenced to S = pi d^2 / 4.

The buildup follows the model-rocket method of Barrowman (1967) as extended in the
OpenRocket technical documentation (Niskanen, 2009):

* Skin friction. Turbulent flat plate ``Cf = 1 / (1.50 ln Re - 5.6)^2``, held at its
  Re = 1e4 value (0.0148) below that as a laminar/transition floor; a roughness limit
  ``Cf = 0.032 (k/L)^0.2`` (k = ``AeroOptions.roughness``) wins whenever it is larger; a
  compressibility factor ``(1 + 0.15 M^2)^-0.58`` on the smooth value and
  ``1 / (1 + 0.18 M^2)`` on the rough value, used at every Mach number so that C_D0 has
  no jump at M = 1. The body uses Re on its whole length and the wetted area of its
  surface of revolution times ``1 + 1/(2 f_B)`` (f_B = L/d); each fin set uses Re on its
  mean aerodynamic chord c and its wetted area (2 planforms per fin) times ``1 + 2 t/c``.
* Pressure. Nose (and shoulder) forebody pressure drag ``0.8 sin^2(phi_j)`` at low
  speed, phi_j the surface angle at the joint (zero for tangent shapes); a body with
  no nose (a booster flying alone) has its flat fore face as a forebody at 90 deg. Fin leading
  edge by profile on the fins' frontal area, times cos^2 of the leading-edge sweep:
  square ``0.85 q0/q`` (flat face, q0 the stagnation pressure rise, isentropic below
  M 1 and behind a normal shock above); rounded the same times a weight rising from
  0.05 (M <= 0.5) to 0.78 (M >= 1; a Newtonian half-cylinder against a flat face);
  airfoil none. Fin trailing edge: square the base coefficient, rounded half of it,
  airfoil none. Boattail: the base coefficient times 1, ``(3 - g)/2`` or 0 for a
  length-to-diameter-change ratio g below 1, between 1 and 3, above 3, on the annulus.
* Base. ``-Cpb = 0.12 + 0.13 M^2`` below M 1 and ``0.25 / M`` above, on the aft base
  area; power on, the nozzle exit area is taken off that area.
* Wave. The Mach rise of the forebody pressure drag: a power law in M from the low-speed
  value to the sonic value (cone ``sin phi``, Barrowman; ogive-like shapes
  ``0.88 / (f + 1)^2.22``, Barrowman eq 4-43; f the nose fineness) with the sonic slope
  ``4/(gamma + 1) (1 - C/2)`` (power-law exponent capped at 60); supersonic
  ``2.1 sin^2 phi + 0.5 sin phi / sqrt(M^2 - 1)``
  (phi the equivalent cone half-angle) times a shape factor, from M 1.5; a cubic
  Hermite between M 1 and 1.5 (C1 throughout; the forebody peaks near M 1.2). Airfoil
  fins add the thin-airfoil thickness wave drag
  ``(16/3) (t/c)^2 / sqrt(M^2 - 1)`` (biconvex) from M 1.5, faded in from M 0.8.
  The wave part is the rise only, so ``pressure`` keeps the low-speed forebody value.

* Protuberances (drag only, no normal force, as in OpenRocket). A launch lug is a short
  tube: pressure drag ``0.7 (0.85 q0/q - Cpb)`` on the annulus its wall shows to the flow
  (OpenRocket's ``TubeCalc``: 70 % of a flat face's stagnation plus base pressure), skin
  friction on its outer surface (pi D_o L, with the body's Cf), and the pipe flow through
  it: Darcy ``f L / d_i`` on the bore area, f by Swamee-Jain from the bore Reynolds number
  (held at >= 5000, the fit's range) and the roughness. A rail button is a bluff body: a
  circular cylinder in cross flow (C_D against Mach, Gowen and Perkins, NACA TN 2960,
  fig 7) on its side profile, flown at the mean speed over its height in the body's
  turbulent boundary layer (thickness ``0.37 x / Re_x^0.2`` at its station x, the profile
  taken linear), so ``C_D = C_D,cyl(r M) r^2`` with r the mean-speed ratio. OpenRocket
  multiplies that again by its stagnation factor (0.85 at low speed); we do not, the
  cylinder's C_D being already referred to the free-stream dynamic pressure. The lug's
  friction and bore flow are in ``friction``, its face and the buttons in ``pressure``;
  ``protuberance`` is their sum (informational, like ``fin_thickness``).

The parts add up exactly: ``cd0 = friction + pressure + base + wave``. ``fin_thickness``
is the share of ``friction`` due to the fin thickness correction (already inside
``friction``; informational). In table mode (``AeroOptions.drag == "table"``) ``cd0`` is
the user's table, linearly interpolated in Mach and clamped at its ends, for power on
and off alike, and every part is zero (``source == "table"``).

Validity: Mach 0 to 3 (the precomputed table clamps beyond); shape factors of the
non-conical noses are approximate (the von Karman ogive lowest, as the minimum wave
drag shape for a given length and base). Interference and excrescence drag, and fin
wave drag of square and rounded fins beyond their edge drag, are not modelled.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import functools
import math
from bisect import bisect_right
from dataclasses import dataclass

from dynamics.aero.body import section_radius
from dynamics.rocket import Airframe, BodySection, FinSet

GAMMA_AIR = 1.4
MACH_MAX = 3.0
RE_FLOOR = 1.0e4  # below this the turbulent fit is held constant (laminar/transition floor)
_M_SUPERSONIC = 1.5  # forebody supersonic formula used from here on
_M_AIRFOIL_WAVE = 1.5  # thin-airfoil wave drag used from here on
_M_AIRFOIL_ONSET = 0.8
_QUAD_POINTS = 400  # frustum panels per body section for the wetted area

# Nose shape -> (sonic-value family, supersonic factor on the equivalent cone).
_NOSE_CLASS = {
    "cone": ("cone", 1.0),
    "power": ("cone", 1.0),
    "elliptical": ("cone", 1.0),
    "ogive": ("ogive", 0.9),
    "parabolic": ("ogive", 0.9),
    "haack": ("ogive", 0.85),
    "vonkarman": ("ogive", 0.85),
}


@dataclass(frozen=True)
class DragBreakdown:
    """C_D0 and its parts: ``cd0 = friction + pressure + base + wave`` (buildup mode).

    ``fin_thickness`` is the part of ``friction`` from the fin thickness correction and is
    NOT added again. In table mode every part is 0 and ``source`` is ``"table"``.
    """

    cd0: float
    friction: float
    pressure: float
    base: float
    wave: float
    fin_thickness: float = 0.0
    source: str = "buildup"
    protuberance: float = 0.0


# --------------------------------------------------------------------- flow functions


def skin_friction_coefficient(reynolds: float, mach: float, roughness_ratio: float) -> float:
    """Flat-plate skin-friction coefficient at ``reynolds`` on the plate length.

    ``roughness_ratio`` is roughness height over that length (0: hydraulically smooth).
    """
    re = max(reynolds, RE_FLOOR)
    m2 = mach * mach
    cf = (1.0 / (1.50 * math.log(re) - 5.6) ** 2) * (1.0 + 0.15 * m2) ** -0.58
    if roughness_ratio > 0.0:
        cf_rough = 0.032 * roughness_ratio**0.2 / (1.0 + 0.18 * m2)
        if cf_rough > cf:
            return cf_rough
    return cf


def stagnation_pressure_ratio(mach: float) -> float:
    """(p0 - p) / q: isentropic below M 1, behind a normal shock (Rayleigh pitot) above."""
    m2 = mach * mach
    if m2 < 1e-8:
        return 1.0 + 0.25 * m2  # series limit, avoids 0/0
    g = GAMMA_AIR
    if mach <= 1.0:
        p0_p = (1.0 + 0.5 * (g - 1.0) * m2) ** (g / (g - 1.0))
    else:
        p0_p = (0.5 * (g + 1.0) * m2) ** (g / (g - 1.0)) * (
            (g + 1.0) / (2.0 * g * m2 - (g - 1.0))
        ) ** (1.0 / (g - 1.0))
    return (p0_p - 1.0) / (0.5 * g * m2)


def base_pressure_coefficient(mach: float) -> float:
    """-Cpb of a blunt base, power off: 0.12 + 0.13 M^2 below M 1, 0.25 / M above."""
    if mach < 1.0:
        return 0.12 + 0.13 * mach * mach
    return 0.25 / mach


# A circular cylinder in cross flow, C_D on its frontal area against Mach: Gowen and
# Perkins, NACA TN 2960 (1953), fig 7, as OpenRocket transcribes it (RailButtonCalc).
_CYLINDER_MACH = (0.0, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 1.0, 1.6, 2.0, 2.8, 100.0)
_CYLINDER_CD = (1.2, 1.22, 1.25, 1.3, 1.4, 1.5, 1.6, 2.1, 1.5, 1.45, 1.33, 1.33)
PIPE_RE_FLOOR = 5000.0  # Swamee-Jain's fit holds from here up; the bore Re is held above it
LUG_FACE_FACTOR = 0.7  # OpenRocket's share of a flat face's stagnation + base pressure


def cylinder_cd(mach: float) -> float:
    """C_D of a circular cylinder in cross flow on its frontal area (Gowen and Perkins)."""
    if mach >= _CYLINDER_MACH[-1]:
        return _CYLINDER_CD[-1]
    i = bisect_right(_CYLINDER_MACH, max(mach, 0.0))
    m0, m1 = _CYLINDER_MACH[i - 1], _CYLINDER_MACH[i]
    c0, c1 = _CYLINDER_CD[i - 1], _CYLINDER_CD[i]
    return c0 + (c1 - c0) * (mach - m0) / (m1 - m0)


def pipe_friction_factor(re_d: float, relative_roughness: float) -> float:
    """Darcy friction factor of turbulent pipe flow, Swamee and Jain's explicit form of the
    Colebrook equation: ``0.25 / log10(k/(3.7 d) + 5.74 / Re^0.9)^2``, Re held >= 5000."""
    re = max(re_d, PIPE_RE_FLOOR)
    return 0.25 / math.log10(relative_roughness / 3.7 + 5.74 / re**0.9) ** 2


def boundary_layer_thickness(x: float, re_x: float) -> float:
    """Turbulent flat-plate boundary layer thickness ``0.37 x / Re_x^0.2`` (m), Re_x held
    at the laminar floor (1e4) below it."""
    return 0.37 * x / max(re_x, RE_FLOOR) ** 0.2


def button_speed_ratio(height: float, delta: float) -> float:
    """Mean speed over a button of ``height`` in a boundary layer of thickness ``delta``,
    over the free-stream speed, the layer's profile taken linear (OpenRocket's rule):
    ``(h - delta/2) / h`` for a button through the layer, ``h / (2 delta)`` inside it."""
    if height > delta:
        return (height - 0.5 * delta) / height
    return 0.5 * height / delta


def _smoothstep(t: float) -> float:
    if t <= 0.0:
        return 0.0
    if t >= 1.0:
        return 1.0
    return t * t * (3.0 - 2.0 * t)


@dataclass(frozen=True)
class _Forebody:
    """Pressure drag law of a nose or shoulder, on its own frontal (annulus) area."""

    c0: float  # low-speed value, 0.8 sin^2(joint angle)
    c1: float  # sonic value
    s1: float  # slope at M = 1
    b: float  # subsonic exponent
    k_sup: float
    sin_phi: float  # equivalent cone half-angle

    def supersonic(self, mach: float) -> float:
        s = self.sin_phi
        return self.k_sup * (2.1 * s * s + 0.5 * s / math.sqrt(mach * mach - 1.0))

    def supersonic_slope(self, mach: float) -> float:
        m2m1 = mach * mach - 1.0
        return -self.k_sup * 0.5 * self.sin_phi * mach / (m2m1 * math.sqrt(m2m1))

    def cd(self, mach: float) -> float:
        """Total forebody pressure coefficient (low-speed part plus wave rise)."""
        if mach <= 1.0:
            return self.c0 + (self.c1 - self.c0) * max(mach, 0.0) ** self.b
        if mach >= _M_SUPERSONIC:
            return self.supersonic(mach)
        h = _M_SUPERSONIC - 1.0
        t = (mach - 1.0) / h
        t2 = t * t
        t3 = t2 * t
        return (
            (2.0 * t3 - 3.0 * t2 + 1.0) * self.c1
            + (t3 - 2.0 * t2 + t) * h * self.s1
            + (-2.0 * t3 + 3.0 * t2) * self.supersonic(_M_SUPERSONIC)
            + (t3 - t2) * h * self.supersonic_slope(_M_SUPERSONIC)
        )


def _forebody(sin_joint: float, sin_phi: float, c1: float, k_sup: float) -> _Forebody:
    c0 = 0.8 * sin_joint * sin_joint
    c1 = max(c1, c0 + 1e-6)
    s1 = 4.0 / (GAMMA_AIR + 1.0) * (1.0 - 0.5 * c1)
    b = min(max(s1 / (c1 - c0), 1.0), 60.0)
    # the Hermite leg starts with the subsonic leg's own slope at M = 1 (C1 through M = 1)
    return _Forebody(c0, c1, b * (c1 - c0), b, k_sup, sin_phi)


# --------------------------------------------------------------------- geometry


@functools.lru_cache(maxsize=256)
def section_wetted_area(sec: BodySection, n: int = _QUAD_POINTS) -> float:
    """Lateral surface area of one body section, by a sum of frustum panels."""
    area = 0.0
    dx = sec.length / n
    r_prev = section_radius(sec, 0.0)
    for i in range(1, n + 1):
        r = section_radius(sec, i * dx)
        area += math.pi * (r_prev + r) * math.hypot(dx, r - r_prev)
        r_prev = r
    return area


def mean_aerodynamic_chord(fins: FinSet) -> float:
    """MAC of a trapezoidal fin: (2/3)(cr + ct - cr ct / (cr + ct))."""
    cr, ct = fins.root_chord, fins.tip_chord
    return 2.0 / 3.0 * (cr + ct - cr * ct / (cr + ct))


@dataclass(frozen=True)
class _FinGeom:
    count: int
    mac: float
    wet_ratio: float  # wetted area / S
    thick_factor: float  # 2 t / MAC
    frontal_ratio: float  # count * t * span / S
    cos2_le: float
    profile: str
    planform_ratio: float  # count * planform / S
    t_over_c: float


@dataclass(frozen=True)
class _LugGeom:
    face_ratio: float  # count * wall annulus / S
    bore_ratio: float  # count * bore area / S
    bore: float  # inner diameter, m
    length: float


@dataclass(frozen=True)
class _ButtonGeom:
    station: float  # m from the nose tip
    height: float
    frontal_ratio: float  # side profile / S


@dataclass(frozen=True)
class _Geometry:
    length: float
    body_wet_ratio: float  # (1 + 1/(2 f_B)) A_wet / S
    base_area: float
    s_ref: float
    forebodies: tuple[tuple[_Forebody, float], ...]  # law, frontal area / S
    boattail_ratio: float  # sum of factor * annulus / S (times -Cpb)
    fins: tuple[_FinGeom, ...]
    roughness: float
    lug_wet_ratio: float = 0.0  # the lugs' outer surface / S
    lugs: tuple[_LugGeom, ...] = ()
    buttons: tuple[_ButtonGeom, ...] = ()


def _joint_sine(sec: BodySection) -> float:
    h = 1e-6 * sec.length
    slope = (section_radius(sec, sec.length) - section_radius(sec, sec.length - h)) / h
    return slope / math.sqrt(1.0 + slope * slope)


def _geometry(airframe: Airframe) -> _Geometry:
    s_ref = airframe.reference_area
    length = airframe.length
    wet = sum(section_wetted_area(sec) for sec in airframe.body)
    fineness = length / airframe.diameter
    body_wet_ratio = (1.0 + 1.0 / (2.0 * fineness)) * wet / s_ref

    forebodies: list[tuple[_Forebody, float]] = []
    boattail = 0.0
    first = airframe.body[0]
    if first.kind != "nose" and first.d_fore > 0.0:
        # a body with no nose (a booster flying alone): its flat fore face, a forebody
        # whose surface meets the flow at 90 deg (0.8 at low speed, as a shoulder would)
        law = _forebody(1.0, 1.0, 1.0, 1.0)
        forebodies.append((law, math.pi * (0.5 * first.d_fore) ** 2 / s_ref))
    for sec in airframe.body:
        r1, r2 = 0.5 * sec.d_fore, 0.5 * sec.d_aft
        if sec.kind == "nose":
            family, k_sup = _NOSE_CLASS[sec.shape]
            sin_phi = r2 / math.hypot(r2, sec.length)
            if family == "cone":
                c1 = sin_phi
            else:
                c1 = 0.88 / (sec.length / sec.d_aft + 1.0) ** 2.22  # Barrowman eq 4-43
            law = _forebody(_joint_sine(sec), sin_phi, c1, k_sup)
            forebodies.append((law, math.pi * r2 * r2 / s_ref))
        elif sec.kind == "transition" and r2 > r1:  # shoulder: a truncated cone forebody
            sin_phi = (r2 - r1) / math.hypot(r2 - r1, sec.length)
            law = _forebody(sin_phi, sin_phi, sin_phi, 1.0)
            forebodies.append((law, math.pi * (r2 * r2 - r1 * r1) / s_ref))
        elif sec.kind == "transition" and r2 < r1:  # boattail
            g = sec.length / (sec.d_fore - sec.d_aft)
            factor = 1.0 if g < 1.0 else (0.5 * (3.0 - g) if g < 3.0 else 0.0)
            boattail += factor * math.pi * (r1 * r1 - r2 * r2) / s_ref
    r_base = 0.5 * airframe.body[-1].d_aft

    fins = []
    for fs in airframe.fins:
        mac = mean_aerodynamic_chord(fs)
        fins.append(
            _FinGeom(
                count=fs.count,
                mac=mac,
                wet_ratio=2.0 * fs.count * fs.area / s_ref,
                thick_factor=2.0 * fs.thickness / mac,
                frontal_ratio=fs.count * fs.thickness * fs.span / s_ref,
                cos2_le=fs.span**2 / (fs.span**2 + fs.sweep_length**2),
                profile=fs.profile,
                planform_ratio=fs.count * fs.area / s_ref,
                t_over_c=fs.thickness / mac,
            )
        )
    lug_wet = 0.0
    lugs = []
    for lug in airframe.lugs:
        lug_wet += lug.count * math.pi * lug.outer_diameter * lug.length / s_ref
        bore = math.pi / 4.0 * lug.inner_diameter**2
        lugs.append(
            _LugGeom(
                face_ratio=lug.count * lug.frontal_area / s_ref,
                bore_ratio=lug.count * bore / s_ref,
                bore=lug.inner_diameter,
                length=lug.length,
            )
        )
    buttons = []
    rb = airframe.rail_buttons
    if rb is not None:
        buttons = [_ButtonGeom(x, rb.height, rb.frontal_area / s_ref) for x in rb.stations]
    return _Geometry(
        length=length,
        body_wet_ratio=body_wet_ratio,
        base_area=math.pi * r_base * r_base,
        s_ref=s_ref,
        forebodies=tuple(forebodies),
        boattail_ratio=boattail,
        fins=tuple(fins),
        roughness=airframe.aero.roughness,
        lug_wet_ratio=lug_wet,
        lugs=tuple(lugs),
        buttons=tuple(buttons),
    )


# --------------------------------------------------------------------- buildup


def _friction(geo: _Geometry, mach: float, re_per_m: float) -> tuple[float, float, float]:
    """(friction C_D, of which fin-thickness share, of which the lugs' outer surface)."""
    k = geo.roughness
    cf_body = skin_friction_coefficient(re_per_m * geo.length, mach, k / geo.length)
    total = cf_body * (geo.body_wet_ratio + geo.lug_wet_ratio)
    thick = 0.0
    for f in geo.fins:
        cf = skin_friction_coefficient(re_per_m * f.mac, mach, k / f.mac)
        total += cf * (1.0 + f.thick_factor) * f.wet_ratio
        thick += cf * f.thick_factor * f.wet_ratio
    return total, thick, cf_body * geo.lug_wet_ratio


def _lug_bores(geo: _Geometry, re_per_m: float) -> float:
    """Pipe-flow drag of the lugs' bores: Darcy f L / d on the bore area (no Mach part)."""
    total = 0.0
    for lug in geo.lugs:
        if lug.bore > 0.0:
            f = pipe_friction_factor(re_per_m * lug.bore, geo.roughness / lug.bore)
            total += f * lug.length / lug.bore * lug.bore_ratio
    return total


def _lug_faces(geo: _Geometry, mach: float) -> float:
    """Pressure drag of the lugs' wall annuli (OpenRocket's 0.7 (stagnation + base))."""
    if not geo.lugs:
        return 0.0
    face = LUG_FACE_FACTOR * (
        0.85 * stagnation_pressure_ratio(mach) + base_pressure_coefficient(mach)
    )
    return face * sum(lug.face_ratio for lug in geo.lugs)


def _buttons(geo: _Geometry, mach: float, re_per_m: float) -> float:
    """Rail buttons as cylinders in cross flow at their mean speed in the boundary layer."""
    total = 0.0
    for b in geo.buttons:
        delta = boundary_layer_thickness(b.station, re_per_m * b.station)
        r = button_speed_ratio(b.height, delta)
        total += cylinder_cd(r * mach) * r * r * b.frontal_ratio
    return total


def _pressure_wave(geo: _Geometry, mach: float) -> tuple[float, float]:
    """(pressure, wave): forebody low-speed parts, fin edges and boattail; Mach rise."""
    cpb = base_pressure_coefficient(mach)
    pressure = cpb * geo.boattail_ratio
    wave = 0.0
    for law, ratio in geo.forebodies:
        pressure += law.c0 * ratio
        wave += (law.cd(mach) - law.c0) * ratio
    q0 = stagnation_pressure_ratio(mach)
    for f in geo.fins:
        if f.profile == "square":
            pressure += (0.85 * q0 * f.cos2_le + cpb) * f.frontal_ratio
        elif f.profile == "rounded":
            weight = 0.05 + 0.73 * _smoothstep((mach - 0.5) / 0.5)
            pressure += (weight * 0.85 * q0 * f.cos2_le + 0.5 * cpb) * f.frontal_ratio
        else:  # airfoil: thin-airfoil (biconvex) thickness wave drag on the planform
            mw = max(mach, _M_AIRFOIL_WAVE)
            cw = 16.0 / 3.0 * f.t_over_c**2 / math.sqrt(mw * mw - 1.0)
            fade = _smoothstep((mach - _M_AIRFOIL_ONSET) / (_M_AIRFOIL_WAVE - _M_AIRFOIL_ONSET))
            wave += cw * fade * f.planform_ratio
    return pressure, wave


def _base(geo: _Geometry, mach: float, nozzle_exit_area: float) -> float:
    area = max(geo.base_area - nozzle_exit_area, 0.0)
    return base_pressure_coefficient(mach) * area / geo.s_ref


def interpolate_cd_table(table: tuple[tuple[float, float], ...], mach: float) -> float:
    """Linear interpolation in a ((mach, cd), ...) table, clamped at its ends."""
    table = tuple(sorted(table))
    if mach <= table[0][0]:
        return table[0][1]
    if mach >= table[-1][0]:
        return table[-1][1]
    i = bisect_right([p[0] for p in table], mach)
    (m0, c0), (m1, c1) = table[i - 1], table[i]
    return c0 + (c1 - c0) * (mach - m0) / (m1 - m0)


def zero_lift_drag(
    airframe: Airframe, mach: float, reynolds_per_m: float, nozzle_exit_area: float = 0.0
) -> DragBreakdown:
    """C_D0 and its parts at ``mach`` and Reynolds number per metre rho V / mu.

    ``nozzle_exit_area`` (m^2) is the motor's nozzle exit area while it burns, 0 power off.
    Recomputes the geometry on every call: use ``DragTable`` in the simulation loop.
    """
    mach = abs(mach)
    k = airframe.aero.drag_scale
    if airframe.aero.drag == "table":
        cd = k * interpolate_cd_table(airframe.aero.cd_table, mach)
        return DragBreakdown(cd, 0.0, 0.0, 0.0, 0.0, 0.0, "table")
    geo = _geometry(airframe)
    friction, thick, lug_friction = _friction(geo, mach, reynolds_per_m)
    bores = _lug_bores(geo, reynolds_per_m)
    buttons = _buttons(geo, mach, reynolds_per_m)
    friction += bores
    pressure, wave = _pressure_wave(geo, mach)
    faces = _lug_faces(geo, mach)
    pressure += faces
    pressure += buttons
    protuberance = lug_friction + bores + faces + buttons
    base = _base(geo, mach, nozzle_exit_area)
    if k != 1.0:
        friction, thick, pressure, base, wave, protuberance = (
            k * x for x in (friction, thick, pressure, base, wave, protuberance)
        )
    return DragBreakdown(
        friction + pressure + base + wave,
        friction,
        pressure,
        base,
        wave,
        thick,
        "buildup",
        protuberance,
    )


# --------------------------------------------------------------------- hot-path table


class _Grid:
    """C_D0 of one geometry at drag_scale 1 on the (Mach, log Re) grid, its rows filled as
    flights first reach them; shared by every ``DragTable`` of that geometry."""

    __slots__ = ("geo", "nozzle_exit_area", "n_re", "surfaces", "re_part", "rough")
    __slots__ += ("res", "bores", "grid", "base_off", "base_on", "filled")

    def __init__(self, geo: _Geometry, nozzle_exit_area: float, n_mach: int, n_re: int) -> None:
        self.geo = geo
        self.nozzle_exit_area = nozzle_exit_area
        self.n_re = n_re
        t = DragTable
        res = [10.0 ** (t.LOG_RE_MIN + j * t.LOG_RE_STEP) for j in range(n_re)]
        # _friction on the whole grid with the same arithmetic, its factors hoisted: the
        # Reynolds part of each surface's skin friction depends on j only, the Mach part on
        # i only (and the roughness limit on i and the surface)
        self.surfaces = [(geo.length, None)] + [(f.mac, f) for f in geo.fins]
        self.re_part = [
            [1.0 / (1.50 * math.log(max(re * length, RE_FLOOR)) - 5.6) ** 2 for re in res]
            for length, _ in self.surfaces
        ]
        self.rough = [geo.roughness / length for length, _ in self.surfaces]
        self.res = res
        self.bores = [_lug_bores(geo, re) for re in res] if geo.lugs else None
        # rows of Mach are filled as a flight first reaches them (a flight to Mach 1.6
        # needs about half of the table)
        self.grid = [0.0] * (n_mach * n_re)
        self.base_off = [0.0] * n_mach
        self.base_on = [0.0] * n_mach
        self.filled = bytearray(n_mach)

    def fill(self, i: int, mach_step: float) -> None:
        """Row i of the grid (Mach i * mach_step) and its base drag."""
        geo = self.geo
        m = i * mach_step
        pressure, wave = _pressure_wave(geo, m)
        pressure += _lug_faces(geo, m)
        self.base_off[i] = _base(geo, m, 0.0)
        self.base_on[i] = _base(geo, m, self.nozzle_exit_area)
        m2 = m * m
        mach_part = (1.0 + 0.15 * m2) ** -0.58
        limits = [0.032 * rr**0.2 / (1.0 + 0.18 * m2) if rr > 0.0 else 0.0 for rr in self.rough]
        row = None
        for (_, f), parts, limit in zip(self.surfaces, self.re_part, limits, strict=True):
            cfs = [a * mach_part for a in parts]
            if limit > 0.0:
                cfs = [limit if limit > cf else cf for cf in cfs]
            if f is None:
                row = [cf * (geo.body_wet_ratio + geo.lug_wet_ratio) for cf in cfs]
            else:
                w = f.wet_ratio
                tf = 1.0 + f.thick_factor
                row = [t + cf * tf * w for t, cf in zip(row, cfs, strict=True)]
        if self.bores is not None:
            row = [t + b for t, b in zip(row, self.bores, strict=True)]
        if geo.buttons:
            row = [t + _buttons(geo, m, re) for t, re in zip(row, self.res, strict=True)]
        n = self.n_re
        self.grid[i * n : (i + 1) * n] = [t + pressure + wave for t in row]
        self.filled[i] = 1


_SHARED_GRIDS: dict[tuple[_Geometry, float], _Grid] = {}
_SHARED_MAX = 16  # geometries kept per process (a campaign varying the shape cycles them)


class DragTable:
    """C_D0 precomputed on a grid for the simulation loop; lookups are scalar interpolation.

    Buildup mode: bilinear in Mach (0 to 3, step 0.01) and log10 of Reynolds number per
    metre (1e3 to 1e9, quarter decades) for friction, pressure and wave; linear in Mach
    for the power-off and power-on base drag. Inputs outside the grid are clamped.
    Table mode: the user's table, interpolated directly.
    """

    MACH_STEP = 0.01
    LOG_RE_MIN = 3.0
    LOG_RE_MAX = 9.0
    LOG_RE_STEP = 0.25

    def __init__(self, airframe: Airframe, nozzle_exit_area: float = 0.0) -> None:
        self._table_mode = airframe.aero.drag == "table"
        scale = airframe.aero.drag_scale
        self._user = tuple((m, cd * scale) for m, cd in sorted(airframe.aero.cd_table))
        if self._table_mode and not self._user:
            raise ValueError("drag = 'table' needs a non-empty cd_table")
        self._user_mach = [p[0] for p in self._user]
        self._n_mach = round(MACH_MAX / self.MACH_STEP) + 1
        self._n_re = round((self.LOG_RE_MAX - self.LOG_RE_MIN) / self.LOG_RE_STEP) + 1
        self._grid: list[float] = []
        self._base_off: list[float] = []
        self._base_on: list[float] = []
        if self._table_mode:
            return
        geo = _geometry(airframe)
        self._scale = scale  # aero.drag_scale: C_D0 is linear in the grid values
        # the grid holds C_D0 at drag_scale 1: it depends on the geometry (and nozzle) only,
        # so tables of the same geometry share it (the flights of a campaign that does
        # not vary the airframe's shape fill it once per process)
        key = (geo, nozzle_exit_area)
        shared = _SHARED_GRIDS.get(key)
        if shared is None:
            shared = _SHARED_GRIDS[key] = _Grid(geo, nozzle_exit_area, self._n_mach, self._n_re)
            while len(_SHARED_GRIDS) > _SHARED_MAX:
                del _SHARED_GRIDS[next(iter(_SHARED_GRIDS))]  # the oldest
        self._shared = shared
        self._grid = shared.grid
        self._base_off = shared.base_off
        self._base_on = shared.base_on
        self._filled = shared.filled

    def _fill(self, i: int) -> None:
        self._shared.fill(i, self.MACH_STEP)

    def cd0(self, mach: float, reynolds_per_m: float, power_on: bool) -> float:
        """C_D0 at ``mach`` and ``reynolds_per_m``; ``power_on`` while the motor burns."""
        if mach < 0.0:
            mach = -mach
        if self._table_mode:
            u = self._user
            if mach <= u[0][0]:
                return u[0][1]
            if mach >= u[-1][0]:
                return u[-1][1]
            k = bisect_right(self._user_mach, mach)
            m0, c0 = u[k - 1]
            m1, c1 = u[k]
            return c0 + (c1 - c0) * (mach - m0) / (m1 - m0)
        fm = mach / self.MACH_STEP
        i = int(fm)
        if i >= self._n_mach - 1:
            i = self._n_mach - 2
            tm = 1.0
        else:
            tm = fm - i
        if reynolds_per_m > 10.0**self.LOG_RE_MIN:
            fr = (math.log10(reynolds_per_m) - self.LOG_RE_MIN) / self.LOG_RE_STEP
        else:
            fr = 0.0
        j = int(fr)
        if j >= self._n_re - 1:
            j = self._n_re - 2
            tr = 1.0
        else:
            tr = fr - j
        filled = self._filled
        if not (filled[i] and filled[i + 1]):
            if not filled[i]:
                self._fill(i)
            if not filled[i + 1]:
                self._fill(i + 1)
        g = self._grid
        n = self._n_re
        k0 = i * n + j
        k1 = k0 + n
        lo = g[k0] + (g[k0 + 1] - g[k0]) * tr
        hi = g[k1] + (g[k1 + 1] - g[k1]) * tr
        base = self._base_on if power_on else self._base_off
        cd = lo + (hi - lo) * tm + base[i] + (base[i + 1] - base[i]) * tm
        return cd * self._scale

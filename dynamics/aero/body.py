"""Body-of-revolution geometry and slender-body aerodynamics of each body component.

Radius profiles of every nose shape and of transitions, cross-section area A(x), volume,
planform and wetted areas by Gauss-Legendre quadrature, and the Barrowman body terms
K_B (eq 21), K_M (eq 23) and X_B (eq 24), used directly for every shape (errata 4).

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from dynamics.rocket import BodySection

# Composite Gauss-Legendre rule on [0, 1]: 8 panels of 40 points. Applied after the
# substitution f = u^2 (3 - 2u), whose derivative vanishes at both ends, so the f^1.5 and
# f^0.5 endpoint behaviour of the Haack, elliptical and power noses becomes smooth.
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(40)
_PANELS = 8
_U: list[float] = []
_W: list[float] = []
for _i in range(_PANELS):
    _a, _b = _i / _PANELS, (_i + 1) / _PANELS
    for _n, _w in zip(_NODES, _WEIGHTS, strict=True):
        _U.append(float(0.5 * (_a + _b) + 0.5 * (_b - _a) * _n))
        _W.append(float(0.5 * (_b - _a) * _w))
# Node fractions f and weights w such that sum(w g(f)) ~ integral_0^1 g(f) df.
_F = [u * u * (3.0 - 2.0 * u) for u in _U]
_FW = [w * 6.0 * u * (1.0 - u) for u, w in zip(_U, _W, strict=True)]


def nose_radius(shape: str, param: float, radius: float, length: float, x: float) -> float:
    """Radius of a nose of base ``radius`` and ``length`` at distance ``x`` from its tip."""
    if x <= 0.0:
        return 0.0
    if x >= length:
        return radius
    f = x / length
    if shape == "cone":
        return radius * f
    if shape == "ogive":  # tangent ogive
        rho = (radius * radius + length * length) / (2.0 * radius)
        return math.sqrt(rho * rho - (length - x) ** 2) + radius - rho
    if shape == "elliptical":
        return radius * math.sqrt(max(0.0, 1.0 - (1.0 - f) ** 2))
    if shape == "parabolic":  # K' = param (1 is the full parabola)
        k = param
        return radius * (2.0 * f - k * f * f) / (2.0 - k)
    if shape == "power":
        return radius * f**param
    if shape in ("haack", "vonkarman"):
        c = 0.0 if shape == "vonkarman" else param
        th = math.acos(1.0 - 2.0 * f)
        val = th - 0.5 * math.sin(2.0 * th) + c * math.sin(th) ** 3
        return radius * math.sqrt(max(0.0, val) / math.pi)
    raise ValueError(f"unknown nose shape {shape!r}")


def section_radius(sec: BodySection, s: float) -> float:
    """Radius of a body section at distance ``s`` aft of its fore end."""
    if sec.kind == "nose":
        return nose_radius(sec.shape, sec.param, sec.d_aft / 2.0, sec.length, s)
    f = min(max(s / sec.length, 0.0), 1.0)
    return 0.5 * (sec.d_fore + (sec.d_aft - sec.d_fore) * f)


def section_area(sec: BodySection, s: float) -> float:
    """Cross-section area A = pi r^2 at distance ``s`` aft of the section's fore end."""
    r = section_radius(sec, s)
    return math.pi * r * r


def _integrate(sec: BodySection, g) -> float:
    """Integral over the section length of g(s) ds, by the module's quadrature rule."""
    length = sec.length
    return length * sum(w * g(f * length) for f, w in zip(_F, _FW, strict=True))


def _fore_area(sec: BodySection) -> float:
    # A nose starts at a point whatever d_fore says.
    return 0.0 if sec.kind == "nose" else math.pi * sec.d_fore**2 / 4.0


def _aft_area(sec: BodySection) -> float:
    return math.pi * sec.d_aft**2 / 4.0


def section_volume(sec: BodySection) -> float:
    """Volume V_B = integral of A(x) dx over the section (m^3)."""
    if sec.kind != "nose":  # straight frustum: closed form
        r1, r2 = sec.d_fore / 2.0, sec.d_aft / 2.0
        return math.pi * sec.length * (r1 * r1 + r1 * r2 + r2 * r2) / 3.0
    return _integrate(sec, lambda s: section_area(sec, s))


def planform_area(sec: BodySection) -> float:
    """Side-view (planform) area, integral of 2 r(x) dx (m^2)."""
    return _integrate(sec, lambda s: 2.0 * section_radius(sec, s))


def planform_centroid(sec: BodySection) -> float:
    """Station (m from the nose tip) of the centroid of the section's planform area."""
    first = _integrate(sec, lambda s: 2.0 * s * section_radius(sec, s))
    area = planform_area(sec)
    return sec.x_fore + (first / area if area > 0.0 else 0.5 * sec.length)


def _slope(sec: BodySection, s: float) -> float:
    h = 1e-6 * sec.length
    lo, hi = max(0.0, s - h), min(sec.length, s + h)
    return (section_radius(sec, hi) - section_radius(sec, lo)) / (hi - lo)


def wetted_area(sec: BodySection) -> float:
    """Wetted (lateral surface) area, integral of 2 pi r sqrt(1 + r'^2) dx (m^2)."""
    return _integrate(
        sec, lambda s: 2.0 * math.pi * section_radius(sec, s) * math.hypot(1.0, _slope(sec, s))
    )


@functools.lru_cache(maxsize=64)
def body_volume(body: tuple[BodySection, ...]) -> float:
    """Total volume of the body of revolution (m^3)."""
    return sum(section_volume(sec) for sec in body)


@functools.lru_cache(maxsize=64)
def body_planform(body: tuple[BodySection, ...]) -> tuple[float, float]:
    """Total planform area (m^2) and the station of its centroid (m from the nose tip)."""
    areas = [planform_area(sec) for sec in body]
    total = sum(areas)
    if total <= 0.0:
        return 0.0, 0.0
    moment = sum(a * planform_centroid(sec) for a, sec in zip(areas, body, strict=True))
    return total, moment / total


@dataclass(frozen=True)
class BodyComponentAero:
    """Slender-body terms of one body section (reference area S = pi d^2 / 4, length d).

    ``k_b`` is K_B (eq 21, C_N = K_B sin alpha), ``k_m`` is K_M (eq 23, Barrowman's
    moment about the upstream end), ``x_b`` the CP measured from the section's fore end
    (eq 24) and ``x_cp`` the same point as a station from the nose tip (errata 27).
    """

    name: str
    kind: str
    k_b: float
    k_m: float
    x_b: float
    x_cp: float
    volume: float
    planform_area: float
    planform_x: float


def body_component(sec: BodySection, diameter: float, name: str = "") -> BodyComponentAero:
    """Barrowman body terms of ``sec`` for reference diameter ``diameter``."""
    ref_area = math.pi * diameter * diameter / 4.0
    a0, a1 = _fore_area(sec), _aft_area(sec)
    vol = section_volume(sec)
    moment = sec.length * a1 - vol  # l A(l) - V_B, eq (22)
    k_b = 2.0 * (a1 - a0) / ref_area  # eq (21)
    k_m = 2.0 * moment / (ref_area * diameter)  # eq (23)
    # eq (24); a tube has no body lift, its CP is put at mid-length and carries no weight.
    x_b = moment / (a1 - a0) if abs(a1 - a0) > 1e-15 * max(a1, 1e-300) else 0.5 * sec.length
    return BodyComponentAero(
        name=name or sec.kind,
        kind=sec.kind,
        k_b=k_b,
        k_m=k_m,
        x_b=x_b,
        x_cp=sec.x_fore + x_b,
        volume=vol,
        planform_area=planform_area(sec),
        planform_x=planform_centroid(sec),
    )


@functools.lru_cache(maxsize=64)
def body_components(
    body: tuple[BodySection, ...], diameter: float
) -> tuple[BodyComponentAero, ...]:
    """Body terms of every section, named ``<kind><index>`` (e.g. ``nose0``, ``transition2``).

    Geometry only (no Mach dependence), so the quadratures are done once per body and
    shared: the results are immutable.
    """
    return tuple(body_component(sec, diameter, f"{sec.kind}{i}") for i, sec in enumerate(body))

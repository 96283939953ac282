"""Validity envelope of the Barrowman model (conventions page): checks and a run tracker.

Conditions, each with a code: ``alpha`` / ``beta`` above 10 deg, ``slender`` (L/d below 5),
``fin-thick`` (fin t/c above 0.05, c the mean aerodynamic chord), ``transonic`` (Mach inside
the blend mach_lo..mach_hi, errata 10) and ``mach-high`` (Mach above ``MACH_MAX`` = 3:
beyond it linear supersonic fin theory with the finite-span term of errata 10 is no longer
trusted, and hypersonic effects the model lacks appear).

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math

from dynamics.aero.fins import fin_geometry
from dynamics.rocket import Airframe

ANGLE_LIMIT = math.radians(10.0)
SLENDERNESS_MIN = 5.0
THICKNESS_MAX = 0.05
MACH_MAX = 3.0


def static_issues(airframe: Airframe) -> list[tuple[str, str]]:
    """Geometry conditions outside the envelope: (code, message) pairs."""
    out = []
    ld = airframe.length / airframe.diameter
    if ld < SLENDERNESS_MIN:
        out.append(("slender", f"body L/d = {ld:.2f} is below {SLENDERNESS_MIN:g}"))
    for fin in airframe.fins:
        tc = fin_geometry(fin).thickness_ratio
        if tc > THICKNESS_MAX:
            out.append(
                ("fin-thick", f"fin set {fin.name!r}: t/c = {tc:.3f} is above {THICKNESS_MAX:g}")
            )
    return out


def flight_issues(
    airframe: Airframe, mach: float, alpha: float, beta: float
) -> list[tuple[str, str]]:
    """Flow conditions outside the envelope at (mach, alpha rad, beta rad)."""
    out = []
    if abs(alpha) > ANGLE_LIMIT:
        out.append(("alpha", f"|alpha| = {math.degrees(abs(alpha)):.1f} deg is above 10 deg"))
    if abs(beta) > ANGLE_LIMIT:
        out.append(("beta", f"|beta| = {math.degrees(abs(beta)):.1f} deg is above 10 deg"))
    lo, hi = airframe.aero.mach_lo, airframe.aero.mach_hi
    if lo < mach < hi:
        out.append(("transonic", f"M = {mach:.2f} is in the transonic blend {lo:g}..{hi:g}"))
    if mach > MACH_MAX:
        out.append(("mach-high", f"M = {mach:.2f} is above the supersonic model's {MACH_MAX:g}"))
    return out


def validity_issues(
    airframe: Airframe, mach: float, alpha: float, beta: float
) -> list[tuple[str, str]]:
    """Every condition outside the envelope, geometry first: (code, message) pairs."""
    return static_issues(airframe) + flight_issues(airframe, mach, alpha, beta)


class ValidityTracker:
    """Warns once per condition and accumulates the time spent outside the envelope.

    ``update`` is fed by the flight loop every step with its dt; it returns the messages
    of conditions seen for the first time (the caller logs them).
    """

    def __init__(self, airframe: Airframe):
        self.airframe = airframe
        self._static = static_issues(airframe)
        self.seen: set[str] = set()
        self.time_by_code: dict[str, float] = {}
        self.time_outside = 0.0

    def update(self, mach: float, alpha: float, beta: float, dt: float) -> list[str]:
        """Add ``dt`` to the time outside the envelope; the issues new at this point."""
        issues = self._static + flight_issues(self.airframe, mach, alpha, beta)
        new = []
        for code, msg in issues:
            self.time_by_code[code] = self.time_by_code.get(code, 0.0) + dt
            if code not in self.seen:
                self.seen.add(code)
                new.append(msg)
        if issues:
            self.time_outside += dt
        return new

    def summary(self) -> dict:
        """JSON-ready: total time outside (s) and the time per condition."""
        return {"time_outside_s": self.time_outside, "by_condition_s": dict(self.time_by_code)}

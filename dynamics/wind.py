"""Wind in NED (m/s, the velocity of the air): a mean profile plus Dryden turbulence.

Mean profiles, of height above ground h:
- ``constant``: ``speed`` at every height;
- ``log``: speed(h) = speed ln(h / z0) / ln(h_ref / z0), 0 below z0;
- ``power``: speed(h) = speed (h / h_ref)^exponent, 0 at and below the ground;
- ``table``: rows (h, speed, direction), speed interpolated linearly and direction along
  the shorter arc, held constant beyond the first and last rows.
Directions are where the wind blows FROM, degrees clockwise from north (meteorological).

Turbulence is the Dryden form of MIL-F-8785C, low altitude, aligned with the mean wind:
u along the mean wind, v horizontal to its right, w down (north, east, down when there
is no mean wind). Below 1000 ft: L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 (ft),
sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4, with h
floored at 10 ft. At and above 2000 ft every scale length is 1750 ft; in between the
lengths are interpolated linearly. Above 1000 ft the intensities are held at their
1000 ft value (0.1 W20 on every axis) instead of the specification's exceedance-
probability charts. MIL-HDBK-1797 defines L_v and L_w as half of these and doubles them
in its filters, so its spectra are the same.

The spectra are turned into time series along the flight path (frozen turbulence:
time constant L / V with V the airspeed, floored at ``MIN_AIRSPEED``). u is a first-order
Gauss-Markov process; v and w are the Dryden lateral form
H(s) ~ (1 + sqrt(3) tau s) / (1 + tau s)^2, realised as two cascaded lags with a mixing
output. Both are discretised exactly for the step (no Euler error), on states
normalised to unit variance, so a change of L or V between steps keeps the variance
right. Noise comes from a seeded numpy Generator: the same seed gives the same sequence.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

PROFILES = ("constant", "log", "power", "table")
FT = 0.3048
KNOT = 1852.0 / 3600.0
# W20 (wind speed at 20 ft) for the specification's named intensities
TURBULENCE_W20 = {"none": 0.0, "light": 15.0 * KNOT, "moderate": 30.0 * KNOT, "severe": 45.0 * KNOT}
MIN_AIRSPEED = 1.0  # m/s: below this the turbulence is advanced as if at this speed
_SQRT3 = math.sqrt(3.0)
_BLOCK = 4096  # noise samples drawn from the generator at a time


@dataclass(frozen=True)
class WindModel:
    """Mean wind profile and turbulence intensity (see the module docstring)."""

    profile: str = "constant"
    speed: float = 0.0  # m/s; for log/power the speed at ref_height
    direction_deg: float = 0.0  # blowing from, deg clockwise from north
    ref_height: float = 10.0  # m above ground
    roughness: float = 0.03  # z0, m (log profile)
    exponent: float = 1.0 / 7.0  # power-law exponent
    table: tuple[tuple[float, float, float], ...] = ()  # (h m AGL, speed m/s, from deg)
    turbulence_w20: float = 0.0  # m/s at 20 ft; 0 turns turbulence off

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ValueError(f"wind profile must be one of {PROFILES}, got {self.profile!r}")
        if self.speed < 0.0 or self.turbulence_w20 < 0.0:
            raise ValueError("wind speeds must be >= 0")
        if self.profile in ("log", "power") and self.ref_height <= 0.0:
            raise ValueError("wind ref_height must be > 0")
        if self.profile == "log" and not 0.0 < self.roughness < self.ref_height:
            raise ValueError("wind roughness z0 must be > 0 and below ref_height")
        if self.profile == "table":
            if not self.table:
                raise ValueError("wind table is empty")
            hs = [row[0] for row in self.table]
            if any(b <= a for a, b in zip(hs, hs[1:], strict=False)):
                raise ValueError("wind table heights must increase")
            if any(row[1] < 0.0 for row in self.table):
                raise ValueError("wind table speeds must be >= 0")


def _toward(speed: float, from_deg: float) -> tuple[float, float]:
    """NED (north, east) of a wind of ``speed`` blowing from ``from_deg``."""
    r = math.radians(from_deg)
    return -speed * math.cos(r), -speed * math.sin(r)


def dryden_parameters(h_agl: float, w20: float) -> tuple[float, float, float, float, float, float]:
    """(L_u, L_v, L_w, sigma_u, sigma_v, sigma_w) in metres and m/s at ``h_agl`` (m)."""
    h = max(h_agl / FT, 10.0)
    sig_w = 0.1 * w20
    if h <= 1000.0:
        k = 0.177 + 0.000823 * h
        lu = h / k**1.2
        sig_u = sig_w / k**0.4
        return lu * FT, lu * FT, h * FT, sig_u, sig_u, sig_w
    # 1000 ft: L_u = L_v = L_w = 1000 ft, sigmas all 0.1 W20
    f = min((h - 1000.0) / 1000.0, 1.0)
    length = (1000.0 + 750.0 * f) * FT
    return length, length, length, sig_w, sig_w, sig_w


class WindField:
    """Wind velocity at the rocket, stepping the turbulence along its path."""

    __slots__ = (
        "model",
        "_rng",
        "_noise",
        "_k",
        "_hs",
        "_speeds",
        "_dirs",
        "_log_ref",
        "_toward_n",
        "_toward_e",
        "_xu",
        "_v1",
        "_v2",
        "_w1",
        "_w2",
        "_last_t",
        "_last",
    )

    def __init__(self, model: WindModel, seed: int = 0) -> None:
        self.model = model
        self._rng = np.random.default_rng(seed)
        self._noise: list[float] = []
        self._k = 0
        self._hs = tuple(float(r[0]) for r in model.table)
        self._speeds = tuple(float(r[1]) for r in model.table)
        self._dirs = tuple(float(r[2]) for r in model.table)
        self._log_ref = (
            math.log(model.ref_height / model.roughness) if model.profile == "log" else 1.0
        )
        r = math.radians(model.direction_deg)  # as _toward, for the profiles of one direction
        self._toward_n, self._toward_e = -math.cos(r), -math.sin(r)
        # start in the stationary distribution: x_u ~ N(0,1); (x1, x2) ~ N(0, [[1,.5],[.5,.5]])
        n = self._normal
        self._xu = n()
        a, b = n(), n()
        self._v1, self._v2 = a, 0.5 * a + 0.5 * b
        a, b = n(), n()
        self._w1, self._w2 = a, 0.5 * a + 0.5 * b
        self._last_t = float("nan")
        self._last = (0.0, 0.0, 0.0)

    def _normal(self) -> float:
        if self._k >= len(self._noise):
            self._noise = self._rng.standard_normal(_BLOCK).tolist()
            self._k = 0
        x = self._noise[self._k]
        self._k += 1
        return x

    def mean(self, h_agl: float) -> tuple[float, float, float]:
        """Mean wind (north, east, down) at ``h_agl`` m above ground, no turbulence."""
        m = self.model
        p = m.profile
        if p == "constant":
            s = m.speed
        elif p == "log":
            s = (
                m.speed * math.log(h_agl / m.roughness) / self._log_ref
                if h_agl > m.roughness
                else 0.0
            )
        elif p == "power":
            s = m.speed * (h_agl / m.ref_height) ** m.exponent if h_agl > 0.0 else 0.0
        else:
            hs = self._hs
            if h_agl <= hs[0]:
                s, d = self._speeds[0], self._dirs[0]
            elif h_agl >= hs[-1]:
                s, d = self._speeds[-1], self._dirs[-1]
            else:
                i = bisect.bisect_right(hs, h_agl) - 1
                f = (h_agl - hs[i]) / (hs[i + 1] - hs[i])
                s = self._speeds[i] + f * (self._speeds[i + 1] - self._speeds[i])
                dd = (self._dirs[i + 1] - self._dirs[i] + 180.0) % 360.0 - 180.0
                d = self._dirs[i] + f * dd
            wn, we = _toward(s, d)
            return wn, we, 0.0
        return s * self._toward_n, s * self._toward_e, 0.0

    def velocity(
        self, h_agl: float, t: float, airspeed: float, dt: float
    ) -> tuple[float, float, float]:
        """Wind (north, east, down) at ``h_agl`` and time ``t``, turbulence advanced by ``dt``.

        Call once per step; a repeated call at the same ``t`` returns the same value.
        """
        if t == self._last_t:
            return self._last
        wn, we, wd = self.mean(h_agl)
        w20 = self.model.turbulence_w20
        if w20 > 0.0:
            lu, lv, lw, su, sv, sw = dryden_parameters(h_agl, w20)
            if dt > 0.0:
                vdt = max(airspeed, MIN_AIRSPEED) * dt
                phi = math.exp(-vdt / lu)
                self._xu = phi * self._xu + math.sqrt(1.0 - phi * phi) * self._normal()
                self._v1, self._v2 = self._lateral_step(self._v1, self._v2, vdt / lv)
                self._w1, self._w2 = self._lateral_step(self._w1, self._w2, vdt / lw)
            ug = su * self._xu
            vg = sv * (_SQRT3 * self._v1 + (1.0 - _SQRT3) * self._v2) * 0.7071067811865476
            wg = sw * (_SQRT3 * self._w1 + (1.0 - _SQRT3) * self._w2) * 0.7071067811865476
            speed = math.hypot(wn, we)
            if speed > 1e-9:
                c, s = wn / speed, we / speed
            else:
                c, s = 1.0, 0.0
            wn += ug * c - vg * s
            we += ug * s + vg * c
            wd += wg
        self._last_t = t
        self._last = (wn, we, wd)
        return self._last

    def _lateral_step(self, x1: float, x2: float, a: float) -> tuple[float, float]:
        # x1' = (w - x1)/tau, x2' = (x1 - x2)/tau, stationary P = [[1, 1/2], [1/2, 1/2]].
        # Exact transition e^{-a} [[1, 0], [a, 1]] (a = dt/tau), noise Q = P - Phi P Phi^T.
        e = math.exp(-a)
        e2 = e * e
        q11 = 1.0 - e2
        q12 = 0.5 - e2 * (a + 0.5)
        q22 = 0.5 - e2 * (a * a + a + 0.5)
        l11 = math.sqrt(q11)
        l21 = q12 / l11
        l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
        n1 = self._normal()
        n2 = self._normal()
        return e * x1 + l11 * n1, e * (a * x1 + x2) + l21 * n1 + l22 * n2

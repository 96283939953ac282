"""WGS-84 conversions: geodetic <-> ECEF <-> local NED about the pad.

The simulator's inertial frame is a flat NED tangent plane at the pad; a point of it is
placed on the real ellipsoid by NED -> ECEF (rotation at the pad) -> geodetic. The
ECEF -> geodetic step is the fixed-point iteration on latitude (Bowring's form of the
height update is used so it stays well conditioned near the poles); it converges to
below 1e-12 rad in a few passes anywhere near the Earth's surface.
"""

from __future__ import annotations

import math

A = 6378137.0  # m, WGS-84 semi-major axis
F = 1.0 / 298.257223563
E2 = F * (2.0 - F)  # first eccentricity squared

Vec3 = tuple[float, float, float]


def geodetic_to_ecef(lat_deg: float, lon_deg: float, h_m: float) -> Vec3:
    """WGS-84 latitude, longitude (deg) and height (m) to ECEF, m."""
    phi, lam = math.radians(lat_deg), math.radians(lon_deg)
    s, c = math.sin(phi), math.cos(phi)
    n = A / math.sqrt(1.0 - E2 * s * s)
    return (
        (n + h_m) * c * math.cos(lam),
        (n + h_m) * c * math.sin(lam),
        (n * (1.0 - E2) + h_m) * s,
    )


def ecef_to_geodetic(x: float, y: float, z: float) -> Vec3:
    """(lat deg, lon deg, ellipsoidal height m) of an ECEF point."""
    lam = math.atan2(y, x)
    p = math.hypot(x, y)
    phi = math.atan2(z, p * (1.0 - E2))
    h = 0.0
    for _ in range(20):
        s = math.sin(phi)
        n = A / math.sqrt(1.0 - E2 * s * s)
        # h from the projection on the normal: valid at every latitude, poles included.
        h = p * math.cos(phi) + z * s - A * math.sqrt(1.0 - E2 * s * s)
        new = math.atan2(z, p * (1.0 - E2 * n / (n + h)))
        if abs(new - phi) < 1e-14:
            phi = new
            break
        phi = new
    s = math.sin(phi)
    h = p * math.cos(phi) + z * s - A * math.sqrt(1.0 - E2 * s * s)
    return (math.degrees(phi), math.degrees(lam), h)


class LocalFrame:
    """The pad's NED tangent frame: ``to_geodetic(n, e, d)`` and ``to_ned(lat, lon, h)``."""

    __slots__ = ("lat_deg", "lon_deg", "h_m", "_o", "_r")

    def __init__(self, lat_deg: float, lon_deg: float, h_m: float) -> None:
        if not -90.0 <= lat_deg <= 90.0:
            raise ValueError(f"pad latitude must be within [-90, 90] deg, got {lat_deg!r}")
        self.lat_deg, self.lon_deg, self.h_m = lat_deg, lon_deg, h_m
        self._o = geodetic_to_ecef(lat_deg, lon_deg, h_m)
        phi, lam = math.radians(lat_deg), math.radians(lon_deg)
        sp, cp, sl, cl = math.sin(phi), math.cos(phi), math.sin(lam), math.cos(lam)
        # Rows: north, east, down unit vectors in ECEF.
        self._r = ((-sp * cl, -sp * sl, cp), (-sl, cl, 0.0), (-cp * cl, -cp * sl, -sp))

    def ned_to_ecef(self, n: float, e: float, d: float) -> Vec3:
        """A NED offset from the origin to ECEF, m."""
        (a, b, c), (f, g, h), (i, j, k) = self._r
        ox, oy, oz = self._o
        return (ox + a * n + f * e + i * d, oy + b * n + g * e + j * d, oz + c * n + h * e + k * d)

    def to_geodetic(self, n: float, e: float, d: float) -> Vec3:
        """(lat deg, lon deg, h m) of the point (n, e, d) m of the pad's NED frame."""
        return ecef_to_geodetic(*self.ned_to_ecef(n, e, d))

    def to_ned(self, lat_deg: float, lon_deg: float, h_m: float) -> Vec3:
        """A geodetic point as NED from the origin, m."""
        x, y, z = geodetic_to_ecef(lat_deg, lon_deg, h_m)
        ox, oy, oz = self._o
        dx, dy, dz = x - ox, y - oy, z - oz
        r = self._r
        return tuple(r[i][0] * dx + r[i][1] * dy + r[i][2] * dz for i in range(3))  # type: ignore[return-value]

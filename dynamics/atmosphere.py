"""The U.S. Standard Atmosphere, 1976, from 5 km below sea level to 86 km geometric.

Seven layers of linear molecular-scale temperature T_M in geopotential altitude
H = r0 h / (r0 + h), hydrostatic pressure in each, the ideal-gas density
rho = p M0 / (R* T_M), speed of sound sqrt(gamma R* T_M / M0) and Sutherland's
viscosity of the kinetic temperature T. Between 80 and 86 km the kinetic temperature is
T = T_M M / M0 with the standard's tabulated molecular-weight ratio; below 80 km T = T_M.

Hot or cold day: ``dT`` shifts the temperature at every altitude while the pressure
profile stays the standard one, so a barometric altimeter still reads the standard
altitude and the density changes as 1 / T (rho = p / (R T)). This is the usual "ISA + dT"
convention of performance engineering; the hydrostatic consistency of the shifted
profile is given up on purpose so that pressure altitude stays a fixed function of
pressure.

Site conditions: a measured ground temperature T_g and pressure p_g at the pad (altitude
h_g) set ``dT = T_g - T_std(h_g)`` and ``pressure_scale = p_g / p_std(h_g)``: at every
altitude T = T_std(h) + dT and p = pressure_scale p_std(h), so the pad has exactly the
measured air and the profile above keeps the standard's shape. A constant factor on p
keeps the hydrostatic balance dp/dh = -rho g of the standard temperature profile (the
balance is linear in p); a barometer reads the scaled pressure, as on a low- or
high-pressure day. (OpenRocket instead re-lapses the temperature linearly from T_g to
216.65 K at 11 km and integrates the pressure up from p_g: the same air at the pad, a
density about 1 % per km different aloft on a day 15 K off the standard.)
"""

from __future__ import annotations

import bisect
import math

R0 = 6356766.0  # effective Earth radius for geopotential altitude, m
G0 = 9.80665  # m/s^2
R_STAR = 8.31432  # J/(mol K), the 1976 standard's value
M0 = 28.9644e-3  # kg/mol, sea-level mean molecular weight
R_AIR = R_STAR / M0  # J/(kg K)
GAMMA = 1.4
SUTHERLAND_BETA = 1.458e-6  # kg/(m s K^1/2)
SUTHERLAND_S = 110.4  # K

H_MIN = -5000.0  # m geometric; the troposphere's lapse rate is extended down to here
H_MAX = 86000.0  # m geometric, top of the model

# Layer bases in geopotential metres and lapse rates in K per geopotential metre.
_H_BASE = (0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0)
_LAPSE = (-6.5e-3, 0.0, 1.0e-3, 2.8e-3, 0.0, -2.8e-3, -2.0e-3)

# M/M0 between 80 and 86 km geometric, every 500 m (the standard's Table 8).
_MW_Z = tuple(80000.0 + 500.0 * i for i in range(13))
_MW_RATIO = (
    1.000000,
    0.999996,
    0.999989,
    0.999971,
    0.999941,
    0.999909,
    0.999870,
    0.999829,
    0.999786,
    0.999741,
    0.999694,
    0.999641,
    0.999579,
)


def _layer_bases() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Base temperature and pressure of every layer, integrated up from sea level."""
    t_base = [288.15]
    p_base = [101325.0]
    for i in range(len(_H_BASE) - 1):
        dh = _H_BASE[i + 1] - _H_BASE[i]
        t0, p0, lapse = t_base[i], p_base[i], _LAPSE[i]
        t1 = t0 + lapse * dh
        if lapse == 0.0:
            p1 = p0 * math.exp(-G0 * dh / (R_AIR * t0))
        else:
            p1 = p0 * (t1 / t0) ** (-G0 / (R_AIR * lapse))
        t_base.append(t1)
        p_base.append(p1)
    return tuple(t_base), tuple(p_base)


_T_BASE, _P_BASE = _layer_bases()


def geopotential_altitude(h: float) -> float:
    """Geopotential altitude (m') of geometric altitude ``h`` (m)."""
    return R0 * h / (R0 + h)


class Atmosphere:
    """The 1976 standard atmosphere with an optional temperature offset ``dT`` (K) and a
    factor ``pressure_scale`` on its pressure (site conditions, see the module text)."""

    __slots__ = ("dT", "pressure_scale")

    def __init__(self, dT: float = 0.0, pressure_scale: float = 1.0) -> None:
        self.dT = float(dT)
        self.pressure_scale = float(pressure_scale)

    def at(self, h_msl: float) -> tuple[float, float, float, float, float]:
        """(T K, p Pa, rho kg/m^3, a m/s, mu Pa s) at geometric altitude ``h_msl`` (m MSL).

        Raises ValueError outside [-5 km, 86 km].
        """
        if not H_MIN <= h_msl <= H_MAX:
            raise _outside(h_msl)
        return self.at_clamped(h_msl)  # inside the model the clamp changes nothing

    def at_clamped(self, h_msl: float) -> tuple[float, float, float, float, float]:
        """``at`` with the altitude held inside the model: a flight above 86 km meets the
        air of 86 km (density 7e-6 kg/m^3, aerodynamically nothing) rather than an error."""
        if not H_MIN <= h_msl <= H_MAX:
            if h_msl < H_MIN:
                h_msl = H_MIN
            elif h_msl > H_MAX:
                h_msl = H_MAX
            else:
                raise _outside(h_msl)  # not a number
        hg = R0 * h_msl / (R0 + h_msl)
        i = bisect.bisect_right(_H_BASE, hg) - 1
        if i < 0:
            i = 0
        lapse = _LAPSE[i]
        t_base = _T_BASE[i]
        dh = hg - _H_BASE[i]
        if lapse == 0.0:
            t_m = t_base
            p = _P_BASE[i] * math.exp(-G0 * dh / (R_AIR * t_base))
        else:
            t_m = t_base + lapse * dh
            p = _P_BASE[i] * (t_m / t_base) ** (-G0 / (R_AIR * lapse))
        t_kin = t_m
        if h_msl > 80000.0:
            j = min(int((h_msl - 80000.0) / 500.0), 11)
            f = _MW_RATIO[j] + (_MW_RATIO[j + 1] - _MW_RATIO[j]) * (h_msl - _MW_Z[j]) / 500.0
            t_kin = t_m * f
        dt = self.dT
        p *= self.pressure_scale
        t_m += dt
        t_kin += dt
        rho = p / (R_AIR * t_m)
        a = math.sqrt(GAMMA * R_AIR * t_m)
        mu = SUTHERLAND_BETA * t_kin * math.sqrt(t_kin) / (t_kin + SUTHERLAND_S)
        return t_kin, p, rho, a, mu

    def pressure_altitude(self, p: float) -> float:
        """Geometric altitude (m) at which the standard pressure (unscaled) equals ``p`` (Pa)."""
        if not _pressure(H_MAX) <= p <= _pressure(H_MIN):
            raise ValueError(f"pressure {p:g} Pa is outside the standard atmosphere")
        i = len(_P_BASE) - 1
        while i > 0 and p > _P_BASE[i]:
            i -= 1
        lapse = _LAPSE[i]
        t_base = _T_BASE[i]
        if lapse == 0.0:
            hg = _H_BASE[i] - R_AIR * t_base / G0 * math.log(p / _P_BASE[i])
        else:
            t = t_base * (p / _P_BASE[i]) ** (-R_AIR * lapse / G0)
            hg = _H_BASE[i] + (t - t_base) / lapse
        return R0 * hg / (R0 - hg)


def _outside(h_msl: float) -> ValueError:
    return ValueError(
        f"altitude {h_msl:.1f} m is outside the standard atmosphere "
        f"({H_MIN:.0f} m to {H_MAX:.0f} m)"
    )


def site_offsets(altitude: float, temperature: float, pressure: float) -> tuple[float, float]:
    """``(dT, pressure_scale)`` that give air of ``temperature`` (K) and ``pressure`` (Pa)
    at ``altitude`` (m MSL)."""
    t_std, p_std = Atmosphere().at(altitude)[:2]
    return temperature - t_std, pressure / p_std


def _pressure(h: float) -> float:
    return Atmosphere().at(h)[1]

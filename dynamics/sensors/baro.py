"""Barometer: static pressure at the sensor, noise, drift, static-port error, pressure altitude.

The pressure comes from an atmosphere callable ``p(h_msl) -> Pa`` given at construction
(the temperature optionally from ``T(h_msl) -> K``; without one the sensor reports a fixed
board temperature). The static port adds ``static_error_coeff * q_inf`` (the port's
Delta P / q_inf position-error coefficient, negative for a port in accelerated flow).

Pressure altitude is the US Standard Atmosphere 1976 inversion, the way barometric
altimeters compute it: troposphere (to 11 km geopotential) h = T0/L (1 - (p/p0)^(R L/g0)),
and the isothermal layer above (to 20 km) h = 11 km + R T11/g0 ln(p11/p). The result is
geopotential altitude (it differs from geometric by h^2/R_earth: 16 m at 10 km).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from dynamics.samples import BaroSample
from dynamics.sensors.noise import NoiseStreams
from dynamics.sensors.timing import SensorTiming, TimedSensor

P0 = 101325.0  # Pa, sea-level standard pressure
T0 = 288.15  # K
LAPSE = 0.0065  # K/m, troposphere
G0 = 9.80665  # m/s^2
R_AIR = 8.31432 / 0.0289644  # J/(kg K), US1976 R* / M0
T11 = T0 - LAPSE * 11000.0  # 216.65 K
_EXP = R_AIR * LAPSE / G0  # 0.190263
P11 = P0 * (T11 / T0) ** (1.0 / _EXP)  # 22632.06 Pa at 11 km


def pressure_altitude(p_pa: float) -> float:
    """Standard-atmosphere (1976) pressure altitude in m (geopotential) for ``p_pa``."""
    if p_pa >= P11:
        return T0 / LAPSE * (1.0 - (p_pa / P0) ** _EXP)
    return 11000.0 + R_AIR * T11 / G0 * math.log(P11 / p_pa)


@dataclass(frozen=True)
class BaroConfig:
    """Barometer errors and timing (Pa, degC, s). Defaults: an MS5611-class sensor."""

    rate_hz: float = 50.0
    latency_s: float = 0.01
    jitter_s: float = 0.5e-3
    noise_pa: float = 1.5
    offset_pa: float = 0.0
    drift_pa_per_sqrt_s: float = 0.2  # random-walk drift
    static_error_coeff: float = 0.0  # Delta P / q_inf
    temperature_c: float = 25.0  # board temperature when no T(h) is given
    temperature_noise_c: float = 0.01

    def __post_init__(self) -> None:
        for name in ("noise_pa", "drift_pa_per_sqrt_s", "temperature_noise_c"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"baro {name} must be >= 0, got {getattr(self, name)!r}")


class BaroModel(TimedSensor):
    """Stateful barometer: ``sample(t, h_msl, qbar) -> BaroSample``."""

    def __init__(
        self,
        config: BaroConfig,
        streams: NoiseStreams,
        pressure_fn: Callable[[float], float],
        temperature_fn: Callable[[float], float] | None = None,
        name: str = "baro",
    ) -> None:
        c = config
        self.config = c
        self.name = name
        self._p = pressure_fn
        self._temp = temperature_fn
        self._n = streams.get(name)
        self.timing = SensorTiming(c.rate_hz, c.latency_s, c.jitter_s, streams.get(name + ".clock"))
        self._drift = 0.0
        self._t_last: float | None = None

    @property
    def drift_pa(self) -> float:
        """The random-walk drift now, Pa."""
        return self._drift

    def sample(self, t: float, h_msl: float, qbar: float = 0.0) -> BaroSample:
        """Measure at time ``t`` with the sensor at ``h_msl`` (m) and dynamic pressure ``qbar``."""
        c = self.config
        n = self._n.normal
        dt = 1.0 / c.rate_hz if self._t_last is None else max(t - self._t_last, 0.0)
        self._t_last = t
        self._drift += c.drift_pa_per_sqrt_s * math.sqrt(dt) * n()
        p = self._p(h_msl) + c.static_error_coeff * qbar + c.offset_pa + self._drift
        p += c.noise_pa * n()
        p = max(p, 1.0)  # a pressure sensor cannot read zero or below
        temp = c.temperature_c if self._temp is None else self._temp(h_msl) - 273.15
        temp += c.temperature_noise_c * n()
        return BaroSample(t, p, temp, pressure_altitude(p))

"""Pitot-static differential pressure q_c = p_total - p_static.

Compressible and isentropic below Mach 1, q_c = p [(1 + (g-1)/2 M^2)^(g/(g-1)) - 1]; above
Mach 1 the probe sits behind a normal shock and Rayleigh's pitot formula applies. The
probe is taken aligned with the flow (no angle-of-attack loss). Incompressible 1/2 rho V^2
is 1 % low against this at Mach 0.2 and 2.2 % low at Mach 0.3 (q_c/q = 1 + M^2/4 + M^4/40).
"""

from __future__ import annotations

from dataclasses import dataclass

from dynamics.samples import DiffPressureSample
from dynamics.sensors.noise import NoiseStreams
from dynamics.sensors.timing import SensorTiming, TimedSensor

GAMMA = 1.4


def impact_pressure(p_static: float, mach: float) -> float:
    """q_c (Pa) for static pressure ``p_static`` (Pa) and flight Mach number."""
    g = GAMMA
    m2 = mach * mach
    if mach <= 1.0:
        return p_static * ((1.0 + 0.5 * (g - 1.0) * m2) ** (g / (g - 1.0)) - 1.0)
    # Rayleigh pitot formula: p02/p1
    ratio = ((g + 1.0) ** 2 * m2 / (4.0 * g * m2 - 2.0 * (g - 1.0))) ** (g / (g - 1.0)) * (
        (1.0 - g + 2.0 * g * m2) / (g + 1.0)
    )
    return p_static * (ratio - 1.0)


@dataclass(frozen=True)
class PitotConfig:
    """Differential-pressure sensor (Pa, s). ``range_pa`` 0 leaves the reading unclipped."""

    rate_hz: float = 50.0
    latency_s: float = 0.005
    jitter_s: float = 0.5e-3
    noise_pa: float = 0.5
    offset_pa: float = 0.0
    range_pa: float = 0.0

    def __post_init__(self) -> None:
        if self.noise_pa < 0.0 or self.range_pa < 0.0:
            raise ValueError("pitot noise_pa and range_pa must be >= 0")


class PitotModel(TimedSensor):
    """Stateful pitot: ``sample(t, p_static, mach) -> DiffPressureSample``."""

    def __init__(self, config: PitotConfig, streams: NoiseStreams, name: str = "pitot") -> None:
        c = config
        self.config = c
        self.name = name
        self._n = streams.get(name)
        self.timing = SensorTiming(c.rate_hz, c.latency_s, c.jitter_s, streams.get(name + ".clock"))

    def sample(self, t: float, p_static: float, mach: float) -> DiffPressureSample:
        """Measure at time ``t`` from static pressure (Pa) and Mach."""
        c = self.config
        dp = impact_pressure(p_static, abs(mach)) + c.offset_pa + c.noise_pa * self._n.normal()
        if c.range_pa > 0.0:
            dp = min(max(dp, -c.range_pa), c.range_pa)
        return DiffPressureSample(t, dp)

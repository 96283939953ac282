"""Built-in control laws for flights without a flight computer (open loop and roll damping)."""

from __future__ import annotations

import bisect
import math

from dynamics import state as sv
from dynamics.aero.controls import fin_deflections
from dynamics.rocket import Airframe


class FinMixer:
    """Maps (de, da, dr) on one movable fin set to the flat per-fin deflection tuple."""

    def __init__(self, airframe: Airframe, fin_set: str) -> None:
        start = 0
        self.slice = None
        for fins in airframe.fins:
            if fins.name == fin_set:
                self.slice = (start, start + fins.count)
                self.fins = fins
            start += fins.count
        if self.slice is None:
            raise ValueError(f"no fin set named {fin_set!r}")
        self.n = start
        self.limit = math.radians(self.fins.max_deflection_deg)

    def mix(self, de: float, da: float, dr: float) -> tuple[float, ...]:
        """Per-fin deflections (limited) for elevator, aileron, rudder commands."""
        out = [0.0] * self.n
        a, b = self.slice
        for k, dk in enumerate(fin_deflections(self.fins, de, da, dr)):
            out[a + k] = max(-self.limit, min(self.limit, dk))
        return tuple(out)


class RollDamper:
    """da = -K p (rad per rad/s), saturated at the fin limit: roll-rate damping."""

    def __init__(self, mixer: FinMixer, gain: float) -> None:
        self.mixer = mixer
        self.gain = gain

    def __call__(self, t: float, s: list[float]) -> tuple[float, ...]:
        return self.mixer.mix(0.0, -self.gain * s[sv.P], 0.0)


class Schedule:
    """Open-loop deflection schedule: rows (t, de, da, dr) in rad, held between rows."""

    def __init__(self, mixer: FinMixer, rows: tuple[tuple[float, float, float, float], ...]):
        self.mixer = mixer
        self.times = [r[0] for r in rows]
        self.rows = rows

    def __call__(self, t: float, s: list[float]) -> tuple[float, ...]:
        i = bisect.bisect_right(self.times, t) - 1
        if i < 0:
            return self.mixer.mix(0.0, 0.0, 0.0)
        _, de, da, dr = self.rows[i]
        return self.mixer.mix(de, da, dr)

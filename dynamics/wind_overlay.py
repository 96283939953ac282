"""Wind changes and gusts laid over a wind field (mission events), deterministic.

A gust is the classic "1 - cosine" shape: over ``duration`` s from ``t0`` the added wind
rises from 0 to the peak vector and back (MIL-F-8785C discrete gust); a wind change is a
step to a constant added vector from ``t0`` on. Times are flight times (s after launch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Overlay:
    """A wind step or gust (NED, m/s) added from flight time ``t0``."""

    t0: float
    n: float
    e: float
    d: float
    shape: str = "gust"  # "gust" (1 - cos) | "step" (from t0 on)
    duration: float = 1.0

    def at(self, t: float) -> float:
        """The overlay's weight at flight time ``t`` (0 to 1)."""
        if t < self.t0:
            return 0.0
        if self.shape == "step":
            return 1.0
        if t > self.t0 + self.duration:
            return 0.0
        return 0.5 * (1.0 - math.cos(2.0 * math.pi * (t - self.t0) / self.duration))


class OverlaidWind:
    """A wind field (or calm air) plus overlays; same interface as ``WindField``."""

    def __init__(self, base=None) -> None:
        self.base = base
        self.overlays: list[Overlay] = []

    def add(self, overlay: Overlay) -> None:
        """Add an overlay from now on."""
        self.overlays.append(overlay)

    def mean(self, h_agl: float) -> tuple[float, float, float]:
        """The base model's mean wind at height ``h_agl``."""
        return self.base.mean(h_agl) if self.base is not None else (0.0, 0.0, 0.0)

    def velocity(self, h_agl: float, t: float, airspeed: float, dt: float):
        """The base wind plus every overlay, NED, m/s."""
        if self.base is not None:
            n, e, d = self.base.velocity(h_agl, t, airspeed, dt)
        else:
            n = e = d = 0.0
        for o in self.overlays:
            k = o.at(t)
            if k != 0.0:
                n += k * o.n
                e += k * o.e
                d += k * o.d
        return n, e, d

"""Apogee and main-deployment altitude from barometric pressure altitude alone."""

from __future__ import annotations


class ApogeeDetector:
    """Peak of pressure altitude with hysteresis.

    Apogee is declared once the altitude has climbed at least ``min_climb_m`` above the
    first sample and then fallen ``hysteresis_m`` below its maximum. ``apogee_time`` is
    the time of the maximum sample; ``detect_time`` the time the drop confirmed it.
    """

    def __init__(self, min_climb_m: float = 20.0, hysteresis_m: float = 5.0) -> None:
        self.min_climb_m = min_climb_m
        self.hysteresis_m = hysteresis_m
        self.ground_alt: float | None = None
        self.max_alt = -1e300
        self.max_time = 0.0
        self.apogee_time: float | None = None
        self.apogee_alt: float | None = None
        self.detect_time: float | None = None

    @property
    def detected(self) -> bool:
        """Whether apogee has been detected."""
        return self.detect_time is not None

    def update(self, t: float, alt: float) -> bool:
        """Feed one sample; True exactly once, on the sample that confirms apogee."""
        if alt != alt or self.detect_time is not None:
            return False
        if self.ground_alt is None:
            self.ground_alt = alt
        if alt > self.max_alt:
            self.max_alt = alt
            self.max_time = t
            return False
        if (
            self.max_alt - self.ground_alt >= self.min_climb_m
            and alt <= self.max_alt - self.hysteresis_m
        ):
            self.apogee_time = self.max_time
            self.apogee_alt = self.max_alt
            self.detect_time = t
            return True
        return False


class MainDeployDetector:
    """After apogee, fires once the pressure altitude above the first sample is ≤ ``alt_m``."""

    def __init__(self, alt_m: float) -> None:
        self.alt_m = alt_m
        self.fire_time: float | None = None

    def update(self, t: float, alt_agl: float, after_apogee: bool) -> bool:
        """True exactly once, on the first descending sample at or below the deploy height."""
        if self.fire_time is not None or not after_apogee or alt_agl != alt_agl:
            return False
        if alt_agl <= self.alt_m:
            self.fire_time = t
            return True
        return False

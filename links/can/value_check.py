"""Checks on every number read off the bus before anything uses it.

An actuator Status is taken only when all its numbers are possible for the servo that sent
it; otherwise the whole Status is refused, each bad field counted under
``status.FIELD.REASON`` (``nonfinite``, ``range``):

- ``position`` (servo side, rad): finite and inside the servo's travel
  ``[min_deg, max_deg]`` widened by ``margin_deg`` on each side (overshoot, trim);
- ``speed`` (rad/s) and ``force`` (N or N m): NaN means "not reported" and is accepted;
  infinite, or beyond ``MAX_SPEED_RAD_S`` / ``MAX_FORCE``, is refused;
- ``power_rating_pct``: 0..100, or 127 (unknown).

An ArrayCommand value from another commander (``fc-drives``) that is not finite is refused
(``array_command.value.nonfinite``); a finite one beyond the servo's travel (or beyond
+-1 unitless) is clipped to it and counted (``array_command.value.range``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from links.can.codec import POWER_UNKNOWN, ActuatorStatus
from links.can.config import CanServo

DEFAULT_MARGIN_DEG = 2.0
MAX_SPEED_RAD_S = 100.0  # 5,700 deg/s: ten times the fastest fin servo
MAX_FORCE = 1.0e4  # N or N m: far beyond any fin servo's stall load
_DEG = math.pi / 180.0


@dataclass(frozen=True, slots=True)
class ServoLimits:
    """What one servo can possibly report (servo side, rad)."""

    lo: float
    hi: float
    travel_lo: float
    travel_hi: float

    @classmethod
    def of(cls, servo: CanServo, margin_deg: float = DEFAULT_MARGIN_DEG) -> ServoLimits:
        """The limits of ``servo``, with ``margin_deg`` of slack for the reported position."""
        return cls(
            (servo.min_deg - margin_deg) * _DEG,
            (servo.max_deg + margin_deg) * _DEG,
            servo.min_deg * _DEG,
            servo.max_deg * _DEG,
        )

    def status_problems(self, d: ActuatorStatus) -> list[str]:
        """The refused fields of a Status as ``status.FIELD.REASON`` (empty: take it)."""
        bad = []
        pos = d.position
        if not math.isfinite(pos):
            bad.append("status.position.nonfinite")
        elif not self.lo <= pos <= self.hi:
            bad.append("status.position.range")
        for name, value, limit in (
            ("speed", d.speed, MAX_SPEED_RAD_S),
            ("force", d.force, MAX_FORCE),
        ):
            if value != value:
                continue  # NaN: not reported
            if math.isinf(value):
                bad.append(f"status.{name}.nonfinite")
            elif abs(value) > limit:
                bad.append(f"status.{name}.range")
        p = d.power_rating_pct
        if not (0 <= p <= 100 or p == POWER_UNKNOWN):
            bad.append("status.power_rating_pct.range")
        return bad

    def describe(self, d: ActuatorStatus, problems: list[str]) -> str:
        """A one-line reason for a refused Status, for the health event."""
        if "status.position.nonfinite" in problems:
            return f"Status position {d.position!r}: not a number"
        if "status.position.range" in problems:
            return (
                f"Status position {d.position:.6g} rad ({math.degrees(d.position):.6g} deg)"
                f" outside the travel {math.degrees(self.travel_lo):.1f}.."
                f"{math.degrees(self.travel_hi):.1f} deg"
            )
        fields = ", ".join(p.split(".")[1] for p in problems)
        return (
            f"Status with impossible {fields} (speed {d.speed!r}, force {d.force!r},"
            f" power {d.power_rating_pct})"
        )

    def command_angle(self, angle: float) -> tuple[float | None, str | None]:
        """(angle clipped to the travel, or None if refused; the problem key or None)."""
        if not math.isfinite(angle):
            return None, "array_command.value.nonfinite"
        if angle < self.travel_lo:
            return self.travel_lo, "array_command.value.range"
        if angle > self.travel_hi:
            return self.travel_hi, "array_command.value.range"
        return angle, None

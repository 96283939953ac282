"""Parachutes: a drag area that inflates over an opening time after its trigger."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Parachute:
    """``trigger``: ``apogee`` (plus ``delay`` s), ``burnout`` (plus ``delay`` s),
    ``altitude`` (descending through ``altitude`` m above the pad) or ``command`` only
    (fired by the flight computer). A flight-computer command also fires any chute.
    """

    name: str
    cd_area: float  # m^2, Cd times reference area, fully open
    open_time: float = 1.0  # s from trigger to fully open (linear inflation)
    trigger: str = "apogee"
    delay: float = 0.0
    altitude: float = 0.0


@dataclass(frozen=True)
class Recovery:
    """The chutes: a drogue and a main, each optional."""

    drogue: Parachute | None = None
    main: Parachute | None = None

    def chutes(self) -> tuple[Parachute, ...]:
        """The chutes present, drogue first."""
        return tuple(c for c in (self.drogue, self.main) if c is not None)


def open_fraction(t: float, t_fired: float | None, open_time: float) -> float:
    """0 before the trigger, rising linearly to 1 over ``open_time``."""
    if t_fired is None or t < t_fired:
        return 0.0
    if open_time <= 0.0:
        return 1.0
    return min(1.0, (t - t_fired) / open_time)

"""How the linear model's inputs (de, da, dr, TVC) map onto the flight model's ``Inputs``."""

from __future__ import annotations

from dataclasses import dataclass

from dynamics.aero.controls import fin_deflections
from dynamics.flight import FREE, Inputs
from dynamics.linear.statespace import input_names
from dynamics.linear.trim import ReferenceCondition
from dynamics.rocket import Airframe


@dataclass(frozen=True)
class ControlInputs:
    """The fin set driven by (de, da, dr), if any, and whether TVC columns are included.

    ``fin_index`` is the set's index in ``airframe.fins``; ``start`` its first slot in the
    flat per-fin deflection tuple. (de, da, dr) mix onto that one set exactly as the
    built-in control laws do (``dynamics.control.FinMixer``), without the travel limit.
    """

    airframe: Airframe
    fin_index: int | None
    start: int
    tvc: bool

    @property
    def names(self) -> tuple[str, ...]:
        """The input names, in B's column order."""
        return input_names(self.fin_index is not None, self.tvc)

    def mixing(self) -> tuple[tuple[float, ...], list[list[float]]]:
        """(roll angles of the set's fins in deg, M): fin k deflects sum_j M[k][j] u_j for
        u = (de, da, dr), from the mixer itself (delta_k = da - de cos(phi_k) -
        dr sin(phi_k), phi_k the fin's roll angle); empty without a fin set."""
        if self.fin_index is None:
            return (), []
        fins = self.airframe.fins[self.fin_index]
        cols = [fin_deflections(fins, *e) for e in ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0))]
        phis = tuple(fins.roll_offset_deg + 360.0 * k / fins.count for k in range(fins.count))
        clean = [[0.0 if abs(c[k]) < 1e-12 else c[k] for c in cols] for k in range(fins.count)]
        return phis, clean

    @property
    def fin_set(self) -> str:
        """The name of the fin set driven ('' without fins)."""
        return "" if self.fin_index is None else self.airframe.fins[self.fin_index].name

    def flight_inputs(self, ref: ReferenceCondition, u: list[float]) -> Inputs:
        """``Inputs`` for the reference controls plus the perturbation ``u``."""
        defl = list(ref.deflections)
        k = 0
        if self.fin_index is not None:
            de, da, dr = u[0], u[1], u[2]
            fins = self.airframe.fins[self.fin_index]
            for i, dk in enumerate(fin_deflections(fins, de, da, dr)):
                defl[self.start + i] += dk
            k = 3
        ty, tz = ref.tvc_pitch, ref.tvc_yaw
        if self.tvc:
            ty += u[k]
            tz += u[k + 1]
        return Inputs(tuple(defl), ty, tz, phase=FREE)


def control_inputs(airframe: Airframe, fin_set: str | None = None, tvc: bool = False):
    """The ``ControlInputs`` for ``fin_set`` (default: the first movable set; none if the
    rocket has no movable fins). ValueError if ``fin_set`` names no movable set.
    """
    start = 0
    found = None
    for i, fins in enumerate(airframe.fins):
        if fins.movable and (fin_set is None or fins.name == fin_set) and found is None:
            found = (i, start)
        start += fins.count
    if found is None:
        if fin_set is not None:
            movable = [f.name for f in airframe.fins if f.movable]
            raise ValueError(
                f"no movable fin set named {fin_set!r} (movable: {', '.join(movable) or 'none'})"
            )
        return ControlInputs(airframe, None, 0, tvc)
    return ControlInputs(airframe, found[0], found[1], tvc)

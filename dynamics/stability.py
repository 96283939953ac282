"""Static stability of a rocket before it flies: fins, and the margin over the burn.

A rocket is statically stable when its centre of pressure lies aft of its centre of
gravity (static margin (X_cp - X_cg) / d > 0, eq 57). A negative margin or a rocket with
no fins (the body alone puts its CP near the nose) is a rocket that turns broadside on
leaving the rail: the flight is still simulated, but the user must be told loudly.
"""

from __future__ import annotations

from dataclasses import dataclass

from dynamics.aero.model import AeroModel
from dynamics.mass import MassModel
from dynamics.rocket import Airframe

CHECK_MACH = 0.3  # the margin is quoted at a low subsonic Mach, like `analyze`'s default


@dataclass(frozen=True)
class StabilityCheck:
    """The smallest static margin from ignition to burnout at ``CHECK_MACH``, and why."""

    margin_cal: float
    t_s: float
    x_cg_m: float
    x_cp_m: float
    has_fins: bool
    mach: float = CHECK_MACH

    @property
    def negative(self) -> bool:
        """Whether the static margin is negative (unstable)."""
        return self.margin_cal < 0.0

    def warnings(self) -> list[str]:
        """What a user must hear before flying this rocket."""
        out = []
        if not self.has_fins:
            out.append("the rocket has no fins: nothing holds it nose-first (add a [[fins]] set)")
        if self.negative:
            out.append(
                f"negative static margin {self.margin_cal:.2f} cal at t = {self.t_s:.2f} s "
                f"(Mach {self.mach:g}): the CG ({self.x_cg_m:.3f} m) is aft of the CP "
                f"({self.x_cp_m:.3f} m); the rocket is statically unstable"
            )
        return out


def stability_check(airframe: Airframe, mass: MassModel, aero: AeroModel | None = None):
    """The static margin over the burn (ignition, burnout and the thrust breakpoints)."""
    aero = aero if aero is not None else AeroModel(airframe)
    times = sorted({0.0, mass.motor.burnout_time, *mass.motor.breakpoints})
    if len(times) > 50:  # a dense curve: the margin varies smoothly, 50 samples are plenty
        step = len(times) / 50.0
        times = [times[int(i * step)] for i in range(50)] + [times[-1]]
    x_cp = aero.x_cp(CHECK_MACH)
    worst = None
    for t in times:
        x_cg = mass.state(t)[1]
        sm = aero.static_margin(CHECK_MACH, x_cg)
        if worst is None or sm < worst[0]:
            worst = (sm, t, x_cg)
    sm, t, x_cg = worst
    return StabilityCheck(sm, t, x_cg, x_cp, bool(airframe.fins))

"""The energy audit: over unpowered flight, mechanical energy against the work of the forces.

After burnout and off the rail, the specific mechanical energy

    E = |v|^2 / 2 + omega^T I omega / (2 m) + Phi(h)

(v the inertial velocity, Phi the potential of the model's own gravity g(h)) changes only
by the work of the non-gravitational forces and moments, W = integral of F.v + M.omega
dt (aerodynamics, chutes; the wind's work is in it, so the audit holds in wind too).
Each step reports W by its own quadrature of the power at its stages, so the residual
E(t) - E(t_start) - W / m is the integration's error alone; exact integration keeps it
at zero. ``max_rise_j_per_kg`` is its largest value: energy the integration added. A
state change made outside the integration (a chute releasing the body's rates) moves the
reference with it. docs/equations.md, "Step control and the energy audit".
"""

from __future__ import annotations

import math

from dynamics import state as sv
from dynamics.flight import DESCENT, FREE

# The audit's tolerance: this share of the flight's specific energy at the audit's start,
# measured from the pad (v^2/2 + g0 h). The step control holds each step's error to 1e-6
# of the state (offline) and the HIL loop's 1 kHz RK4 to far less, so a flight within
# its tolerance stays 100 times inside this; a step the control could not follow (the
# fault this audit exists to catch) adds energy of the order of the energy itself.
AUDIT_SHARE = 1e-4
AUDIT_FLOOR = 1e-3  # J/kg: the smallest tolerance (a flight that barely leaves the pad)


class EnergyAudit:
    """The running audit of one flight, updated by ``Simulation`` after every step."""

    def __init__(self, model) -> None:
        self.model = model
        self.burnout = model.motor.burnout_time
        self.h_site = model.site.altitude
        self.active = False
        self.max_rise = 0.0
        self.max_loss = 0.0
        self.t_max_rise: float | None = None
        self.t_start: float | None = None
        self.tolerance = AUDIT_FLOOR
        self._ref = 0.0  # E at the start plus the work since, J/kg
        self._last: list[float] | None = None  # the state the last audited step ended on
        self._mass = 1.0
        self._inertia = (0.0,) * 6
        self._paused = False  # a staged flight's next stage burns: resume after its burnout

    def energy(self, s: list[float]) -> float:
        """Specific mechanical energy of state ``s`` (J/kg), after burnout."""
        u, v, w, p, q, r = s[sv.U], s[sv.V], s[sv.W], s[sv.P], s[sv.Q], s[sv.R]
        i00, i01, i02, i11, i12, i22 = self._inertia
        rot = (
            p * (i00 * p + i01 * q + i02 * r)
            + q * (i01 * p + i11 * q + i12 * r)
            + r * (i02 * p + i12 * q + i22 * r)
        )
        return 0.5 * (u * u + v * v + w * w + rot / self._mass) + self.model.potential_at(
            self.h_site - s[sv.D]
        )

    def update(
        self, phase: str, t0: float, s0: list[float], t1: float, s1: list[float], work: float
    ) -> None:
        """Take one step from (t0, s0) to (t1, s1) flown in ``phase``, ``work`` J done on
        the body by the non-gravitational forces and moments over it."""
        if t0 < self.burnout or phase not in (FREE, DESCENT):
            return
        if not self.active:
            self._start(t0, s0)
        elif self._paused:  # past a later stage's burn: the residual carries over it
            residual = self.energy(self._last) - self._ref
            self._set_mass(t0)
            self._ref = self.energy(s0) - residual
            self._paused = False
            self._widen(s0)
        elif s0 != self._last:  # changed between steps: the reference moves with it
            self._ref += self.energy(s0) - self.energy(self._last)
        self._ref += work / self._mass
        residual = self.energy(s1) - self._ref
        self._last = list(s1)  # a copy: the state may be changed in place between steps
        if residual > self.max_rise:
            self.max_rise, self.t_max_rise = residual, t1
        if -residual > self.max_loss:
            self.max_loss = -residual

    def rebase(
        self,
        model,
        t: float,
        s_old: list[float],
        s_plain: list[float],
        s_new: list[float],
        work: float,
    ) -> None:
        """The body changed at ``t`` (a stage dropped away; ``dynamics.staging``): from
        ``s_old`` of the old body to ``s_plain`` of ``model``'s (the same rigid motion),
        then ``s_new`` after ``work`` J/kg done on it (a separation impulse). The residual
        carries over: the reference becomes the new body's energy in ``s_plain`` plus the
        work, less the residual so far, so a jump that is not the work shows. While the
        new body's motors burn the audit waits (its mass changes) and resumes after."""
        self.model = model
        self.burnout = model.motor.burnout_time
        if not self.active:
            return
        residual = self.energy(s_old) - self._ref
        self._set_mass(t)
        self._ref = self.energy(s_plain) + work - residual
        self._last = list(s_new)
        self._paused = self.burnout > t
        self._widen(s_new)

    def _set_mass(self, t: float) -> None:
        m, _, ixx, iyy, izz, ixy, ixz, iyz = self.model.mass.state(t)
        self._mass = m
        self._inertia = (ixx, ixy, ixz, iyy, iyz, izz)

    def _widen(self, s: list[float]) -> None:
        """The tolerance for the energy of state ``s`` if larger (a stage's burn added it)."""
        scale = self.energy(s) - self.model.potential_at(self.h_site)
        self.tolerance = max(self.tolerance, AUDIT_SHARE * abs(scale))

    def _start(self, t0: float, s0: list[float]) -> None:
        self._set_mass(t0)
        self.active = True
        self.t_start = t0
        self._ref = e0 = self.energy(s0)
        scale = e0 - self.model.potential_at(self.h_site)  # from the pad
        self.tolerance = max(AUDIT_FLOOR, AUDIT_SHARE * abs(scale))

    @property
    def within_tolerance(self) -> bool:
        """No rise beyond the tolerance (a finite audit)."""
        return math.isfinite(self.max_rise) and self.max_rise <= self.tolerance

    def result(self) -> dict:
        """The ``energy_audit`` summary key."""
        return {
            "max_rise_j_per_kg": self.max_rise,
            "t_s": self.t_max_rise,
            "tolerance": self.tolerance,
            "within_tolerance": self.within_tolerance,
            "max_loss_j_per_kg": self.max_loss,
            "from_t_s": self.t_start,
        }

    def warning(self) -> str | None:
        """The line a flight past its tolerance must print, else None."""
        if self.within_tolerance:
            return None
        return (
            f"the integration added energy: +{self.max_rise:.3g} J/kg beyond the work of the "
            f"forces at t = {self.t_max_rise:.2f} s (tolerance {self.tolerance:.3g} J/kg, "
            "energy_audit): the flight's figures cannot be trusted; fly it with shorter "
            "steps (fly: without --fixed-step, or a smaller --rtol; run: a higher [hil] "
            "rate_hz)"
        )

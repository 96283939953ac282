"""A solid motor from its thrust curve: thrust, impulse, propellant left, grain inertia.

Times given to a ``Motor`` are simulation times; the curve starts at ``ignition_delay``.
Thrust is the linear interpolation of the curve points (a curve whose first point is
after 0 s starts from an implicit (0 s, 0 N), as RASP files do). The delivered impulse is
integrated exactly (piecewise quadratic), so lookups are one bisection on the curve's
own times, with no resampling error.

Propellant burns in proportion to the impulse delivered (constant effective exhaust
velocity): m_p(t) = m_p0 (1 - I(t) / I_total).

The grain is a hollow cylinder of the motor's outer diameter and length, burning from
the inside out. Its density is set so that it fills the motor envelope at ignition (core
radius 0), so r_i(t)^2 = R^2 (1 - m_p / m_p0). The casing is a thin-walled tube of the
motor's dry mass. Both are centred on the motor station, so the motor's own CG does not
move; the rocket's CG moves because the motor's mass changes.
"""

from __future__ import annotations

import bisect

from dynamics.rocket import MotorSpec


class Motor:
    """Thrust and mass properties of one motor over simulation time."""

    __slots__ = (
        "name",
        "ignition_delay",
        "burn_time",
        "burnout_time",
        "total_impulse",
        "propellant_mass0",
        "dry_mass",
        "position",
        "length",
        "radius",
        "_t",
        "_thrust",
        "_slope",
        "_cum",
        "_casing_ixx",
        "_casing_iyy",
    )

    def __init__(self, spec: MotorSpec) -> None:
        pts = [(float(t), float(f)) for t, f in spec.thrust]
        if len(pts) < 2:
            raise ValueError(f"motor {spec.name!r}: thrust curve needs at least two points")
        if pts[0][0] < 0.0:
            raise ValueError(f"motor {spec.name!r}: thrust curve starts before 0 s")
        if pts[0][0] > 0.0:
            pts.insert(0, (0.0, 0.0))
        for (t0, _), (t1, f1) in zip(pts, pts[1:], strict=False):
            if t1 <= t0:
                raise ValueError(f"motor {spec.name!r}: thrust curve times must increase")
            if f1 < 0.0:
                raise ValueError(f"motor {spec.name!r}: negative thrust at {t1} s")
        self._t = tuple(t for t, _ in pts)
        self._thrust = tuple(f for _, f in pts)
        self._slope = tuple(
            (f1 - f0) / (t1 - t0) for (t0, f0), (t1, f1) in zip(pts, pts[1:], strict=False)
        )
        cum = [0.0]
        for (t0, f0), (t1, f1) in zip(pts, pts[1:], strict=False):
            cum.append(cum[-1] + 0.5 * (f0 + f1) * (t1 - t0))
        self._cum = tuple(cum)
        self.total_impulse = cum[-1]
        if self.total_impulse <= 0.0:
            raise ValueError(f"motor {spec.name!r}: thrust curve has no impulse")
        self.name = spec.name
        self.ignition_delay = float(spec.ignition_delay)
        self.burn_time = self._t[-1]
        self.burnout_time = self.ignition_delay + self.burn_time
        self.propellant_mass0 = float(spec.propellant_mass)
        self.dry_mass = float(spec.dry_mass)
        self.position = float(spec.position)
        self.length = float(spec.length)
        self.radius = 0.5 * float(spec.diameter)
        r2, l2 = self.radius * self.radius, self.length * self.length
        self._casing_ixx = self.dry_mass * r2  # thin-walled tube: m R^2
        self._casing_iyy = self.dry_mass * (0.5 * r2 + l2 / 12.0)  # m (R^2/2 + L^2/12)

    @property
    def peak_thrust(self) -> float:
        """Largest thrust of the curve (N)."""
        return max(self._thrust)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Simulation times of the thrust curve's points (ignition delay included)."""
        return tuple(self.ignition_delay + t for t in self._t)

    def thrust(self, t: float) -> float:
        """Thrust (N) at simulation time ``t``."""
        tau = t - self.ignition_delay
        if tau < 0.0 or tau >= self.burn_time:
            return 0.0
        i = bisect.bisect_right(self._t, tau) - 1
        return self._thrust[i] + self._slope[i] * (tau - self._t[i])

    def impulse(self, t: float) -> float:
        """Impulse (N s) delivered from ignition up to simulation time ``t``."""
        tau = t - self.ignition_delay
        if tau <= 0.0:
            return 0.0
        if tau >= self.burn_time:
            return self.total_impulse
        i = bisect.bisect_right(self._t, tau) - 1
        dt = tau - self._t[i]
        return self._cum[i] + dt * (self._thrust[i] + 0.5 * self._slope[i] * dt)

    def propellant_mass(self, t: float) -> float:
        """Propellant (kg) left at ``t``: m_p0 (1 - I(t) / I_total)."""
        return self.propellant_mass0 * (1.0 - self.impulse(t) / self.total_impulse)

    def mass_flow(self, t: float) -> float:
        """Propellant consumption rate (kg/s, >= 0): m_p0 F(t) / I_total."""
        return self.propellant_mass0 * self.thrust(t) / self.total_impulse

    def mass(self, t: float) -> float:
        """Motor mass (casing and propellant left), kg."""
        return self.dry_mass + self.propellant_mass(t)

    def grain_inner_radius(self, t: float) -> float:
        """Core radius of the grain (m): 0 at ignition, the outer radius at burnout."""
        if self.propellant_mass0 <= 0.0:
            return self.radius
        frac = 1.0 - self.propellant_mass(t) / self.propellant_mass0
        return self.radius * max(frac, 0.0) ** 0.5

    def inertia(self, t: float) -> tuple[float, float, float]:
        """(mass, I_axial, I_transverse) of the motor about its own centre, kg and kg m^2."""
        mp = self.propellant_mass(t)
        r2 = self.radius * self.radius
        ri2 = r2 * (1.0 - mp / self.propellant_mass0) if self.propellant_mass0 > 0.0 else r2
        s = r2 + ri2
        # hollow cylinder: I_axial = m (R^2 + r^2) / 2, I_trans = m (3 (R^2 + r^2) + L^2) / 12
        ixx = 0.5 * mp * s + self._casing_ixx
        iyy = mp * (3.0 * s + self.length * self.length) / 12.0 + self._casing_iyy
        return self.dry_mass + mp, ixx, iyy

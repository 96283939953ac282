"""Mass properties of the whole rocket (structure plus motor) over time.

The structure's inertia tensor is given about its own CG in body axes (FRD); the motor
sits on the body axis. Every offset between the parts is along body x, so the
parallel-axis theorem I_cg = sum(I_i + m_i (|d|^2 E - d d^T)) adds m_i d_i^2 to the
transverse moments only, and the sign of x (body x forward, stations aft) drops out.

Products of inertia are the tensor's own off-diagonal elements (``ixy`` is I[0][1]),
which is what I dw/dt + w x (I w) = M uses. Everything is evaluated in closed form from
the motor's propellant mass, so values are exact at every time (no time grid to
interpolate), including at ignition and after burnout.
"""

from __future__ import annotations

from dynamics.motor import Motor
from dynamics.rocket import Matrix3, MotorSpec, StructureMass


class MassModel:
    """Mass, CG station and inertia tensor about the CG, as functions of time."""

    __slots__ = ("structure", "motor", "_ms", "_xs", "_is", "_last_t", "_last", "_burnt")

    def __init__(self, structure: StructureMass, motor: MotorSpec) -> None:
        self.structure = structure
        self.motor = Motor(motor)
        self._ms = float(structure.mass)
        self._xs = float(structure.cg)
        self._is = tuple(tuple(float(v) for v in row) for row in structure.inertia)
        self._last_t = float("nan")
        self._last: tuple[float, ...] = ()
        self._burnt: tuple[float, ...] | None = None  # the state after burnout (constant)

    def state(self, t: float) -> tuple[float, float, float, float, float, float, float, float]:
        """(mass, x_cg, Ixx, Iyy, Izz, Ixy, Ixz, Iyz) at ``t``: the hot-path accessor."""
        if t == self._last_t:
            return self._last  # type: ignore[return-value]
        burnt = t >= self.motor.burnout_time
        if burnt and self._burnt is not None:
            return self._burnt  # type: ignore[return-value]
        mm, m_ixx, m_iyy = self.motor.inertia(t)
        ms, xs, ist = self._ms, self._xs, self._is
        xm = self.motor.position
        m = ms + mm
        x_cg = (ms * xs + mm * xm) / m
        ds = xs - x_cg
        dm = xm - x_cg
        shift = ms * ds * ds + mm * dm * dm
        out = (
            m,
            x_cg,
            ist[0][0] + m_ixx,
            ist[1][1] + m_iyy + shift,
            ist[2][2] + m_iyy + shift,
            ist[0][1],
            ist[0][2],
            ist[1][2],
        )
        self._last_t = t
        self._last = out
        if burnt:  # no propellant left from here on: the same numbers at every later t
            self._burnt = out
        return out

    def at(self, t: float) -> tuple[float, float, Matrix3]:
        """(mass kg, CG station m, 3x3 inertia tensor about the CG in body axes kg m^2)."""
        m, x_cg, ixx, iyy, izz, ixy, ixz, iyz = self.state(t)
        ist = self._is
        inertia = (
            (ixx, ixy, ixz),
            (ist[1][0], iyy, iyz),
            (ist[2][0], ist[2][1], izz),
        )
        return m, x_cg, inertia

    def mass(self, t: float) -> float:
        """Mass at time ``t``, kg."""
        return self.state(t)[0]

    def x_cg(self, t: float) -> float:
        """CG station from the nose tip at ``t``, m."""
        return self.state(t)[1]

    def ixx(self, t: float) -> float:
        """Roll inertia about the CG at ``t``, kg m^2."""
        return self.state(t)[2]

    def iyy(self, t: float) -> float:
        """Pitch inertia about the CG at ``t``, kg m^2."""
        return self.state(t)[3]

    def izz(self, t: float) -> float:
        """Yaw inertia about the CG at ``t``, kg m^2."""
        return self.state(t)[4]

    def ixy(self, t: float) -> float:
        """Product of inertia xy at ``t``, kg m^2."""
        return self.state(t)[5]

    def ixz(self, t: float) -> float:
        """Product of inertia xz at ``t``, kg m^2."""
        return self.state(t)[6]

    def iyz(self, t: float) -> float:
        """Product of inertia yz at ``t``, kg m^2."""
        return self.state(t)[7]

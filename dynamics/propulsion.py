"""Motor clusters and the mass of a stack: thrust, its force and moment, mass properties.

A ``Propulsion`` is every motor aboard a stack: the lit clusters (the bottom stage's)
push, the others ride along as mass. Each motor of a cluster sits at radius rho and
azimuth phi (from body +y toward +z), its thrust line canted by c toward the axis, so
its unit thrust direction in body axes (FRD) is f = (cos c, -sin c cos phi, -sin c sin phi)
and it acts at its nozzle r = (x_cg - X_n, rho cos phi, rho sin phi) about the CG
(stations aft, body x forward). The cluster's load is sum T f and sum r x (T f): zero
moment for a full symmetric cluster, the misalignment moment of the asymmetry when
motors fail to light. ``StackMass`` sums the structures and motors by the parallel-axis
theorem, I = sum (I_i + m_i (|d|^2 E - d d^T)), about the on-axis point x_cg (the small
lateral CG offset of a failed motor's unburnt propellant, rho m_p / m, is left out).
"""

from __future__ import annotations

import math

from dynamics.motor import Motor
from dynamics.rocket import MotorCluster, StructureMass


class _ClusterLoads:
    """One cluster's thrust loads per newton of one motor's thrust (see the module)."""

    __slots__ = ("motor", "x_nozzle", "fx", "fy", "fz", "roll", "b", "e", "lit")

    def __init__(self, cluster: MotorCluster) -> None:
        self.motor = Motor(cluster.motor)
        self.x_nozzle = cluster.motor.nozzle_position
        c = math.radians(cluster.cant_deg)
        fx = fy = fz = roll = b = e = 0.0
        lit = 0
        for y, z, phi, k in _positions(cluster):
            if k in cluster.failed:
                continue
            ux, uy, uz = math.cos(c), -math.sin(c) * math.cos(phi), -math.sin(c) * math.sin(phi)
            fx, fy, fz = fx + ux, fy + uy, fz + uz
            roll += y * uz - z * uy
            b += z * ux
            e += y * ux
            lit += 1
        self.fx, self.fy, self.fz, self.roll, self.b, self.e, self.lit = fx, fy, fz, roll, b, e, lit


def _positions(cluster: MotorCluster):
    """(y, z, azimuth, index) of each motor of a cluster."""
    for k in range(cluster.count):
        phi = math.radians(cluster.roll_offset_deg) + 2.0 * math.pi * k / cluster.count
        rho = cluster.radial_position
        yield rho * math.cos(phi), rho * math.sin(phi), phi, k


class Propulsion:
    """Every motor of a stack: ``lit`` clusters push (from their own ignition delay),
    ``riding`` ones are mass only. Duck-types ``dynamics.motor.Motor`` where the flight
    reads it (thrust, burnout, breakpoints)."""

    def __init__(self, lit: tuple[MotorCluster, ...], riding: tuple[MotorCluster, ...] = ()):
        if not lit:
            raise ValueError("a stack needs at least one lit motor cluster")
        self.lit = lit
        self.riding = riding
        self._loads = tuple(_ClusterLoads(c) for c in lit)
        self._lit_motors = tuple(x.motor for x in self._loads if x.lit)
        motors = tuple(x.motor for x in self._loads)
        self.name = "+".join(f"{c.count}x{c.motor.name}" for c in lit)
        self.ignition_delay = min(m.ignition_delay for m in motors)
        burning = self._lit_motors or motors
        self.burnout_time = max(m.burnout_time for m in burning)
        self.total_impulse = sum(x.lit * x.motor.total_impulse for x in self._loads)
        self.peak_thrust = sum(x.fx * x.motor.peak_thrust for x in self._loads)
        self.position = lit[0].motor.position
        self.diameter = lit[0].motor.diameter

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Every lit motor's thrust-curve times (its ignition delay included)."""
        out: set[float] = set()
        for m in self._lit_motors:
            out.update(m.breakpoints)
            out.add(m.burnout_time)
        return tuple(sorted(out))

    @property
    def nozzle_area(self) -> float:
        """Exit area of the lit motors (about 80 % of each case's diameter), m^2."""
        return sum(
            x.lit * math.pi * (0.4 * c.motor.diameter) ** 2
            for x, c in zip(self._loads, self.lit, strict=True)
        )

    def thrust(self, t: float) -> float:
        """Axial thrust (N) at ``t``: the sum over the lit motors of T cos(cant)."""
        total = 0.0
        for x in self._loads:
            if x.lit:
                total += x.fx * x.motor.thrust(t)
        return total

    def loads(self, t: float, x_cg: float) -> tuple[float, float, float, float, float, float]:
        """(Fx, Fy, Fz, L, M, N) of the thrust at ``t`` in body axes about the CG at
        station ``x_cg``: sum over the motors of T f and r x T f (module docstring)."""
        fx = fy = fz = mx = my = mz = 0.0
        for c in self._loads:
            if not c.lit:
                continue
            thrust = c.motor.thrust(t)
            if thrust == 0.0:
                continue
            arm = x_cg - c.x_nozzle  # body x of the nozzles about the CG (< 0: aft)
            fx += thrust * c.fx
            fy += thrust * c.fy
            fz += thrust * c.fz
            mx += thrust * c.roll
            my += thrust * (c.b - arm * c.fz)
            mz += thrust * (arm * c.fy - c.e)
        return fx, fy, fz, mx, my, mz


class StackMass:
    """Mass, CG station and inertia tensor about the CG of structures and motor clusters
    (the lit ones burning, the riding and failed ones full), as ``MassModel.state``."""

    def __init__(self, structures: tuple[StructureMass, ...], propulsion: Propulsion) -> None:
        self.motor = propulsion
        self._fixed = []  # (m, x, y, z, I 3x3) of the parts whose mass does not change
        self._burning = []  # (Motor, x, y, z) of the lit motors
        for st in structures:
            self._fixed.append((st.mass, st.cg, 0.0, 0.0, st.inertia))
        for cluster, loads in zip(propulsion.lit, propulsion._loads, strict=True):
            for y, z, _, k in _positions(cluster):
                if k in cluster.failed:
                    self._fixed.append(_full_motor(loads.motor, y, z))
                else:
                    self._burning.append((loads.motor, loads.motor.position, y, z))
        for cluster in propulsion.riding:
            motor = Motor(cluster.motor)
            for y, z, _, _ in _positions(cluster):
                self._fixed.append(_full_motor(motor, y, z))
        self._last_t = math.nan
        self._last: tuple[float, ...] = ()

    def state(self, t: float) -> tuple[float, float, float, float, float, float, float, float]:
        """(mass, x_cg, Ixx, Iyy, Izz, Ixy, Ixz, Iyz) at ``t``."""
        if t == self._last_t:
            return self._last  # type: ignore[return-value]
        parts = list(self._fixed)
        for motor, x, y, z in self._burning:
            mm, ixx, iyy = motor.inertia(t)
            parts.append((mm, x, y, z, ((ixx, 0.0, 0.0), (0.0, iyy, 0.0), (0.0, 0.0, iyy))))
        out = parallel_axis_sum(parts)
        self._last_t, self._last = t, out
        return out

    def at(self, t: float):
        """(mass kg, CG station m, 3x3 inertia tensor about the CG), as ``MassModel.at``."""
        m, x_cg, ixx, iyy, izz, ixy, ixz, iyz = self.state(t)
        return m, x_cg, ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))

    def mass(self, t: float) -> float:
        """Mass at ``t``, kg."""
        return self.state(t)[0]

    def x_cg(self, t: float) -> float:
        """CG station at ``t``, m."""
        return self.state(t)[1]


def _full_motor(motor: Motor, y: float, z: float):
    """A motor that never burns: its full mass and inertia at its station."""
    mm, ixx, iyy = motor.inertia(-1.0)  # before any ignition: all propellant aboard
    return (mm, motor.position, y, z, ((ixx, 0.0, 0.0), (0.0, iyy, 0.0), (0.0, 0.0, iyy)))


def parallel_axis_sum(parts) -> tuple[float, float, float, float, float, float, float, float]:
    """(mass, x_cg, Ixx, Iyy, Izz, Ixy, Ixz, Iyz) of parts (m, station, y, z, I about
    their own CG): the CG held on the axis at the mass-weighted station, each part's
    offset d = (x_cg - station, y, z) in body axes."""
    m = sum(p[0] for p in parts)
    x_cg = sum(p[0] * p[1] for p in parts) / m
    ixx = iyy = izz = ixy = ixz = iyz = 0.0
    for mi, xi, yi, zi, ii in parts:
        dx, dy, dz = x_cg - xi, yi, zi
        d2 = dx * dx + dy * dy + dz * dz
        ixx += ii[0][0] + mi * (d2 - dx * dx)
        iyy += ii[1][1] + mi * (d2 - dy * dy)
        izz += ii[2][2] + mi * (d2 - dz * dz)
        ixy += ii[0][1] - mi * dx * dy
        ixz += ii[0][2] - mi * dx * dz
        iyz += ii[1][2] - mi * dy * dz
    return m, x_cg, ixx, iyy, izz, ixy, ixz, iyz

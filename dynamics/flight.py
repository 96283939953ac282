"""The nonlinear 6DOF equations of motion: one physics function for every integrator.

State ``s`` (13 floats): NED position of the CG (n, e, d) in m about the foot of the rail,
body-axis inertial velocity (u, v, w), unit quaternion body -> NED (q0..q3), body rates
(p, q, r). Translational: m (dV/dt + w x V) = F_aero + F_thrust + m g (eqs 11-13 with
errata 1); rotational in tensor form I dw/dt + w x (I w) = M (errata 2), quasi-rigid
(errata 9: neither the I-dot w term nor jet damping); position dr/dt = R V (errata 3).

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dynamics.aero.drag import DragTable
from dynamics.aero.model import AeroModel
from dynamics.atmosphere import Atmosphere
from dynamics.gravity import Gravity
from dynamics.integrators import rk4
from dynamics.launch import LaunchSite
from dynamics.mass import MassModel
from dynamics.propulsion import Propulsion, StackMass
from dynamics.quaternion import dcm
from dynamics.rocket import Airframe, MotorSpec, StructureMass

RAIL, FREE, DESCENT, LANDED = "rail", "free", "descent", "landed"
V_MIN = 0.5  # m/s: below this airspeed the aerodynamic angles are undefined (errata 16)


@dataclass(slots=True)
class Inputs:
    """What is held constant over one step: control surfaces, TVC, gust, chute drag area.

    ``wind_*`` is the turbulent part only (held over the step); the mean wind profile is
    evaluated at every stage's altitude through ``FlightModel.mean_wind``. A chute that is
    inflating grows linearly in time: its drag area at stage time t is ``chute_cd_area +
    chute_cd_rate (t - t_start)`` (steps end where an inflation ends, so this is exact).
    """

    deflections: tuple[float, ...]
    tvc_pitch: float = 0.0  # rad, errata 20: + gives dF_z = -T delta at the nozzle
    tvc_yaw: float = 0.0  # rad, + gives dF_y = +T delta
    wind_n: float = 0.0
    wind_e: float = 0.0
    wind_d: float = 0.0
    chute_cd_area: float = 0.0
    phase: str = RAIL
    chute_cd_rate: float = 0.0  # m^2/s while a chute inflates
    t_start: float = 0.0  # the step's start time, where chute_cd_area holds
    power_on: bool | None = None  # the motor's power state over the step; None: thrust > 0


@dataclass(slots=True)
class Evaluation:
    """What one evaluation of the equations of motion found at one (t, s): mass
    properties, air data, forces and angular accelerations (for logs and sensors), body
    axes unless noted. ``FlightModel.evaluate`` returns one with the derivative."""

    mass: float = 0.0
    x_cg: float = 0.0
    thrust: float = 0.0
    airspeed: float = 0.0
    mach: float = 0.0
    alpha: float = 0.0
    beta: float = 0.0
    qbar: float = 0.0
    rho: float = 0.0
    pressure: float = 0.0
    temperature: float = 0.0
    speed_of_sound: float = 340.0
    fx: float = 0.0  # total non-gravitational force (= m * specific force), N
    fy: float = 0.0
    fz: float = 0.0
    pdot: float = 0.0
    qdot: float = 0.0
    rdot: float = 0.0
    gravity: float = 9.80665
    power: float = 0.0  # W: the non-gravitational forces' and moments' power (F.v + M.omega)


@dataclass(frozen=True)
class PhysicsOptions:
    """Switches for verification runs: aerodynamics off (vacuum), uniform gravity g0."""

    aerodynamics: bool = True
    uniform_gravity: float | None = None  # m/s^2; None = WGS-84 normal gravity, 1/r^2


class FlightModel:
    """Precomputed models of one rocket in one environment, and its derivative function."""

    def __init__(
        self,
        airframe: Airframe,
        structure: StructureMass,
        motor: MotorSpec,
        site: LaunchSite,
        temperature_offset: float = 0.0,
        options: PhysicsOptions = PhysicsOptions(),  # noqa: B008 (frozen)
        *,
        pressure_scale: float = 1.0,
        propulsion: Propulsion | None = None,
        structures: tuple[StructureMass, ...] = (),
    ) -> None:
        self.options = options
        self.airframe = airframe
        self.site = site
        self.aero = AeroModel(airframe)
        self._cluster = propulsion  # a stack's motors (dynamics.propulsion), or None
        self._thrust_loads = (0.0,) * 6
        if propulsion is None:
            self.mass = MassModel(structure, motor)
            nozzle_area = math.pi * (0.5 * motor.diameter * 0.8) ** 2  # exit ~ 80 % of the case
            self.x_nozzle = motor.nozzle_position
        else:  # a stack: its structures, its motor clusters (thrust loads per time)
            self.mass = StackMass(structures, propulsion)
            nozzle_area = propulsion.nozzle_area
            self.x_nozzle = propulsion.lit[0].motor.nozzle_position
        self.motor = self.mass.motor
        self.atmosphere = Atmosphere(temperature_offset, pressure_scale)
        self.gravity = Gravity(site.latitude)
        self.drag = DragTable(airframe, nozzle_area)  # power on and off: one table
        self.sref = airframe.reference_area
        self.rail_dir = site.rail_direction()
        self.rail_travel = site.rail_travel(airframe.length)
        self.n_fins = sum(f.count for f in airframe.fins)
        self.neutral = (0.0,) * self.n_fins
        self._scratch = Evaluation()  # what a bare ``derivatives`` call finds: never read
        self.mean_wind = None  # callable h_agl -> (n, e, d), set by the simulation
        self._at_t = float("nan")  # the time of ``_at_val``: (mass properties, thrust)
        self._at_val = None
        g0 = options.uniform_gravity
        self._gravity_at = self.gravity.at if g0 is None else (lambda _h: g0)
        self._burnout = self.motor.burnout_time
        self._mass_burnt = None  # mass, CG and inertia after burnout: constant

    def _time_dependent(self, t: float) -> None:
        """``_at_val`` for time ``t``: ((mass, CG, inertia (6 unique entries), its
        inverse), thrust); ``derivatives`` asks again only for another t (RK4's two middle
        stages share one)."""
        self._at_t, self._at_val = t, (self._mass_at(t), self.motor.thrust(t))
        if self._cluster is not None:
            self._thrust_loads = self._cluster.loads(t, self._at_val[0][1])

    def _mass_at(self, t: float):
        """Mass, CG, inertia (6 unique entries) and its inverse at ``t``."""
        if t >= self._burnout and self._mass_burnt is not None:
            return self._mass_burnt
        m, x_cg, ixx, iyy, izz, ixy, ixz, iyz = self.mass.state(t)
        # symmetric 3x3 inverse by cofactors
        c00 = iyy * izz - iyz * iyz
        c01 = ixz * iyz - ixy * izz
        c02 = ixy * iyz - ixz * iyy
        c11 = ixx * izz - ixz * ixz
        c12 = ixy * ixz - ixx * iyz
        c22 = ixx * iyy - ixy * ixy
        det = ixx * c00 + ixy * c01 + ixz * c02
        inv = (c00 / det, c01 / det, c02 / det, c11 / det, c12 / det, c22 / det)
        val = (m, x_cg, (ixx, ixy, ixz, iyy, iyz, izz), inv)
        if t >= self._burnout:
            self._mass_burnt = val
        return val

    def gravity_at(self, h: float) -> float:
        """Gravity (m/s^2) at height ``h`` above sea level, as the physics flies it."""
        return self._gravity_at(h)

    def potential_at(self, h: float) -> float:
        """Gravity's potential energy per kg (J/kg) at height ``h`` above sea level, above
        sea level's: the integral of ``gravity_at`` (g0 R h / (R + h) for the inverse-square
        law, g0 h for uniform gravity)."""
        g0 = self.options.uniform_gravity
        if g0 is not None:
            return g0 * h
        grav = self.gravity
        return grav.g0 * grav.radius * h / (grav.radius + h)

    def density_at(self, h: float) -> float:
        """Air density (kg/m^3) at height ``h`` above sea level."""
        return self.atmosphere.at_clamped(h)[2]

    # -- the physics function -----------------------------------------------------------
    def evaluate(self, t: float, s: list[float], inp: Inputs) -> tuple[list[float], Evaluation]:
        """ds/dt at time t for state s and inputs ``inp``, and the loads found there."""
        loads = Evaluation()
        return self.derivatives(t, s, inp, loads), loads

    def derivatives(
        self, t: float, s: list[float], inp: Inputs, loads: Evaluation | None = None
    ) -> list[float]:
        """ds/dt at time t for state s and inputs held over the step; what it finds on the
        way is written to ``loads`` when given (``evaluate`` is the usual way to get it)."""
        n, e, d, u, v, w, q0, q1, q2, q3, p, q, r = s
        ev = self._scratch if loads is None else loads
        if t != self._at_t:
            self._time_dependent(t)
        (mass, x_cg, inertia, inv), thrust = self._at_val
        ev.mass = mass
        ev.x_cg = x_cg
        ev.thrust = thrust
        rm = dcm(q0, q1, q2, q3)
        h = self.site.altitude - d
        temp, pres, rho, a_snd, mu = self.atmosphere.at_clamped(h)
        g = self._gravity_at(h)
        ev.gravity = g
        ev.rho, ev.pressure, ev.temperature, ev.speed_of_sound = rho, pres, temp, a_snd
        # air-relative velocity in body axes: V - R^T wind
        wn, we, wd = inp.wind_n, inp.wind_e, inp.wind_d
        if self.mean_wind is not None:
            mn, me, md = self.mean_wind(-d)
            wn, we, wd = wn + mn, we + me, wd + md
        ur = u - (rm[0] * wn + rm[3] * we + rm[6] * wd)
        vr = v - (rm[1] * wn + rm[4] * we + rm[7] * wd)
        wr = w - (rm[2] * wn + rm[5] * we + rm[8] * wd)
        vair = math.sqrt(ur * ur + vr * vr + wr * wr)
        mach = vair / a_snd
        ev.airspeed, ev.mach = vair, mach
        ev.qbar = 0.5 * rho * vair * vair
        if vair > V_MIN:
            ev.alpha = math.atan2(wr, ur)
            ev.beta = math.asin(max(-1.0, min(1.0, vr / vair)))
        else:
            ev.alpha = ev.beta = 0.0
        phase = inp.phase
        # gravity in body axes: R^T (0, 0, g)
        gx, gy, gz = rm[6] * g, rm[7] * g, rm[8] * g

        if phase == DESCENT:
            # Under a chute the flight is a point mass (attitude and rates frozen): drag of
            # the chute and of the body, along the air-relative velocity.
            re_m = rho * vair / mu
            cd0 = self.drag.cd0(mach, re_m, False)
            body_cda = cd0 * self.sref if self.options.aerodynamics else 0.0
            chute = inp.chute_cd_area
            if inp.chute_cd_rate != 0.0:
                chute += inp.chute_cd_rate * (t - inp.t_start)
            k = -0.5 * rho * vair * (chute + body_cda)
            fx, fy, fz = k * ur, k * vr, k * wr
            ev.fx, ev.fy, ev.fz = fx, fy, fz
            ev.power = fx * u + fy * v + fz * w
            du = fx / mass + gx
            dv = fy / mass + gy
            dw = fz / mass + gz
            return self._pack(rm, u, v, w, du, dv, dw, 0.0, 0.0, 0.0, q0, q1, q2, q3, 0.0, 0.0, 0.0)

        re_m = rho * vair / mu
        power = inp.power_on
        cd0 = self.drag.cd0(mach, re_m, thrust > 0.0 if power is None else power)
        if self.options.aerodynamics:
            fax, fay, faz, la, ma, na = self.aero.loads(
                ur, vr, wr, p, q, r, rho, mach, x_cg, cd0, inp.deflections
            )
        else:
            fax = fay = faz = la = ma = na = 0.0
        # thrust along the nozzle axis, gimballed by the TVC angles (errata 20)
        dy, dz = inp.tvc_pitch, inp.tvc_yaw
        if self._cluster is not None:  # a cluster: its own force and moment (no TVC)
            ftx, fty, ftz, la_t, ma_t, na_t = self._thrust_loads
        elif thrust > 0.0 and (dy != 0.0 or dz != 0.0):
            ftx = thrust * math.cos(dy) * math.cos(dz)
            fty = thrust * math.sin(dz)
            ftz = -thrust * math.sin(dy) * math.cos(dz)
            arm = -(self.x_nozzle - x_cg)  # body-x coordinate of the nozzle about the CG
            la_t, ma_t, na_t = 0.0, -arm * ftz, arm * fty
        else:
            ftx, fty, ftz = thrust, 0.0, 0.0
            la_t = ma_t = na_t = 0.0
        fx, fy, fz = fax + ftx, fay + fty, faz + ftz
        ev.fx, ev.fy, ev.fz = fx, fy, fz

        if phase == RAIL:
            # Constrained to the rail: along-rail motion only, no rotation. The rail takes
            # the normal loads; Coulomb friction opposes the motion.
            a_long = fx / mass + gx
            mu_f = self.site.rail_friction
            if mu_f > 0.0:
                friction = mu_f * math.sqrt((fy / mass + gy) ** 2 + (fz / mass + gz) ** 2)
                if u > 0.0:
                    a_long -= friction
                else:  # static: friction holds the rocket until the drive exceeds it
                    a_long = a_long - friction if a_long > friction else 0.0
            if u <= 0.0 and a_long < 0.0:
                a_long = 0.0  # resting on the launcher
            ev.pdot = ev.qdot = ev.rdot = ev.power = 0.0  # the audit starts off the rail
            return self._pack(
                rm, u, 0.0, 0.0, a_long, 0.0, 0.0, 0.0, 0.0, 0.0, q0, q1, q2, q3, 0.0, 0.0, 0.0
            )

        du = fx / mass + gx - q * w + r * v
        dv = fy / mass + gy - r * u + p * w
        dw = fz / mass + gz - p * v + q * u
        mx, my, mz = la + la_t, ma + ma_t, na + na_t
        ev.power = fx * u + fy * v + fz * w + mx * p + my * q + mz * r
        # I dw/dt = M - w x (I w)
        i00, i01, i02, i11, i12, i22 = inertia
        hx = i00 * p + i01 * q + i02 * r
        hy = i01 * p + i11 * q + i12 * r
        hz = i02 * p + i12 * q + i22 * r
        bx = mx - (q * hz - r * hy)
        by = my - (r * hx - p * hz)
        bz = mz - (p * hy - q * hx)
        j00, j01, j02, j11, j12, j22 = inv
        dp = j00 * bx + j01 * by + j02 * bz
        dq = j01 * bx + j11 * by + j12 * bz
        dr = j02 * bx + j12 * by + j22 * bz
        ev.pdot, ev.qdot, ev.rdot = dp, dq, dr
        return self._pack(rm, u, v, w, du, dv, dw, p, q, r, q0, q1, q2, q3, dp, dq, dr)

    @staticmethod
    def _pack(rm, u, v, w, du, dv, dw, p, q, r, q0, q1, q2, q3, dp, dq, dr) -> list[float]:
        return [
            rm[0] * u + rm[1] * v + rm[2] * w,
            rm[3] * u + rm[4] * v + rm[5] * w,
            rm[6] * u + rm[7] * v + rm[8] * w,
            du,
            dv,
            dw,
            -0.5 * (q1 * p + q2 * q + q3 * r),
            0.5 * (q0 * p + q2 * r - q3 * q),
            0.5 * (q0 * q - q1 * r + q3 * p),
            0.5 * (q0 * r + q1 * q - q2 * p),
            dp,
            dq,
            dr,
        ]


def rk4_step(
    f, t: float, s: list[float], h: float, inp: Inputs, k1: list[float] | None = None
) -> list[float]:
    """One classical RK4 step with inputs held; the quaternion is renormalised after.

    ``k1``: the first stage, f(t, s, inp), when the caller has already evaluated it.
    """
    ev = Evaluation()
    if k1 is None:
        k1 = f(t, s, inp, ev)
    return rk4(f, t, s, h, inp, k1, 0.0, ev)[0]

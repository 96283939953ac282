"""Fin servo and TVC gimbal dynamics: a discrete-time position servo with its nonlinearities.

The model is a discrete-time element with its own update, advanced once per fixed physics
step outside the integrator's RK4 stages (the fin angle is held over the step, as a real
servo's output is between the flight controller's frames). The linear part is updated
exactly for a command held over the step (zero-order hold: ``exp(-dt/tau)`` for first
order, the closed-form 2x2 state-transition matrix for second order), so it is stable and
exact for any ``dt``; the nonlinearities that follow (rate limit scaled by the hinge
load, position stops, backlash) only ever clip the state, so the update stays stable for
steps well beyond 5 ms. Same inputs, same outputs: there is no randomness here.

Order of operations in one step: clamp the command to the travel limits; apply the
deadband to the command error (inside it the motor is not driven and holds); advance the
linear motor dynamics; clip the shaft speed to the rate limit, reduced linearly to zero
as the load opposing the motion reaches the stall torque; stop at the travel limits with
the rate zeroed; pass the shaft through the backlash gap to the output (fin).

A failure can be put on the model: ``stick(position)`` holds shaft and output where they
are (or at ``position``) whatever the command, until ``free()``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class ServoParams:
    """One servo (or one TVC gimbal axis). Angles in degrees, rates in deg/s, torques N m.

    ``order`` 1 uses ``time_constant_s``; ``order`` 2 uses ``natural_freq_hz`` and
    ``damping``. ``rate_limit_dps`` is the no-load slew rate. ``stall_torque_nm`` is the
    hinge moment at which the servo can no longer move against the load (0 disables the
    load model). Defaults describe a hobby-grade digital fin servo.
    """

    order: int = 2
    time_constant_s: float = 0.02
    natural_freq_hz: float = 15.0
    damping: float = 0.7
    rate_limit_dps: float = 400.0
    min_deg: float = -20.0
    max_deg: float = 20.0
    deadband_deg: float = 0.1
    backlash_deg: float = 0.2
    stall_torque_nm: float = 0.0

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise ValueError(f"servo order must be 1 or 2, got {self.order!r}")
        if self.order == 1 and not self.time_constant_s > 0.0:
            raise ValueError(f"servo time_constant_s must be > 0, got {self.time_constant_s!r}")
        if self.order == 2 and not self.natural_freq_hz > 0.0:
            raise ValueError(f"servo natural_freq_hz must be > 0, got {self.natural_freq_hz!r}")
        if self.order == 2 and not self.damping > 0.0:
            raise ValueError(f"servo damping must be > 0, got {self.damping!r}")
        if not self.rate_limit_dps > 0.0:
            raise ValueError(f"servo rate_limit_dps must be > 0, got {self.rate_limit_dps!r}")
        if not self.min_deg < self.max_deg:
            raise ValueError(
                f"servo min_deg {self.min_deg!r} must be below max_deg {self.max_deg!r}"
            )
        for name in ("deadband_deg", "backlash_deg", "stall_torque_nm"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"servo {name} must be >= 0, got {getattr(self, name)!r}")


class ServoModel:
    """Stateful servo: ``step(command_rad, dt, hinge_moment)`` returns the fin angle in rad.

    ``hinge_moment`` (N m) is the load on the output about the hinge, positive in the
    sense of positive deflection; it slows the servo only when it opposes the motion.
    ``position``/``rate`` are the output (fin) angle and rate; ``shaft_position`` and
    ``shaft_rate`` the motor side of the backlash gap.
    """

    __slots__ = (
        "params",
        "_order",
        "_tau",
        "_wn",
        "_zeta",
        "_rate_lim",
        "_lo",
        "_hi",
        "_db",
        "_half_gap",
        "_stall",
        "_shaft",
        "_shaft_rate",
        "_out",
        "_out_rate",
        "_dt",
        "_phi",
        "_stuck",
    )

    def __init__(self, params: ServoParams | None = None) -> None:
        p = params if params is not None else ServoParams()
        self.params = p
        self._order = p.order
        self._tau = p.time_constant_s
        self._wn = 2.0 * math.pi * p.natural_freq_hz
        self._zeta = p.damping
        self._rate_lim = p.rate_limit_dps * _DEG
        self._lo = p.min_deg * _DEG
        self._hi = p.max_deg * _DEG
        self._db = p.deadband_deg * _DEG
        self._half_gap = 0.5 * p.backlash_deg * _DEG
        self._stall = p.stall_torque_nm
        self._dt = -1.0
        self._phi = (1.0, 0.0, 0.0, 1.0)
        self._stuck: float | None = None
        self.reset(0.0)

    def reset(self, position: float = 0.0) -> None:
        """Put shaft and output at rest at ``position`` (rad), centred in the backlash gap."""
        pos = min(max(position, self._lo), self._hi)
        self._shaft = pos
        self._shaft_rate = 0.0
        self._out = pos
        self._out_rate = 0.0

    def stick(self, position: float | None = None) -> None:
        """Fail stuck: shaft and output held at ``position`` (rad, within the travel
        limits; default where the output is now), at rest, whatever the command."""
        pos = self._out if position is None else min(max(position, self._lo), self._hi)
        self._stuck = pos
        self._shaft = self._out = pos
        self._shaft_rate = self._out_rate = 0.0

    def free(self) -> None:
        """End a ``stick``: the servo moves again from where it was held."""
        self._stuck = None

    @property
    def stuck(self) -> bool:
        """Whether the servo is held by ``stick``."""
        return self._stuck is not None

    def state(self) -> tuple[float, float, float, float]:
        """The servo's state (shaft and output, positions and rates), for ``restore``."""
        return self._shaft, self._shaft_rate, self._out, self._out_rate

    def restore(self, state: tuple[float, float, float, float]) -> None:
        """Put the servo back in a ``state`` it had."""
        self._shaft, self._shaft_rate, self._out, self._out_rate = state

    @property
    def position(self) -> float:
        """Output (fin) angle, rad."""
        return self._out

    @property
    def rate(self) -> float:
        """Output angular rate over the last step, rad/s."""
        return self._out_rate

    @property
    def shaft_position(self) -> float:
        """The output shaft's angle now, rad."""
        return self._shaft

    @property
    def shaft_rate(self) -> float:
        """The output shaft's rate now, rad/s."""
        return self._shaft_rate

    def _transition(self, dt: float) -> tuple[float, float, float, float]:
        """exp(A dt) for A = [[0, 1], [-wn^2, -2 zeta wn]], cached per dt.

        Cayley-Hamilton for a 2x2 matrix: exp(A t) = e^(s t) [c I + g (A - s I)], with
        s = tr(A)/2, mu^2 = s^2 - det(A), c = cosh(mu t), g = sinh(mu t)/mu (cos/sin for
        mu^2 < 0, and c = 1, g = t at critical damping).
        """
        if dt == self._dt:
            return self._phi
        wn, z = self._wn, self._zeta
        s = -z * wn
        mu2 = s * s - wn * wn
        if mu2 < 0.0:
            wd = math.sqrt(-mu2)
            c, g = math.cos(wd * dt), math.sin(wd * dt) / wd
        elif mu2 > 0.0:
            mu = math.sqrt(mu2)
            c, g = math.cosh(mu * dt), math.sinh(mu * dt) / mu
        else:
            c, g = 1.0, dt
        e = math.exp(s * dt)
        # A - sI = [[-s, 1], [-wn^2, -2 zeta wn - s]] = [[-s, 1], [-wn^2, s]]
        phi = (e * (c - g * s), e * g, -e * g * wn * wn, e * (c + g * s))
        self._dt = dt
        self._phi = phi
        return phi

    def step(self, command_rad: float, dt: float, hinge_moment: float = 0.0) -> float:
        """Advance by ``dt`` seconds holding ``command_rad``; return the output angle (rad)."""
        if self._stuck is not None:
            self._out_rate = 0.0
            return self._out
        lo, hi = self._lo, self._hi
        cmd = min(max(command_rad, lo), hi)
        x0 = self._shaft
        v0 = self._shaft_rate
        target = cmd if abs(cmd - x0) > self._db else x0

        if self._order == 1:
            x1 = target + (x0 - target) * math.exp(-dt / self._tau)
            v1 = (x1 - x0) / dt
        else:
            p11, p12, p21, p22 = self._transition(dt)
            e = x0 - target
            x1 = target + p11 * e + p12 * v0
            v1 = p21 * e + p22 * v0

        lim = self._rate_lim
        if self._stall > 0.0:
            moving = x1 - x0
            opposing = -hinge_moment if moving > 0.0 else (hinge_moment if moving < 0.0 else 0.0)
            if opposing > 0.0:
                lim *= max(0.0, 1.0 - opposing / self._stall)
        dmax = lim * dt
        dx = x1 - x0
        if dx > dmax:
            x1 = x0 + dmax
        elif dx < -dmax:
            x1 = x0 - dmax
        if self._order == 1:
            v1 = (x1 - x0) / dt
        elif v1 > lim:
            v1 = lim
        elif v1 < -lim:
            v1 = -lim

        if x1 >= hi:
            x1, v1 = hi, 0.0
        elif x1 <= lo:
            x1, v1 = lo, 0.0
        self._shaft = x1
        self._shaft_rate = v1

        out0 = self._out
        out = out0
        h = self._half_gap
        if x1 - out > h:
            out = x1 - h
        elif out - x1 > h:
            out = x1 + h
        out = min(max(out, lo), hi)
        self._out = out
        self._out_rate = (out - out0) / dt
        return out

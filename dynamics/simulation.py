"""A flight in progress: state, phase, actuators, chutes and events, advanced step by step.

One ``step`` is: sample the wind, drive the actuators (servo models, or measured positions
from real servos), advance the 6DOF by one RK4 step with inputs held, then detect events
(rail exit, burnout, apogee, deployment, landing). The real-time loop calls it at a fixed
step; ``fly`` (dynamics.offline) uses it with event location.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dynamics import state as sv
from dynamics.actuators import ServoModel, ServoParams
from dynamics.energy import EnergyAudit
from dynamics.flight import (
    DESCENT,
    FREE,
    LANDED,
    RAIL,
    Evaluation,
    FlightModel,
    Inputs,
)
from dynamics.integrators import dopri5, error_ratio, rk4, step_tolerance
from dynamics.quaternion import body_to_ned, dcm, from_euler
from dynamics.recovery import Recovery, open_fraction


@dataclass(frozen=True)
class Event:
    """Something that happened in flight (liftoff, rail exit, apogee...) at flight time ``t``."""

    t: float
    name: str
    detail: str = ""


@dataclass(slots=True)
class Sample:
    """One logged row: the state at ``t`` and what the physics saw there."""

    t: float
    s: tuple[float, ...]
    phase: str
    deflections: tuple[float, ...]
    commands: tuple[float, ...]
    mass: float
    x_cg: float
    thrust: float
    airspeed: float
    mach: float
    alpha: float
    beta: float
    qbar: float
    fx: float
    fy: float
    fz: float


@dataclass(frozen=True, slots=True)
class Observation:
    """The physics at the end of a step, as the sensors and logs read it (body axes)."""

    specific_force: tuple[float, float, float]  # m/s^2: non-gravitational force / mass
    angular_accel: tuple[float, float, float]  # rad/s^2
    loads: Evaluation  # mass, air data and forces found there


@dataclass
class FlightRecord:
    """Key figures gathered as the flight goes (for the summary)."""

    t_liftoff: float | None = None
    t_rail_exit: float | None = None
    rail_exit_speed: float = 0.0
    t_burnout: float | None = None
    t_apogee: float | None = None
    apogee_m: float | None = None
    t_landing: float | None = None
    landing_ne: tuple[float, float] = (0.0, 0.0)
    chute_fired: dict[str, float] = field(default_factory=dict)
    chute_fired_by: dict[str, str] = field(default_factory=dict)  # see Simulation.fire_chute
    chute_climb_mps: dict[str, float] = field(default_factory=dict)  # climb rate at opening


class Simulation:
    """The flight of one rocket from the pad. Deterministic: same inputs, same states.

    ``fallback_hold``: chutes the flight computer deploys (name -> hold in s). A held
    chute's own trigger becomes a fallback: it fires ``hold`` s after the trigger would
    have (apogee + delay, burnout + delay, or the altitude crossing), only if no command
    has deployed it by then. The hold counts in flight time, so replays stay exact.
    """

    def __init__(
        self,
        model: FlightModel,
        recovery: Recovery = Recovery(),  # noqa: B008 (frozen, immutable default)
        servos: dict[int, ServoParams] | None = None,
        wind=None,
        fallback_hold: dict[str, float] | None = None,
    ) -> None:
        self.model = model
        self.recovery = recovery
        self._chutes = recovery.chutes()
        self.set_wind(wind)
        self.t = 0.0
        site = model.site
        dn, de, dd = model.rail_dir
        # CG starts (L - x_cg) up the rail from its foot (the aft end sits at the foot)
        x_cg0 = model.mass.state(0.0)[1]
        up = model.airframe.length - x_cg0
        q = from_euler(0.0, math.radians(site.elevation_deg), math.radians(site.azimuth_deg))
        self.s = [dn * up, de * up, dd * up, 0.0, 0.0, 0.0, *q, 0.0, 0.0, 0.0]
        self.start = tuple(self.s[:3])
        self.phase = RAIL
        self.events: list[Event] = []
        self.record = FlightRecord()
        self.n_fins = model.n_fins
        self.servo_models = {i: ServoModel(p) for i, p in (servos or {}).items()}
        # the hinge-moment load is computed only when a servo model can feel it
        self._loaded = any(p.stall_torque_nm > 0.0 for p in (servos or {}).values())
        self.commands = (0.0,) * self.n_fins
        self.deflections = (0.0,) * self.n_fins
        self.tvc = (0.0, 0.0)
        self.last: Sample | None = None
        self._chute_t: dict[str, float] = {}
        self.fallback_hold = dict(fallback_hold or {})
        self._trigger_met: dict[str, float] = {}  # altitude triggers: first time met
        self._wind = (0.0, 0.0, 0.0)
        self._burnout_t = model.motor.burnout_time
        self._burned = False
        self._climbing = False
        self.audit = EnergyAudit(model)
        self._ev = Evaluation()  # the stages' scratch
        self._ev_first = Evaluation()  # the first stage's loads (the logged sample's)
        self._first: tuple | None = None  # (t, s, inputs, f(t, s)): a stage to reuse
        self.staging = None  # a staged flight's ``dynamics.staging.Staging``, or None

    # -- staging -----------------------------------------------------------------------
    def set_burnout(self, t: float) -> None:
        """The burnout this flight logs (and chutes' burnout triggers wait for)."""
        self._burnout_t = t
        self._burned = False

    def change_body(
        self, model: FlightModel, s_plain: list[float], s: list[float], work: float, burnout: float
    ) -> None:
        """Fly another body from now on (a stage dropped away): its model and state ``s``,
        ``s_plain`` before the ``work`` J/kg the change did on it (a separation impulse),
        for the audit; the fins it keeps are the first of the deflection tuple (stages
        list top first)."""
        old = self.s
        self.model = model
        self.set_wind(self.wind)
        self.s = list(s)
        self._first = None
        self.n_fins = model.n_fins
        self.commands = self.commands[: self.n_fins]
        self.deflections = self.deflections[: self.n_fins]
        self.servo_models = {i: m for i, m in self.servo_models.items() if i < self.n_fins}
        self.set_burnout(burnout)
        self.audit.rebase(model, self.t, old, s_plain, self.s, work)

    def resume(self, t: float, s: list[float], parent: Simulation) -> None:
        """Start this flight in the air at (t, s), a body that left ``parent`` there."""
        self.t = t
        self.s = list(s)
        self.phase = FREE
        rec, prec = self.record, parent.record
        rec.t_liftoff, rec.t_rail_exit = prec.t_liftoff, prec.t_rail_exit
        rec.rail_exit_speed = prec.rail_exit_speed
        self._burned = True
        rec.t_burnout = self.model.motor.burnout_time
        self._climbing = self._vdown(self.s) < 0.0
        self.events.append(Event(t, "separation", "from the stack"))

    # -- inputs ------------------------------------------------------------------------
    def set_wind(self, wind) -> None:
        """Fly in ``wind`` (a ``WindField``-like object, or None for calm air): its gusts are
        held over each step, its mean profile is evaluated at every RK4 stage."""
        self.wind = wind
        self.model.mean_wind = wind.mean if wind is not None else None

    def fire_chute(self, name: str, reason: str = "command", by: str = "flight computer") -> bool:
        """Deploy a chute now. False if already out.

        ``by`` is recorded in ``record.chute_fired_by``: "flight computer" (a command),
        "fallback" (the own trigger of a chute the flight computer deploys, after its
        hold) or "simulator" (the own trigger of a chute no flight computer deploys).
        """
        if name in self._chute_t or self.phase in (RAIL, LANDED):
            return False
        self._chute_t[name] = self.t
        self.record.chute_fired[name] = self.t
        self.record.chute_climb_mps[name] = -self.velocity_ned()[2]
        self.record.chute_fired_by[name] = by
        self.events.append(Event(self.t, f"{name}_deploy", reason))
        if self.phase == FREE:
            self.phase = DESCENT
            # under a chute the body is a point mass with its attitude held: its rates are
            # zero too, or the gyros would read a spin the attitude never shows
            self.s = [*self.s[: sv.P], 0.0, 0.0, 0.0]
        return True

    def observe(self) -> Observation:
        """The physics evaluated at the current (t, s) with the inputs of the last step:
        specific force and angular acceleration in body axes, and the loads found there.

        No RK4 stage sits at the end state of a step, so this is the one evaluation a tick
        adds for what the sensors, the logs and the ground truth read. On the rail and
        after landing the launcher or the ground carries the weight: the specific force is
        the kinematic acceleration minus gravity, which at rest reads +g "up".
        """
        cda = self._chute_cd_area()
        phase = FREE if self.phase == LANDED else self.phase
        inp = Inputs(self.deflections, self.tvc[0], self.tvc[1], *self._wind, cda, phase)
        ds, d = self.model.evaluate(self.t, self.s, inp)
        if self.phase in (RAIL, LANDED):
            r = dcm(*self.s[sv.QUATERNION])
            g = d.gravity
            gx, gy, gz = r[6] * g, r[7] * g, r[8] * g
            along = ds[sv.U] if self.phase == RAIL else 0.0
            return Observation((along - gx, -gy, -gz), (0.0, 0.0, 0.0), d)
        m = d.mass
        return Observation((d.fx / m, d.fy / m, d.fz / m), (d.pdot, d.qdot, d.rdot), d)

    def velocity_ned(self) -> tuple[float, float, float]:
        """The velocity in NED, m/s."""
        s = self.s
        return body_to_ned(dcm(*s[sv.QUATERNION]), s[sv.U], s[sv.V], s[sv.W])

    def altitude(self) -> float:
        """Height of the CG above the pad (m)."""
        return -self.s[sv.D]

    # -- one step ----------------------------------------------------------------------
    def step(
        self,
        dt: float,
        commands: tuple[float, ...] | None = None,
        measured: tuple[float, ...] | None = None,
        tvc: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        """Advance by ``dt`` (one RK4 step). ``commands``: per-fin deflection commands (rad)
        for the servo models; ``measured``: per-fin positions reported by real servos (used
        as they are).
        """
        if self.phase == LANDED:
            self.t += dt
            return
        inp = self._inputs(dt, commands, measured, tvc)
        t0, s0 = self.t, self.s
        k1 = self.model.derivatives(t0, s0, inp, self._ev_first)
        self._first = None
        s1, work = rk4(self.model.derivatives, t0, s0, dt, inp, k1, self._ev_first.power, self._ev)
        self._commit(t0, s0, dt, s1, work, self._ev_first)

    def try_step(
        self,
        dt: float,
        rtol: float,
        commands: tuple[float, ...] | None = None,
        measured: tuple[float, ...] | None = None,
        tvc: tuple[float, float] = (0.0, 0.0),
    ) -> float:
        """One error-controlled step (Dormand-Prince 5(4), docs/equations.md "Step
        control"): advance by ``dt`` if its error estimate is within ``rtol`` of the state,
        else leave the flight as it was (servo models included). Returns the error over
        its tolerance: <= 1 taken, > 1 (inf where a trial stage met inf or nan) refused.
        The first stage, at the state itself, raises what the physics raises there.
        """
        if self.phase == LANDED:
            self.t += dt
            return 0.0
        saved = self._input_state()
        inp = self._inputs(dt, commands, measured, tvc)
        t0, s0 = self.t, self.s
        # the base drag's power state held over the step (steps end at burnout), so a step
        # ending there sees no jump at its last stage
        inp.power_on = self.model.motor.thrust(t0 + 0.5 * dt) > 0.0
        f = self.model.derivatives
        first = self._first
        if first is None or first[0] != t0 or first[1] != s0 or not _same_inputs(first[2], inp):
            first = self._first = (t0, list(s0), inp, f(t0, s0, inp, self._ev_first))
        try:
            s1, work, err, k7 = dopri5(f, t0, s0, dt, inp, first[3], self._ev_first.power, self._ev)
            ratio = error_ratio(s0, s1, err, step_tolerance(rtol, dt))
        except (ArithmeticError, ValueError):  # a trial stage met inf or nan
            ratio = math.inf
        if not ratio <= 1.0:
            self._restore_inputs(saved)
            return ratio
        # the last stage is the next step's first if the state and the inputs stay (not on
        # the rail, which resets the attitude; not past an event): keep it, and its loads
        self._first = (t0 + dt, list(s1), inp, k7)
        self._commit(t0, s0, dt, s1, work, self._ev_first)
        self._ev_first, self._ev = self._ev, self._ev_first
        return ratio

    def _inputs(
        self,
        dt: float,
        commands: tuple[float, ...] | None,
        measured: tuple[float, ...] | None,
        tvc: tuple[float, float],
    ) -> Inputs:
        """What the step holds: the servos advanced over ``dt``, the gust sampled. A
        longer command tuple than the fins flown (a stage dropped away with its fins)
        flies its first ``n_fins``."""
        if commands is not None:
            self.commands = commands[: self.n_fins]
        if measured is not None:
            self.deflections = measured[: self.n_fins]
        elif self.servo_models:
            cmd = self.commands
            defl = list(self.deflections)
            hinge = self._hinge_moments() if self._loaded else None
            for i, servo in self.servo_models.items():
                defl[i] = servo.step(cmd[i], dt, hinge[i] if hinge is not None else 0.0)
            self.deflections = tuple(defl)
        else:
            self.deflections = self.commands
        self.tvc = tvc
        if self.wind is not None:
            h = self.altitude()
            wn, we, wd = self.wind.velocity(h, self.t, self._airspeed(), dt)
            mn, me, md = self.wind.mean(h)
            self._wind = (wn - mn, we - me, wd - md)  # the gust; the mean goes per stage
        cda = self._chute_cd_area()
        rate = self._chute_cd_rate()
        return Inputs(self.deflections, tvc[0], tvc[1], *self._wind, cda, self.phase, rate, self.t)

    def _input_state(self) -> tuple:
        """What ``_inputs`` changes, to undo a refused step. The gust needs nothing: the
        wind returns the same sample when asked again at the same time."""
        servos = tuple((i, m.state()) for i, m in self.servo_models.items())
        return self.commands, self.deflections, self.tvc, self._wind, servos

    def _restore_inputs(self, saved: tuple) -> None:
        self.commands, self.deflections, self.tvc, self._wind, servos = saved
        for i, state in servos:
            self.servo_models[i].restore(state)

    def _chute_cd_area(self) -> float:
        """Drag area of every chute out now, as far as each has inflated (m^2)."""
        if not self._chute_t:
            return 0.0
        return sum(
            c.cd_area * open_fraction(self.t, self._chute_t.get(c.name), c.open_time)
            for c in self._chutes
        )

    def _chute_cd_rate(self) -> float:
        """How fast the chutes' drag area grows now (m^2/s): those still inflating."""
        rate = 0.0
        if not self._chute_t:
            return rate
        for c in self._chutes:
            fired = self._chute_t.get(c.name)
            if fired is not None and c.open_time > 0.0 and fired <= self.t < fired + c.open_time:
                rate += c.cd_area / c.open_time
        return rate

    def _hinge_moments(self) -> tuple[float, ...]:
        """Aerodynamic hinge moment on every fin (N m) at the current state and wind."""
        model, s = self.model, self.s
        if self.last is None or self.phase == RAIL:
            return (0.0,) * self.n_fins
        r = dcm(s[sv.Q0], s[sv.Q1], s[sv.Q2], s[sv.Q3])
        wn, we, wd = self._wind
        if model.mean_wind is not None:
            mn, me, md = model.mean_wind(-s[sv.D])
            wn, we, wd = wn + mn, we + me, wd + md
        ur = s[sv.U] - (r[0] * wn + r[3] * we + r[6] * wd)
        vr = s[sv.V] - (r[1] * wn + r[4] * we + r[7] * wd)
        wr = s[sv.W] - (r[2] * wn + r[5] * we + r[8] * wd)
        _, _, rho, a_snd, _ = model.atmosphere.at_clamped(model.site.altitude - s[sv.D])
        mach = math.sqrt(ur * ur + vr * vr + wr * wr) / a_snd
        return model.aero.hinge_moments(
            ur, vr, wr, s[sv.P], s[sv.Q], s[sv.R], rho, mach, self.last.x_cg, self.deflections
        )

    def _airspeed(self) -> float:
        return self.last.airspeed if self.last is not None else 0.0

    def _commit(
        self, t0: float, s0: list[float], h: float, s1: list[float], work: float, loads
    ) -> None:
        """Take the step from (t0, s0) to s1: log its start, audit it, find its events."""
        self._record_sample(t0, s0, loads)
        if self.phase == RAIL:
            # the rail holds the attitude exactly (no renormalising drift)
            s1[sv.Q0 : sv.R + 1] = s0[sv.Q0 : sv.R + 1]
        self.t = t0 + h
        self.s = s1
        self.audit.update(self.phase, t0, s0, self.t, s1, work)
        self._events(t0, s0, h)

    def _record_sample(self, t: float, s: list[float], d: Evaluation) -> None:
        """``last``: the state at the start of this step and the loads found there."""
        self.last = Sample(
            t,
            tuple(s),
            self.phase,
            self.deflections,
            self.commands,
            d.mass,
            d.x_cg,
            d.thrust,
            d.airspeed,
            d.mach,
            d.alpha,
            d.beta,
            d.qbar,
            d.fx,
            d.fy,
            d.fz,
        )

    # -- events ------------------------------------------------------------------------
    def _events(self, t0: float, s0: list[float], h: float) -> None:
        s1, t1, rec = self.s, self.t, self.record
        if self.phase == RAIL:
            if rec.t_liftoff is None and s1[sv.U] > 0.0:
                rec.t_liftoff = t0
                self.events.append(Event(t0, "liftoff"))
            travel = self._travel(s1)
            if travel >= self.model.rail_travel:
                travel0 = self._travel(s0)
                f = (self.model.rail_travel - travel0) / max(travel - travel0, 1e-12)
                rec.t_rail_exit = t0 + f * h
                rec.rail_exit_speed = s0[sv.U] + f * (s1[sv.U] - s0[sv.U])
                self.phase = FREE
                self.events.append(
                    Event(rec.t_rail_exit, "rail_exit", f"{rec.rail_exit_speed:.2f} m/s")
                )
        if not self._burned and t1 >= self._burnout_t:
            self._burned = True
            rec.t_burnout = self._burnout_t
            self.events.append(Event(self._burnout_t, "burnout"))
        if self.phase in (FREE, DESCENT):
            vd0, vd1 = self._vdown(s0), self._vdown(s1)
            if vd1 < 0.0:
                self._climbing = True
            if rec.t_apogee is None and self._climbing and vd0 < 0.0 <= vd1:
                ta, alt = _hermite_extremum(t0, -s0[sv.D], -vd0, t1, -s1[sv.D], -vd1)
                rec.t_apogee, rec.apogee_m = ta, alt
                self.events.append(Event(ta, "apogee", f"{alt:.2f} m"))
            self._triggers()
            if rec.t_apogee is not None and -s1[sv.D] <= 0.0 < -s0[sv.D]:
                f = s0[sv.D] / (s0[sv.D] - s1[sv.D])
                rec.t_landing = t0 + f * h
                rec.landing_ne = (
                    s0[sv.N] + f * (s1[sv.N] - s0[sv.N]),
                    s0[sv.E] + f * (s1[sv.E] - s0[sv.E]),
                )
                self.phase = LANDED
                self.events.append(Event(rec.t_landing, "landing"))
        if self.staging is not None:
            self.staging.check(self)

    def _travel(self, s: list[float]) -> float:
        """Distance moved up the rail since the start."""
        (n0, e0, d0), (dn, de, dd) = self.start, self.model.rail_dir
        return (s[sv.N] - n0) * dn + (s[sv.E] - e0) * de + (s[sv.D] - d0) * dd

    def rail_remaining(self) -> float:
        """Distance still to travel before the rocket is free of the rail (m)."""
        return self.model.rail_travel - self._travel(self.s)

    def pending_times(self) -> list[float]:
        """Known future times of timed events (chute timers), for step alignment."""
        out: list[float] = []
        for chute in self._chutes:
            if chute.name in self._chute_t:
                continue
            due = self._trigger_time(chute)
            if due is not None:
                out.append(due + self.fallback_hold.get(chute.name, 0.0))
        for chute in self._chutes:
            fired = self._chute_t.get(chute.name)
            if fired is not None:
                out.append(fired + chute.open_time)  # end of inflation: a kink in the drag
        if self.staging is not None:
            out += self.staging.pending(self.t)
        return [t for t in out if t > self.t]

    def altitudes_ahead(self) -> list[float]:
        """Heights above the pad the descent will cross with an event there: every
        altitude trigger not yet met (after apogee) and, after apogee, the ground (0)."""
        if self.record.t_apogee is None:
            return []
        out = [
            c.altitude
            for c in self._chutes
            if c.trigger == "altitude"
            and c.name not in self._chute_t
            and c.name not in self._trigger_met
        ]
        out.append(0.0)
        return out

    def _vdown(self, s: list[float]) -> float:
        r = dcm(s[sv.Q0], s[sv.Q1], s[sv.Q2], s[sv.Q3])
        return r[6] * s[sv.U] + r[7] * s[sv.V] + r[8] * s[sv.W]

    def _trigger_time(self, chute) -> float | None:
        """When a chute's own trigger is (or was) met, if known yet."""
        rec = self.record
        if chute.trigger == "apogee" and rec.t_apogee is not None:
            return rec.t_apogee + chute.delay
        if chute.trigger == "burnout" and rec.t_burnout is not None:
            return rec.t_burnout + chute.delay
        if chute.trigger == "altitude":
            return self._trigger_met.get(chute.name)
        return None

    def _triggers(self) -> None:
        rec = self.record
        for chute in self._chutes:
            if chute.name in self._chute_t:
                continue
            if (
                chute.trigger == "altitude"
                and rec.t_apogee is not None
                and chute.name not in self._trigger_met
                and self.altitude() <= chute.altitude
            ):
                self._trigger_met[chute.name] = self.t
            due = self._trigger_time(chute)
            hold = self.fallback_hold.get(chute.name)
            if due is None or self.t < due + (hold or 0.0):
                continue
            if hold is None:
                self.fire_chute(chute.name, chute.trigger, by="simulator")
            else:
                self.fire_chute(
                    chute.name,
                    f"fallback: {chute.trigger} trigger + {hold:g} s without a "
                    "flight-computer command",
                    by="fallback",
                )


def _same_inputs(a: Inputs, b: Inputs) -> bool:
    """The same held inputs, but for the start time a steady chute does not use."""
    return (
        a.deflections == b.deflections
        and a.tvc_pitch == b.tvc_pitch
        and a.tvc_yaw == b.tvc_yaw
        and a.wind_n == b.wind_n
        and a.wind_e == b.wind_e
        and a.wind_d == b.wind_d
        and a.chute_cd_area == b.chute_cd_area
        and a.phase == b.phase
        and a.chute_cd_rate == b.chute_cd_rate == 0.0
        and a.power_on == b.power_on
    )


def _hermite_extremum(t0, x0, v0, t1, x1, v1) -> tuple[float, float]:
    """Time and value of the zero of velocity on the cubic Hermite through the step."""
    h = t1 - t0
    # velocity of the Hermite cubic is quadratic in tau; with linear acceleration
    # approximation the zero is close to the secant root; refine on the cubic.
    tau = v0 / (v0 - v1) if v0 != v1 else 0.5
    for _ in range(8):
        v = _hermite_velocity(tau, x0, v0, x1, v1, h)
        dv = (_hermite_velocity(tau + 1e-6, x0, v0, x1, v1, h) - v) / 1e-6
        if dv == 0.0:
            break
        tau = min(1.0, max(0.0, tau - v / dv))
    return t0 + tau * h, _hermite_position(tau, x0, v0, x1, v1, h)


def _hermite_position(tau, x0, v0, x1, v1, h):
    t2, t3 = tau * tau, tau * tau * tau
    return (
        (2 * t3 - 3 * t2 + 1) * x0
        + (t3 - 2 * t2 + tau) * h * v0
        + (-2 * t3 + 3 * t2) * x1
        + (t3 - t2) * h * v1
    )


def _hermite_velocity(tau, x0, v0, x1, v1, h):
    t2 = tau * tau
    return (
        (6 * t2 - 6 * tau) * x0 / h
        + (3 * t2 - 4 * tau + 1) * v0
        + (-6 * t2 + 6 * tau) * x1 / h
        + (3 * t2 - 2 * tau) * v1
    )

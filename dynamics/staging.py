"""A staged flight: the stack as it stands, separation as an event, the stages that drop.

The stack is the stages still attached, from the top (the sustainer) down: one airframe
of all their body sections and fins (Barrowman sums over components, so the stack's
C_N_alpha and CP are the sums over its stages' components), one mass of all their
structures and motors (``dynamics.propulsion.StackMass``), the bottom stage's clusters
lit. At its burnout plus ``separation_delay`` (the simulator's own trigger) the bottom
stage separates, at the end of a step that lands there (a breakpoint): each body keeps
the attitude and rates, its CG sits where it was in the stack (r + R d, d its offset
from the stack's CG along body x) and moves as that point of the rigid stack did
(v + omega x d); a separation impulse J adds J / m along the axis to the remaining body
and -J / m_b to the dropped one (momentum is conserved). The remaining stack's motors
light ``ignition_delay`` later (a thrust breakpoint). The dropped stage is a second
body, flown to the ground on its own afterwards (``DroppedStage``).

Energy at separation (docs/equations.md, "Staging"): the split conserves the stack's
mechanical energy, m E = m_u E_u + m_b E_b (kinetic energy is additive over the parts
of a rigid body; the potential too, exactly in uniform gravity), but the specific energy
of the remaining body E_u differs from the stack's E (its CG is higher, it moves as its
own point of the rotating stack). The audit follows the remaining body: its reference
is rebased to E_u at the instant of separation (the residual, the integration's own
error, carries over), plus the separation impulse's work per kg, du (u + du / 2).

A flight computer stages the rocket in a HIL session (``commanded``): it fires the
separation and the ignition (``command``), each at the tick its command arrives; the
simulator's own trigger (burnout + ``separation_delay``; separation +
``ignition_delay``) then fires only as a fallback, ``commanded[event]`` s later, if the
flight computer has not. The stage above rides unlit until its ignition fires (its
motors light then, at that tick). Two faults: ``separation_late`` (the separation
happens that much later than it fired) and ``ignition_fails`` (the air-start motors do
not light).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace

from dynamics import state as sv
from dynamics.flight import LANDED, RAIL, FlightModel, PhysicsOptions
from dynamics.launch import LaunchSite
from dynamics.propulsion import Propulsion
from dynamics.quaternion import dcm
from dynamics.recovery import Recovery
from dynamics.rocket import AeroOptions, Airframe, MotorCluster, Stage, StructureMass
from dynamics.simulation import Event, Simulation

NEVER = math.inf


@dataclass(frozen=True)
class StackSpec:
    """A staged rocket and where it flies: its stages from the top, its aerodynamic
    options, the site and the atmosphere's offsets."""

    name: str
    stages: tuple[Stage, ...]
    aero: AeroOptions
    site: LaunchSite
    temperature_offset: float = 0.0
    pressure_scale: float = 1.0
    options: PhysicsOptions = PhysicsOptions()  # noqa: RUF009 (frozen)


def stack_airframe(spec: StackSpec, n: int) -> Airframe:
    """The airframe of the top ``n`` stages (stack stations): all their sections and fins,
    the reference diameter their largest."""
    stages = spec.stages[:n]
    body = tuple(sec for st in stages for sec in st.body)
    fins = tuple(f for st in stages for f in st.fins)
    diameter = max(max(sec.d_fore, sec.d_aft) for sec in body)
    name = spec.name if n == len(spec.stages) else f"{spec.name} {stage_label(stages)}"
    return Airframe(name=name, diameter=diameter, body=body, fins=fins, aero=spec.aero)


def stage_label(stages: tuple[Stage, ...]) -> str:
    """'sustainer' or 'sustainer+booster'."""
    return "+".join(st.name for st in stages)


def _lit(stage: Stage, at: float) -> tuple[MotorCluster, ...]:
    """A stage's clusters lit at ``at`` (plus each motor's own ignition delay)."""
    return tuple(
        replace(c, motor=replace(c.motor, ignition_delay=at + c.motor.ignition_delay))
        for c in stage.motors
    )


def stack_model(spec: StackSpec, n: int, ignite_at: float) -> FlightModel:
    """The flight model of the top ``n`` stages, the bottom one's motors lit at
    ``ignite_at`` s, the others' riding along unlit."""
    stages = spec.stages[:n]
    riding = tuple(c for st in stages[:-1] for c in st.motors)
    return _model(
        spec, stack_airframe(spec, n), stages, Propulsion(_lit(stages[-1], ignite_at), riding)
    )


def dropped_model(spec: StackSpec, i: int, ignited_at: float) -> FlightModel:
    """Stage ``i`` alone (stations from its own fore end), its motors lit at
    ``ignited_at`` (burnt out by the time it drops)."""
    st = shifted(spec.stages[i], -spec.stages[i].x_fore)
    diameter = max(max(sec.d_fore, sec.d_aft) for sec in st.body)
    airframe = Airframe(
        name=f"{spec.name} {st.name}", diameter=diameter, body=st.body, fins=st.fins, aero=spec.aero
    )
    return _model(spec, airframe, (st,), Propulsion(_lit(st, ignited_at)))


def _model(spec: StackSpec, airframe: Airframe, stages, propulsion: Propulsion) -> FlightModel:
    return FlightModel(
        airframe,
        None,
        None,
        spec.site,
        spec.temperature_offset,
        spec.options,
        pressure_scale=spec.pressure_scale,
        propulsion=propulsion,
        structures=tuple(st.structure for st in stages),
    )


def shifted(stage: Stage, dx: float) -> Stage:
    """``stage`` with every station moved by ``dx`` m."""
    return replace(
        stage,
        body=tuple(replace(s, x_fore=s.x_fore + dx) for s in stage.body),
        fins=tuple(replace(f, position=f.position + dx) for f in stage.fins),
        structure=StructureMass(
            stage.structure.mass, stage.structure.cg + dx, stage.structure.inertia
        ),
        motors=tuple(
            replace(
                c,
                motor=replace(
                    c.motor,
                    position=c.motor.position + dx,
                    nozzle_position=c.motor.nozzle_position + dx,
                ),
            )
            for c in stage.motors
        ),
    )


def transfer(s: list[float], dx: float, du: float) -> list[float]:
    """The state of the point ``dx`` m ahead of the CG along body x (a part's CG) of the
    rigid body in state ``s``, plus ``du`` m/s along its axis: r + R d, v + omega x d."""
    rm = dcm(*s[sv.QUATERNION])
    out = list(s)
    out[sv.N] += rm[0] * dx
    out[sv.E] += rm[3] * dx
    out[sv.D] += rm[6] * dx
    out[sv.U] += du
    out[sv.V] += s[sv.R] * dx  # omega x (dx, 0, 0) = (0, r dx, -q dx)
    out[sv.W] -= s[sv.Q] * dx
    return out


def tilt_deg(s) -> float:
    """Angle of the body axis from the vertical, deg."""
    up = -dcm(*s[sv.QUATERNION])[6]
    return math.degrees(math.acos(max(-1.0, min(1.0, up))))


@dataclass
class DroppedStage:
    """A stage that separated: its own flight (a ``Simulation``) and its logged rows."""

    name: str
    sim: object
    rows: list = field(default_factory=list)


SEPARATION, IGNITION = "separation", "ignition"
BY_FC, BY_FALLBACK, BY_SIMULATOR = "flight computer", "fallback", "simulator"


class Staging:
    """The staging of one flight: the stack's models, the separation trigger, the stage
    events and the dropped stages. ``Simulation`` calls ``pending`` (times steps must
    land on) and ``check`` (after every step).

    ``commanded`` (a HIL session; None offline): the events the flight computer fires
    (``separation``, ``ignition``) and how long the own trigger of each then waits as a
    fallback, s; an event not in it fires on the simulator's own trigger.
    """

    def __init__(self, spec: StackSpec, commanded: dict[str, float] | None = None) -> None:
        self.spec = spec
        self.hil = commanded is not None
        self.hold = dict(commanded or {})
        self.separation_late = 0.0  # fault: a separation happens this long after it fired
        self.ignition_fails = False  # fault: the next air start does not light
        self._late: tuple[float, str, float] | None = None  # (due, by, fired at)
        self._ignition_due = NEVER  # HIL: the own trigger of the waiting stage's ignition
        self.attached = len(spec.stages)
        self.ignite_at = [NEVER] * len(spec.stages)
        self.ignite_at[-1] = 0.0
        self.model = stack_model(spec, self.attached, 0.0)
        self._models: list[tuple[float, FlightModel]] = [(-math.inf, self.model)]
        self.t_separation = self._separation_due(self.model)
        self.t_ignition: float | None = None
        self.events: list[dict] = []
        self.dropped: list[DroppedStage] = []
        self._burnout_due = self.model.motor.burnout_time

    def attach(self, sim: Simulation) -> None:
        """Fly ``sim`` (built on ``self.model``) staged: a chute's burnout trigger waits for
        the last stage's burnout (the stages below log theirs as events)."""
        sim.staging = self
        sim.set_burnout(self._final_burnout(self.model))

    def _final_burnout(self, model: FlightModel) -> float:
        return model.motor.burnout_time if self.attached == 1 else NEVER

    def _separation_due(self, model: FlightModel) -> float:
        if self.attached < 2:
            return NEVER
        return model.motor.burnout_time + self.spec.stages[self.attached - 1].separation_delay

    def model_at(self, t: float) -> FlightModel:
        """The model that flew at time ``t`` (a step starting at a separation: the new)."""
        out = self._models[0][1]
        for t_from, model in self._models:
            if t >= t_from:
                out = model
        return out

    def pending(self, t: float) -> list[float]:
        """Stage times after ``t`` a step must end on (the separation)."""
        return [self.t_separation] if self.t_separation > t and not self.hil else []

    def check(self, sim) -> None:
        """After a step: log a lower stage's burnout, separate when due (off the rail),
        record an ignition."""
        if self.attached > 1 and sim.t >= self._burnout_due:
            stage = self.spec.stages[self.attached - 1].name
            sim.events.append(Event(self._burnout_due, f"{stage}_burnout"))
            self._burnout_due = NEVER
        if self.hil:
            self._check_commanded(sim)
            return
        if sim.t >= self.t_separation and sim.phase not in (RAIL, LANDED):
            self._separate(sim)
        if self.t_ignition is not None and sim.t >= self.t_ignition:
            stage = self.spec.stages[self.attached - 1]
            self._record(sim, "ignition", stage.name, self.t_ignition)
            self.t_ignition = None

    # -- a flight computer stages it (HIL) -----------------------------------------------
    def _check_commanded(self, sim) -> None:
        """HIL, after a step: a late separation now due; each own trigger, past its
        fallback hold, fires what the flight computer has not."""
        if self._late is not None and sim.t >= self._late[0]:
            _, by, fired = self._late
            self._late = None
            self._separate(sim, by, fired)
        if (
            self._late is None
            and sim.t >= self.t_separation + self.hold.get(SEPARATION, 0.0)
            and sim.phase not in (RAIL, LANDED)
        ):
            self._fire_separation(sim, self._own(SEPARATION))
        if sim.t >= self._ignition_due + self.hold.get(IGNITION, 0.0) and sim.phase != LANDED:
            self._ignite(sim, self._own(IGNITION))

    def _own(self, event: str) -> str:
        return BY_FALLBACK if event in self.hold else BY_SIMULATOR

    def command(self, sim, event: str) -> str | None:
        """The flight computer fires ``event`` (separation or ignition) now; None when it
        fires, else why nothing happens."""
        if event == SEPARATION:
            if self.attached < 2 or self._late is not None:
                return "no stage left to separate"
            if sim.phase in (RAIL, LANDED):
                return f"the rocket is {'on the rail' if sim.phase == RAIL else 'landed'}"
            self._fire_separation(sim, BY_FC)
            return None
        if self._ignition_due == NEVER:
            if self.attached > 1:
                return "the stage below is still attached: no air start to light"
            return "the last stage has lit already"
        if sim.phase == LANDED:
            return "the rocket is landed"
        self._ignite(sim, BY_FC)
        return None

    def _fire_separation(self, sim, by: str) -> None:
        if self.separation_late > 0.0:
            self._late = (sim.t + self.separation_late, by, sim.t)
            self.t_separation = NEVER
            return
        self._separate(sim, by, sim.t)

    def _ignite(self, sim, by: str) -> None:
        """Light the bottom stage's motors now (HIL): the same state, a lit model."""
        k = self.attached
        self._ignition_due = NEVER
        stage = self.spec.stages[k - 1]
        lit = not self.ignition_fails
        spec = self.spec
        if not lit:
            failed = tuple(replace(c, failed=tuple(range(c.count))) for c in stage.motors)
            stages = list(spec.stages)
            stages[k - 1] = replace(stage, motors=failed)
            spec = replace(spec, stages=tuple(stages))
        new = stack_model(spec, k, sim.t)
        self.ignite_at[k - 1] = sim.t
        self.model = new
        self._models.append((sim.t, new))
        sim.change_body(new, sim.s, sim.s, 0.0, self._final_burnout(new))
        self.t_separation = self._separation_due(new)
        self._burnout_due = new.motor.burnout_time
        self._record(sim, IGNITION, stage.name, sim.t, by, lit=lit)

    def _record(
        self, sim, event: str, stage: str, t: float, by: str = BY_SIMULATOR, **extra
    ) -> None:
        s = sim.s
        u, v, w = s[sv.U], s[sv.V], s[sv.W]
        self.events.append(
            {
                "event": event,
                "stage": stage,
                "by": by,
                "t_s": t,
                "altitude_m": sim.altitude(),
                "speed_mps": math.sqrt(u * u + v * v + w * w),
                "tilt_deg": tilt_deg(s),
                **extra,
            }
        )
        sim.events.append(Event(t, f"{stage}_{event}", by))

    def _separate(self, sim, by: str = BY_SIMULATOR, fired: float | None = None) -> None:
        t, s = sim.t, sim.s
        k = self.attached - 1  # the bottom stage, dropping
        stage, upper = self.spec.stages[k], self.spec.stages[k - 1]
        old = sim.model
        ignite = t + upper.ignition_delay
        # HIL: the stage above rides unlit until its ignition fires (``_ignite``)
        new = stack_model(self.spec, k, NEVER if self.hil else ignite)
        low = dropped_model(self.spec, k, self.ignite_at[k])
        m_c, x_c = old.mass.state(t)[:2]
        m_u, x_u = new.mass.state(t)[:2]
        m_b, x_b = low.mass.state(t)[:2]
        x_b += stage.x_fore
        j = stage.separation_impulse
        s_u = transfer(s, x_c - x_u, j / m_u)
        s_b = transfer(s, x_c - x_b, -j / m_b)
        late = {} if fired is None or fired == t else {"fired_t_s": fired}
        self._record(sim, SEPARATION, stage.name, t, by, **late)
        self.separation_split = (m_c, x_c, m_u, x_u, m_b, x_b)  # for the tests and logs
        du = j / m_u
        work = du * (s_u[sv.U] - du) + 0.5 * du * du  # the impulse's work per kg
        body = Simulation(low, stage.recovery or Recovery(), None, copy.deepcopy(sim.wind))
        body.resume(t, s_b, sim)
        self.dropped.append(DroppedStage(stage.name, body))
        self.attached = k
        if self.hil:
            self._ignition_due = ignite
        else:
            self.ignite_at[k - 1] = ignite
            self.t_ignition = ignite
        self.model = new
        self._models.append((t, new))
        plain = transfer(s, x_c - x_u, 0.0)
        sim.change_body(new, plain, s_u, work, self._final_burnout(new))
        self.t_separation = self._separation_due(new)
        self._burnout_due = new.motor.burnout_time

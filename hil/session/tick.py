"""One tick of a session as an ordered list of stages, declared in one place.

Like JSBSim's executive (``FGFDMExec`` runs its models in the order of one list), a
session runs its stages in the order of ``Session.stages``; ``session_stages`` declares
that list, so the order a reader sees is the order that runs. Each stage owns one
concern and has one method, ``run(tick)``; what a stage hands to the next travels in the
``Tick`` record, not in shared state. A mission adds its stages (events and faults
before the flight computer is read, continuous expectations at the end) by inserting
into the list (``StageList.insert_before`` / ``append``), not by overriding the session.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

from dynamics.offline import FlightDiverged, check_state

_SERVO_PARTS = ("CAN out", "loopback servos", "CAN in", "servo health")  # CanServos.parts_s


@dataclass
class Tick:
    """What the stages of one tick hand each other."""

    index: int  # ticks since the session started
    t: float  # session time, s
    commands: tuple[float, ...] = ()  # per-fin deflection commands, rad
    tvc: tuple[float, float] = (0.0, 0.0)  # thrust-vector angles, rad
    measured: Any = None  # servo-measured deflections (CAN), or None: the servo model
    frame: Any = None  # this tick's sensor samples (``SensorFrame``)
    answers: list[list] = field(default_factory=list)  # batches of actuator controls taken


class Stage(Protocol):
    """One step of the tick: a name, and ``run`` doing that step."""

    name: str

    def run(self, tick: Tick) -> None:
        """Do this stage's part of ``tick``."""
        ...


class StageList(list):
    """The tick's stages in running order; ``names()`` lists them, inserts are by name."""

    def names(self) -> list[str]:
        """The stage names, in running order."""
        return [s.name for s in self]

    def index_of(self, name: str) -> int:
        """Position of the stage called ``name`` (ValueError if there is none)."""
        return self.names().index(name)

    def insert_before(self, name: str, stage: Stage) -> None:
        """Run ``stage`` just before the stage called ``name``."""
        self.insert(self.index_of(name), stage)

    def insert_after(self, name: str, stage: Stage) -> None:
        """Run ``stage`` just after the stage called ``name``."""
        self.insert(self.index_of(name) + 1, stage)


class SessionLike(Protocol):
    """What a stage needs of the session that runs it (``hil.session.session.Session``
    is one); declared here so that the tick does not import the session's module."""

    fc: Any  # the flight-computer link (links.mavlink.link.FlightControllerLink)
    opt: Any
    rocket: Any
    sim: Any
    dt: float
    map: Any
    events: Any
    servos: Any
    sensors: Any
    stats: Any
    chores: Any
    quiet_gc: Any
    log: Any
    lockstep: Any
    messages: dict[str, int]
    controls: tuple[float, ...]
    launched: bool
    launch_kind: str
    t_launch: float | None
    t_fc_armed: float | None
    fc_armed: bool
    sensor_every: int
    sensor_phase: int
    sensor_sent_wall: float | None

    def take_answers(self, msgs: Any, tick: Tick) -> None: ...
    def take_fc_commands(self, t: float) -> None: ...
    def fc_event(self, name: str, how: str) -> None: ...
    def fc_is_armed(self) -> bool: ...
    def event(self, kind: str, **fields: Any) -> bool: ...
    def launch_due(self, t: float) -> bool: ...
    def log_sim_events(self) -> None: ...
    def state_moved(self) -> None: ...
    def observed(self) -> Any: ...
    def time_usec(self) -> int: ...
    def send_truth(self) -> None: ...
    def log_row(self, commands: Any, measured: bool) -> None: ...


class SessionStage:
    """Base of the stages that act on one session: it holds the session."""

    name = ""

    def __init__(self, session: SessionLike) -> None:
        self.session = session


def session_stages(session: SessionLike) -> StageList:
    """The tick of a session, in the order it runs."""
    return StageList(
        [
            FlightComputerIn(session),
            ActuatorMap(session),
            LaunchTrigger(session),
            Servos(session),
            Physics(session),
            SensorsOut(session),
            Log(session),
            Chores(session),
        ]
    )


class FlightComputerIn(SessionStage):
    """Read the flight computer: actuator controls, commands, status texts (no wait)."""

    name = "flight computer in"

    def run(self, tick: Tick) -> None:
        """Take what the flight computer sent, without waiting."""
        s = self.session
        now = time.monotonic()
        # non-blocking; a lockstep run waits for its answer after sending sensors
        s.take_answers(s.fc.poll(0.0), tick)
        s.take_fc_commands(tick.t)
        if s.opt.clock == "realtime" and s.fc.peer_quiet(now, s.rocket.hil.options.peer_hold_s):
            s.controls = (0.0,) * 16  # held the last command long enough: neutral


class ActuatorMap(SessionStage):
    """Channels to fin and TVC commands; channel-driven flight-computer events."""

    name = "actuator map"

    def run(self, tick: Tick) -> None:
        """Map the flight computer's channels to this tick's fin and TVC commands."""
        s = self.session
        tick.commands = s.map.fins(s.controls)
        tick.tvc = s.map.tvc(s.controls)
        for name in s.events.channels(tick.t, s.controls):
            s.fc_event(name, "channel")


class LaunchTrigger(SessionStage):
    """Note when the flight computer first arms, and launch when the trigger is due."""

    name = "launch trigger"

    def run(self, tick: Tick) -> None:
        """Note the first arming; launch when the trigger is met."""
        s = self.session
        t = tick.t
        if s.t_fc_armed is None and s.fc_is_armed():
            s.t_fc_armed = t
            s.event("fc_armed", source="actuator controls" if s.fc_armed else "heartbeat")
        if not s.launched and s.launch_due(t):
            s.launched = True
            s.t_launch = t
            s.event("launch", trigger=s.launch_kind)


class Servos(SessionStage):
    """Real servos (CAN): send the commands, read back the measured positions."""

    name = "servos"

    def run(self, tick: Tick) -> None:
        """Exchange commands and measured positions with the CAN servos, if any."""
        servos = self.session.servos
        if servos is not None:
            tick.measured = servos.exchange(tick.t, tick.commands)

    def parts(self) -> list[tuple[str, float]]:
        """This stage's last run split (``hil.session.tick_times``): CAN out, the loopback servos
        (when this process hosts them), CAN in, servo health."""
        servos = self.session.servos
        split = getattr(servos, "parts_s", None)
        if split is None:
            return []
        return list(zip(_SERVO_PARTS, split, strict=True))


class Physics(SessionStage):
    """Advance the 6DOF one step once launched (on the pad: hold the commands only). The
    physics at the new state (``Session.observed()``, the tick's observation, which the
    sensors, the ground truth, the log and the status line read) is evaluated once, when
    first asked for."""

    name = "physics"

    def run(self, tick: Tick) -> None:
        """Step the flight (or hold the pad); the new state's observation is due again."""
        s = self.session
        sim = s.sim
        if s.launched:
            try:
                sim.step(s.dt, tick.commands, tick.measured, tick.tvc)
                check_state(sim)
            except (ArithmeticError, ValueError) as exc:
                if isinstance(exc, FlightDiverged):
                    raise
                raise FlightDiverged(sim.t, f"{type(exc).__name__}: {exc}") from None
            s.log_sim_events()
        else:
            sim.commands = tick.commands
            if tick.measured is not None:
                sim.deflections = tick.measured
        s.state_moved()


class SensorsOut(SessionStage):
    """Sample the sensors; send HIL_SENSOR at its rate and phase (lockstep: await the
    answer), HIL_GPS when a fix is due, the heartbeat."""

    name = "sensors out"

    def __init__(self, session: SessionLike) -> None:
        super().__init__(session)
        self.imu = self.baro = self.mag = self.diff = None  # the latest sample of each
        self.fresh = 0  # fields_updated bits of samples that arrived since the last send
        self._sample_s = 0.0

    def parts(self) -> list[tuple[str, float]]:
        """This stage's last run split: the sensor models (and the physics evaluation they
        ask for), the rest under the stage's name (the MAVLink sends; lockstep: the wait)."""
        return [("sensors", self._sample_s)]

    def run(self, tick: Tick) -> None:
        """Sample the sensors and send what is due to the flight computer."""
        s = self.session
        fc = s.fc
        hil_opt = s.rocket.hil.options
        c0 = time.perf_counter()
        frame = tick.frame = s.sensors.poll(tick.t, s.observed)
        self._sample_s = time.perf_counter() - c0
        if frame.imu is not None:
            self.imu = frame.imu
        if frame.baro is not None:
            self.baro = frame.baro
        if frame.mag is not None:
            self.mag = frame.mag
        if frame.diff is not None:
            self.diff = frame.diff
        self.fresh |= s.sensors.mask(frame)
        if tick.index % s.sensor_every == s.sensor_phase and self.imu is not None:
            mask = self.fresh
            self.fresh = 0
            time_usec = s.time_usec()
            fc.send_sensors(time_usec, self.imu, self.baro, self.mag, self.diff, mask)
            s.messages["hil_sensor"] += 1
            s.sensor_sent_wall = time.perf_counter()
            if s.messages["hil_sensor"] % hil_opt.system_time_every == 1:
                fc.send_system_time(int(time.time() * 1e6), int(tick.t * 1000))
            if hil_opt.ground_truth:
                s.send_truth()
            if s.opt.clock in ("lockstep", "fast"):
                msgs = fc.await_answer(s.lockstep, fast=s.opt.clock == "fast")
                s.take_answers(msgs, tick)
        if frame.gps is not None:
            fc.send_gps(s.time_usec(), frame.gps)
            s.messages["hil_gps"] += 1
        fc.heartbeat_tick(time.monotonic())


class Log(SessionStage):
    """The tick's row of the state log, and the flight statistics."""

    name = "log"

    def run(self, tick: Tick) -> None:
        """Write the tick's state-log row and update the flight statistics."""
        s = self.session
        s.log_row(tick.commands, tick.measured is not None)
        last = s.sim.last
        if s.launched and last is not None:
            s.stats.update(last, margin=tick.index % 10 == 0)


class Chores(SessionStage):
    """The clock's chores: real time leaves them to the slack before the next deadline
    (here only when a loaded machine left none for half a second); lockstep and fast
    runs do them after every tick."""

    name = "chores"

    def run(self, tick: Tick) -> None:
        """Do the clock's chores that are due after this tick."""
        s = self.session
        if s.opt.clock == "realtime":
            if not s.chores.run_one_due(time.monotonic(), 0.5, tick.index, s.time_usec()):
                s.quiet_gc.collect_if_due(backlog=10)
            return
        s.log.tick()
        s.chores.after_tick(tick.index, s.time_usec())

"""Run a mission: build its rocket and links, fire its events, check its expectations."""

from __future__ import annotations

import copy
import heapq
import itertools
import math
import shutil
import sys
import tempfile
import threading
from contextlib import suppress
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from dynamics import state as sv
from dynamics.summary import ALPHA_MIN_AIRSPEED
from dynamics.wind_overlay import OverlaidWind, Overlay
from hil.config.motor_refs import resolve_motor_files
from hil.config.toml_write import dumps
from hil.errors import UserError, WriteFailed
from hil.missions.mission_file import MAV_CMDS, Mission, MissionEvent, check_against_rocket
from hil.missions.mission_queue import EventQueue
from hil.openrocket.rocket_source import load_rocket
from hil.runs.run_folder import read_json, write_json
from hil.session.can_servos import open_can_servos
from hil.session.faults import FaultyLink, FaultySensors
from hil.session.run_start import FC_EXPOSES, NoPeer, sigterm_as_stop, unflown_reason
from hil.session.session import (
    Session,
    SessionOptions,
    Stop,
    check_options,
    open_run_log,
    unflown_summary,
)
from hil.session.tick import SessionStage, Tick
from links.mavlink.wire import HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP


@dataclass
class Outcome:
    """One expectation checked: passed, the value seen, what was expected."""

    name: str
    passed: bool
    value: object
    detail: str
    key: str = ""  # the summary key judged (its unit: hil.missions.units)


def effective_rocket(mission: Mission, folder: Path) -> Path:
    """The rocket file with the mission's overrides merged in, written to ``folder``."""
    from hil.openrocket.rocket_source import rocket_data

    data = rocket_data(mission.rocket)
    merged = _merge(copy.deepcopy(data), mission.overrides)
    resolve_motor_files(merged, mission.rocket.parent)  # every stage's too
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "effective-rocket.toml"
    path.write_text(
        f"# {mission.rocket.name} with the overrides of mission {mission.name!r}\n" + dumps(merged)
    )
    return path


MOCK_SWITCH_INTERVAL_S = 1e-4  # s: see MissionRunner.run


def _merge(base: dict, over: dict) -> dict:
    """``over`` merged into ``base`` table by table; a None in ``over`` drops the key."""
    for k, v in over.items():
        if v is None:
            base.pop(k, None)
        elif isinstance(v, dict) and isinstance(base.get(k), dict):
            _merge(base[k], v)
        else:
            base[k] = v
    return base


class MissionSession(Session):
    """A session with the mission's events and continuous expectations in every tick."""

    def attach(self, mission: Mission, runner: MissionRunner) -> None:
        """Bind the mission and its runner; insert the mission's stages into the tick."""
        self.mission = mission
        self.runner = runner
        self.sensors = FaultySensors(self.sensors)
        self.sim.set_wind(OverlaidWind(self.sim.wind))
        self.pending = EventQueue(mission.events)
        self.timers: list[tuple[float, int, str, object]] = []  # heap of (t, n, what, undo)
        self._timer_seq = itertools.count()
        self._continuous = tuple(dict.fromkeys(e.key for e in mission.expectations if e.continuous))
        self.worst: dict[str, float] = {}  # continuous expectations: highest seen
        self.least: dict[str, float] = {}  # and lowest seen
        self.max_roll_rate = 0.0
        self.link_loss_s = 0.0
        self._answers = 0
        self._last_answer_t: float | None = None
        self.max_answer_lag_s = 0.0
        self.deployment_altitude_m: dict[str, float] = {}  # chute -> true altitude AGL
        self.deployment_speed_mps: dict[str, float] = {}  # chute -> airspeed
        # the mission's stages: its events and faults before the flight computer is read,
        # the answer lag once the tick's answers are in, its expectations at the end
        self.stages.insert_before("flight computer in", MissionEvents(self))
        self.stages.insert_after("sensors out", AnswerLag(self))
        self.stages.append(ContinuousExpectations(self))

    def run_mission_events(self, t: float) -> None:
        """Clear the faults whose time is up, fire the mission events now due."""
        if isinstance(self.fc, FaultyLink):
            self.fc.tick(t)
        if self.timers and t >= self.timers[0][0]:
            due = []
            while self.timers and t >= self.timers[0][0]:
                due.append(heapq.heappop(self.timers))
            for _, _, what, undo in sorted(due, key=lambda x: x[1]):  # in the order they were set
                undo()
                self.event("mission_fault_cleared", what=what)
        flight_t = self.sim.t if self.launched else None
        due = self.pending.due(
            self.session_time(), self.t_fc_armed, flight_t, self._flight_ref, self._quantity
        )
        for ev in due:
            self.runner.fire(self, ev)

    def add_timer(self, t: float, what: str, undo) -> None:
        """Undo a fault at session time ``t`` (``what`` names it in the events log)."""
        heapq.heappush(self.timers, (t, next(self._timer_seq), what, undo))

    def note_answer_lag(self, tick: Tick) -> None:
        """The largest lag of a lockstep answer behind the sensor time it answers."""
        for msgs in tick.answers:
            if msgs[-1].flags & HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP:
                # a lockstep answer carries the time_usec of the HIL_SENSOR it answers
                lag = (self.time_usec() - msgs[-1].time_usec) * 1e-6
                if lag > self.max_answer_lag_s:
                    self.max_answer_lag_s = lag

    def _flight_ref(self, ref: str) -> float | None:
        rec = self.sim.record
        tl = self.t_launch
        if ref == "arm":
            return None if self.t_fc_armed is None else self.t_fc_armed - (tl or self.t_fc_armed)
        return {
            "launch": 0.0 if tl is not None else None,
            "burnout": rec.t_burnout,
            "apogee": rec.t_apogee,
            "main": rec.chute_fired.get("main"),  # the main chute's deployment
            "rail_exit": rec.t_rail_exit,
        }.get(ref)

    def _quantity(self, name: str) -> float:
        last = self.sim.last
        s = self.sim.s
        if name == "altitude" or name == "altitude_m":
            return -s[sv.D]
        if name == "t":
            return self.sim.t
        if last is None:
            return 0.0
        if name in ("mach",):
            return last.mach
        if name in ("speed", "speed_mps"):
            return last.airspeed
        if name in ("alpha", "alpha_deg"):
            return math.degrees(
                math.acos(max(-1.0, min(1.0, math.cos(last.alpha) * math.cos(last.beta))))
            )
        if name in ("roll_rate", "roll_rate_dps"):
            return abs(math.degrees(s[sv.P]))
        if name == "q_dps":
            return abs(math.degrees(s[sv.Q]))
        raise UserError(f"mission {self.mission.path}: unknown quantity {name!r}")

    def watch(self, t: float) -> None:
        """Update the continuous expectations, the roll rate, the link-loss time and the
        chutes' deployment altitude and speed."""
        if not self.launched:
            return
        fired = self.sim.record.chute_fired
        if len(fired) != len(self.deployment_altitude_m):
            last = self.sim.last
            for name in fired:
                if name not in self.deployment_altitude_m:
                    self.deployment_altitude_m[name] = self.sim.altitude() - self._alt0
                    self.deployment_speed_mps[name] = 0.0 if last is None else last.airspeed
        p = abs(math.degrees(self.sim.s[sv.P]))
        if p > self.max_roll_rate:
            self.max_roll_rate = p
        n = self.messages["hil_actuator_controls"]
        if n != self._answers:
            self._answers = n
            self._last_answer_t = t
        elif self._last_answer_t is not None and t - self._last_answer_t > 0.1:
            self.link_loss_s += self.dt
        last = self.sim.last
        if self.sim.phase != "free":  # powered and coast flight only
            return
        for key in self._continuous:  # each quantity once, however many expectations name it
            if key.startswith("alpha") and (last is None or last.airspeed < ALPHA_MIN_AIRSPEED):
                continue  # near a vertical apogee the angle of attack means nothing
            v = self._quantity(key)
            hi = self.worst.get(key)
            lo = self.least.get(key)
            self.worst[key] = v if hi is None or v > hi else hi
            self.least[key] = v if lo is None or v < lo else lo


class MissionEvents(SessionStage):
    """Mission stage: fault timers and the events due, before the flight computer is read."""

    name = "mission events"

    def run(self, tick: Tick) -> None:
        """Fire the fault timers and mission events due at ``tick.t``."""
        self.session.run_mission_events(tick.t)


class AnswerLag(SessionStage):
    """Mission stage: how far the lockstep answers lag behind the sensors they answer."""

    name = "answer lag"

    def run(self, tick: Tick) -> None:
        """Note the lag of the answers this tick took."""
        self.session.note_answer_lag(tick)


class ContinuousExpectations(SessionStage):
    """Mission stage: the expectations checked every tick, once the tick is done."""

    name = "continuous expectations"

    def run(self, tick: Tick) -> None:
        """Check the continuous expectations at ``tick.t``."""
        self.session.watch(tick.t)


class MissionRunner:
    """Builds and runs one mission; ``run()`` returns (outcomes, summary). ``scorecard``
    then holds the flight computer's scorecard when an expectation named one of its keys."""

    def __init__(
        self,
        mission: Mission,
        log_dir: str,
        out=None,
        status: bool = False,
        progress: bool = False,
    ):
        self.mission = mission
        self.log_dir = log_dir
        self.out = out if out is not None else sys.stderr
        self.status = status
        self.progress = progress  # a short line every 5 s (without the status line)
        self.fired: list[dict] = []
        self.scorecard = None

    def run(self) -> tuple[list[Outcome], dict]:
        """Fly the mission; (outcomes, summary), the summary also in the run folder."""
        m = self.mission
        options = SessionOptions(
            clock=m.clock,
            duration_s=m.duration,
            launch_on=m.launch_on,
            log_dir=self.log_dir,
            seed=m.seed,
            status=self.status,
            progress=self.progress,
            **({"rate_hz": m.rate_hz} if m.rate_hz else {}),
            **({"sensor_rate_hz": m.sensor_rate_hz} if m.sensor_rate_hz else {}),
        )
        staging = Path(tempfile.mkdtemp(prefix="rocket-hil-mission-"))
        rocket_path = effective_rocket(m, staging)
        rocket = load_rocket(rocket_path)
        if m.ground_truth:
            from dataclasses import replace

            rocket = replace(
                rocket,
                hil=replace(rocket.hil, options=replace(rocket.hil.options, ground_truth=True)),
            )
        url = self._preflight(rocket, options, rocket_path)
        log = open_run_log(rocket, options, extra=[Path(m.path)], name=m.name)
        _move_effective(rocket_path, log)
        shutil.rmtree(staging, ignore_errors=True)
        for w in self._exposure:
            log.event(0.0, "exposed_listener", **w)
        servos = None
        mock = None
        stop = threading.Event()
        thread = None
        link = None
        fc_proc = None
        refused = False
        switch_interval = sys.getswitchinterval()
        try:
            with sigterm_as_stop():
                try:
                    servos = self._can(rocket, log)
                    link = FaultyLink(
                        url,
                        lockstep=m.clock != "realtime",
                        tlog_path=str(log.path("telemetry.tlog")),
                        telemetry_url=m.fc.telemetry_url or None,
                    )
                    # built before the wait: whatever the session refuses is refused now
                    session = MissionSession(
                        rocket, link, options, servos=servos, out=self.out, log=log
                    )
                    session.attach(m, self)
                    if m.fc.url == "mock" and m.clock != "realtime":
                        # lockstep: the loopback FC stepped by the link whenever it reads
                        # (FaultyLink.peer), the same exchange without a second thread
                        mock = self._start_mock(link, rocket)
                        link.peer = partial(mock.step, 0.0)
                    elif m.fc.url == "mock":
                        mock = self._start_mock(link, rocket)
                        thread = threading.Thread(
                            target=mock.run, kwargs={"stop": stop}, daemon=True, name="mock-fc"
                        )
                        thread.start()
                        # the loopback FC is a thread of this process: handed the
                        # interpreter only every 5 ms (CPython's default) it answers a
                        # reconnect or a fault later, the faster the simulator runs;
                        # every 0.1 ms, about as a process of its own would
                        sys.setswitchinterval(MOCK_SWITCH_INTERVAL_S)
                    if m.fc.url == "command":
                        fc_proc = self._start_command(link, log.dir)
                        if not _wait_for_program(link, fc_proc, m.fc.startup_timeout_s):
                            refused = True
                            raise NoPeer(_refused_why(m, url, fc_proc))
                    elif not link.wait_for_peer(30.0):
                        raise NoPeer(f"mission {m.name}: no flight controller on {url}")
                except BaseException as exc:
                    if refused:  # the flight computer's fate, not the tool's error
                        with suppress(WriteFailed):
                            link.close()
                        if servos is not None:
                            servos.close()
                        fc_proc.stop()
                        summary = unflown_summary("fc refused", str(exc), log.dir)
                        summary.update(_fc_fate(fc_proc, "refused"))
                        log.close(summary)
                        outcomes = [
                            Outcome(
                                e.name, False, None, "not flown: the flight computer refused", e.key
                            )
                            if e.continuous
                            else self._check(e, summary, None)
                            for e in m.expectations
                        ]
                        summary["passed"] = False
                        summary["expectations"] = [o.__dict__ for o in outcomes]
                        write_json(log.dir / "summary.json", summary)
                        return outcomes, summary
                    if link is not None:
                        with suppress(WriteFailed):  # the tlog's: nothing has flown
                            link.close()
                    if servos is not None:
                        servos.close()
                    stage = f"waiting for the flight computer on {url}" if link else "at start"
                    log.close(unflown_summary(*unflown_reason(exc, stage), log.dir))
                    raise
                if fc_proc is None:
                    summary = session.run()
                    # the loopback FC in this process: its fate is the session's
                    summary.update(
                        fc_fate="ok",
                        fc_crashed=False,
                        fc_hung=False,
                        fc_refused=False,
                        fc_exit_code=None,
                        fc_stderr_tail="",
                    )
                else:
                    from hil.missions.fc_process import Watchdog

                    answers = session.messages.__getitem__
                    with Watchdog(
                        fc_proc, lambda: answers("hil_actuator_controls"), m.fc.answer_timeout_s
                    ) as dog:
                        summary = session.run()
                    fate = dog.fate or (
                        "hung" if session.messages["hil_actuator_controls"] == 0 else "ok"
                    )
                    fc_proc.stop()
                    summary.update(_fc_fate(fc_proc, fate))
                    if fate != "ok":
                        summary["ended"] = f"fc {fate}"
        finally:
            if fc_proc is not None:
                fc_proc.stop()
            sys.setswitchinterval(switch_interval)
            stop.set()
            if thread is not None:
                thread.join(5.0)
            if mock is not None:
                mock.close()
            if servos is not None:
                servos.close()  # the session closed them, unless it never started
        if any(ev["do"] == "end" for ev in self.fired) and summary["ended"] == "terminated":
            summary["ended"] = "completed (mission end event)"
        summary["mission"] = m.name
        summary["mission_events"] = self.fired
        summary["max_roll_rate_dps"] = session.max_roll_rate
        summary["link_loss_s"] = session.link_loss_s
        summary["no_unhandled_servo_fault"] = _unhandled(summary) == 0
        ln, le = summary.get("landing_north_m"), summary.get("landing_east_m")
        summary["landing_distance_m"] = math.hypot(ln, le) if ln is not None else None
        rt = summary.get("realtime") or {}
        summary["overruns"] = rt.get("overruns", 0)
        summary["deployment_altitude_m"] = dict(session.deployment_altitude_m)
        summary["deployment_speed_mps"] = dict(session.deployment_speed_mps)
        summary.update(_fault_effects(session, summary))
        figures, self.scorecard = _scorecard(m, log.dir)
        summary.update(figures)
        outcomes = [self._check(e, summary, session) for e in m.expectations]
        summary["passed"] = all(o.passed for o in outcomes)
        summary["expectations"] = [o.__dict__ for o in outcomes]
        summary.pop("summary_error", None)
        try:
            write_json(log.dir / "summary.json", summary)
        except OSError as exc:  # a full disk: the session's summary (if written) stays
            summary["summary_error"] = (
                f"cannot write {log.dir / 'summary.json'}: [Errno {exc.errno}] {exc.strerror}"
            )
        return outcomes, summary

    def _preflight(self, rocket, options: SessionOptions, rocket_path: Path) -> str:
        """Everything checkable before a folder is made or anything waits; the FC URL."""
        from links.mavlink.urls import exposure_warning, parse_url

        m = self.mission
        try:
            check_against_rocket(m, rocket)
            can = m.can
            real_bus = (
                can is not None
                and can.mode != "simulated"
                and (can.url.partition(":")[0] if can.url else rocket.can.interface) != "virtual"
            )
            check_options(options, real_time_servos=real_bus)
            listens = m.fc.url in ("mock", "command")  # the FC is started for the mission
            url = m.fc.listen if listens else m.fc.url
            key = "[fc] listen" if listens else "[fc] url"
            u = parse_url(url, f"mission {m.path}: {key}")
            if m.fc.telemetry_url:
                parse_url(m.fc.telemetry_url, f"mission {m.path}: [fc] telemetry_url")
        except BaseException:
            shutil.rmtree(rocket_path.parent, ignore_errors=True)
            raise
        self._exposure = []
        text = exposure_warning(u, key, FC_EXPOSES)
        if text:
            print(f"rocket-hil mission: {text}", file=sys.stderr)
            self._exposure.append({"option": "[fc]", "url": u.text, "text": text})
        return url

    # -- links -------------------------------------------------------------------------------
    def _can(self, rocket, log):
        m = self.mission
        if m.can is None or m.can.mode == "simulated":
            return None
        from argparse import Namespace

        if rocket.can is None:
            raise UserError(
                f"mission {m.name}: [can] is set but {rocket.path} has no [can] "
                "table with its [[can.servos]]"
            )
        args = Namespace(can=m.can.url or None, can_mode=m.can.mode, mock_servos=m.can.mock_servos)
        return open_can_servos(rocket, args, log, m.seed)

    def _start_command(self, link, run_dir: Path):
        """Start the [fc] command for this run (its workdir ``fc-workdir`` in the run
        folder, its output in ``fc.log``)."""
        from hil.missions.fc_process import FcProcess, fill

        f = self.mission.fc
        workdir = run_dir / "fc-workdir"
        command = fill(f.command, link.conn.local_port, f.instance, str(workdir), self.mission.seed)
        try:
            return FcProcess(command, workdir, run_dir / "fc.log")
        except OSError as exc:
            raise NoPeer(f"mission {self.mission.name}: cannot start {command!r}: {exc}") from None

    def _start_mock(self, link, rocket):
        from hil.config.mock_fc_setup import mock_fc_config, staging_for_rocket
        from links.mocks.fc_mixer import FinChannel
        from links.mocks.fc_telemetry import TelemetryConfig
        from links.mocks.mock_fc import MockFlightController

        f = self.mission.fc
        port = link.conn.local_port
        fins = [FinChannel(c, math.radians(a), s) for c, a, s in f.fins]
        cfg = mock_fc_config(
            f,
            **({"fins": fins} if fins else {}),
            placement=f.placement,
            drogue_channel=f.drogue_channel,
            main_channel=f.main_channel,
            main_alt_m=f.main_alt,
            telemetry=TelemetryConfig(rate_hz=f.telemetry_hz),
            announce_lockstep=f.announce_lockstep,
        )
        if f.stage is not False:  # on by default for a staged rocket
            cfg.staging = staging_for_rocket(
                rocket,
                max_tilt_deg=f.max_tilt_deg,
                separation_delay_s=f.separation_delay_s,
                ignition_delay_s=f.ignition_delay_s,
            )
        return MockFlightController(f"tcp:127.0.0.1:{port}", cfg)

    # -- events ------------------------------------------------------------------------------
    def fire(self, session: MissionSession, ev: MissionEvent) -> None:
        """Carry out one mission event now."""
        t = session.session_time()
        p = ev.params
        a = ev.action
        rec = {
            "t_s": t,
            "t_flight_s": session.sim.t,
            "when": ev.when.text,
            "do": a,
            **{k: v for k, v in p.items()},
        }
        self.fired.append(rec)
        session.event("mission_event", **{k: v for k, v in rec.items() if k != "t_s"})
        dur = float(p.get("duration", math.inf))
        if a.startswith("servo-"):
            self._servo_fault(session, a[6:], p)
        elif a == "can-error-burst":
            self._mock_servos(session).error_burst(int(p.get("count", 20)))
        elif a == "can-bus-off":
            # on a virtual bus: every node goes silent and error frames flood the bus
            mock = self._mock_servos(session)
            mock.error_burst(int(p.get("count", 50)))
            for s in session.servos.config.servos:
                mock.inject(s.actuator_id, "offline")
            if math.isfinite(dur):
                session.add_timer(t + dur, "can-bus-off", mock.clear)
        elif a == "sensor-dropout":
            session.sensors.dropouts[p["sensor"]] = t + dur
        elif a == "sensor-bias":
            self._bias(session, ev, p)
        elif a == "sensor-saturation":
            session.sensors.accel_range = float(p.get("accel_range_g", 4.0)) * 9.80665
            session.sensors.accel_range_until = t + dur
        elif a == "gps-loss":
            session.sensors.gps_lost_until = t + dur
        elif a == "link-drop":
            session.fc.drop(t + dur)
        elif a == "link-latency":
            session.fc.latency_s = float(p.get("latency_s", 0.05))
            session.fc.latency_until = t + dur
        elif a in ("gust", "wind"):
            self._wind(session, a, p)
        elif a == "command":
            cmd = p["command"]
            cid = MAV_CMDS.get(cmd, cmd) if isinstance(cmd, str) else cmd
            if not isinstance(cid, int):
                raise UserError(f"mission event {ev.index}: unknown command {cmd!r}")
            params = tuple(float(x) for x in p.get("params", []))
            session.fc.send_command_long(cid, params)
        elif a in ("ignition-fails", "separation-late"):
            self._stage_fault(session, a, p)
        elif a == "end":
            raise Stop("mission end event")

    def _stage_fault(self, session, kind: str, p: dict) -> None:
        """A staging fault from now on (the next air start does not light; the next
        separation happens ``late_s`` after it fires), logged for the replay."""
        staging = session.sim.staging
        if kind == "ignition-fails":
            staging.ignition_fails = True
            session.event("stage_fault", fault=kind)
        else:
            staging.separation_late = float(p.get("late_s", 1.0))
            session.event("stage_fault", fault=kind, late_s=staging.separation_late)

    def _mock_servos(self, session):
        mock = getattr(session.servos, "mock", None) if session.servos is not None else None
        if mock is None:
            raise UserError(
                f"mission {self.mission.name}: servo and CAN faults need loopback "
                "CAN servos ([can] with mock_servos = true)"
            )
        return mock

    def _model_fault(self, session, kind: str, p: dict) -> None:
        """A servo fault on the simulated servo model (no CAN bus): stuck, or cleared."""
        from hil.missions.mission_file import model_servo_names

        name = p["servo"]
        model = session.sim.servo_models[model_servo_names(session.rocket)[name]]
        if kind == "clear":
            model.free()
            return
        if "duration" in p:
            session.add_timer(
                session.session_time() + float(p["duration"]), f"servo-{kind} {name}", model.free
            )
        pos = p.get("position_deg")
        model.stick(None if pos is None else math.radians(float(pos)))

    def _servo_fault(self, session, kind: str, p: dict) -> None:
        if session.servos is None:
            self._model_fault(session, kind, p)
            return
        mock = self._mock_servos(session)
        name = p["servo"]
        servo = next((s for s in session.servos.config.servos if s.name == name), None)
        if servo is None:
            names = ", ".join(s.name for s in session.servos.config.servos)
            raise UserError(f"mission {self.mission.name}: no CAN servo {name!r} (have {names})")
        if kind == "clear":
            mock.clear(servo.actuator_id)
            return
        if "duration" in p:
            session.add_timer(
                session.session_time() + float(p["duration"]),
                f"servo-{kind} {name}",
                lambda: mock.clear(servo.actuator_id),
            )
        kwargs = {}
        if "position_deg" in p:
            kwargs["position"] = math.radians(float(p["position_deg"]))
        for k in ("factor", "period", "duty"):
            if k in p:
                kwargs[k] = float(p[k])
        if "sigma_deg" in p:
            kwargs["sigma"] = math.radians(float(p["sigma_deg"]))
        mock.inject(servo.actuator_id, kind, **kwargs)

    def _bias(self, session, ev: MissionEvent, p: dict) -> None:
        def vec(v, n: int) -> tuple[float, ...]:
            vals = v if isinstance(v, list) else [v] * n
            if len(vals) != n or not all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in vals
            ):
                raise UserError(
                    f"mission {self.mission.path}: event {ev.index} ({ev.action}): "
                    f"expected a number or a list of {n} numbers, got {v!r}"
                )
            return tuple(float(x) for x in vals)

        sensor = p["sensor"]
        n = 3 if sensor in ("imu", "mag") else 1
        if "value" in p:
            session.sensors.bias[sensor] = vec(p["value"], n)
        if sensor == "imu" and "gyro_dps" in p:
            session.sensors.gyro_bias = tuple(math.radians(x) for x in vec(p["gyro_dps"], 3))

    def _wind(self, session, kind: str, p: dict) -> None:
        if "speed" in p:
            frm = math.radians(float(p.get("direction_deg", 0.0)))
            n, e = -float(p["speed"]) * math.cos(frm), -float(p["speed"]) * math.sin(frm)
            d = float(p.get("down", 0.0))
        else:
            n, e, d = (float(x) for x in p.get("ned", (0.0, 0.0, 0.0)))
        o = Overlay(
            t0=session.sim.t,
            n=n,
            e=e,
            d=d,
            shape="gust" if kind == "gust" else "step",
            duration=float(p.get("duration", 2.0)),
        )
        session.sim.wind.add(o)
        session.event(
            "wind_overlay", t0=o.t0, n=o.n, e=o.e, d=o.d, shape=o.shape, duration=o.duration
        )

    # -- expectations ------------------------------------------------------------------------
    def _check(self, e, summary: dict, session: MissionSession) -> Outcome:
        if e.continuous:
            hi, lo = session.worst.get(e.key), session.least.get(e.key)
            if e.max is not None and e.min is not None:
                value = None if hi is None else [lo, hi]
                ok = hi is not None and e.min <= lo and hi <= e.max
                return Outcome(
                    e.name, ok, value, f">= {e.min:g} and <= {e.max:g} every tick", e.key
                )
            value = hi if e.max is not None else lo
        else:
            value = summary
            for part in e.key.split("."):
                value = _entry(value, part)
        ok = value is not None
        detail = []
        if e.contains is not None:
            texts = value if isinstance(value, list) else [value]
            ok = any(isinstance(x, str) and e.contains in x for x in texts)
            detail.append(f"contains {e.contains!r}")
        if e.equals is not None:
            ok = value == e.equals
            detail.append(f"== {e.equals!r}")
        if e.min is not None:
            ok = ok and isinstance(value, int | float) and value >= e.min
            detail.append(f">= {e.min:g}")
        if e.max is not None:
            ok = ok and isinstance(value, int | float) and value <= e.max
            detail.append(f"<= {e.max:g}")
        return Outcome(e.name, bool(ok), value, " and ".join(detail), e.key)


def _entry(value, part: str):
    """``part`` of a summary value: a table's entry, a list's item by its index, or the
    first of a list of records whose ``event`` is ``part`` (``stage_events.ignition``)."""
    if isinstance(value, dict):
        return value.get(part)
    if isinstance(value, list):
        if part.isdigit():
            return value[int(part)] if int(part) < len(value) else None
        return next((x for x in value if isinstance(x, dict) and x.get("event") == part), None)
    return None


def _scorecard(mission: Mission, run_dir: Path):
    """The scorecard's figures when an expectation names one (none without the flight
    computer's telemetry: those expectations then fail, the reason in ``scorecard_error``),
    and the whole scorecard (``hil.scorecard.score.Scorecard``, or None)."""
    from hil.missions.mission_file import SCORECARD_KEYS

    named = any(e.key.split(".")[0] in SCORECARD_KEYS for e in mission.expectations)
    if not (named or mission.scorecard):
        return {}, None
    from hil.scorecard.score import score_run

    try:
        sc = score_run(run_dir)
    except UserError as exc:
        return {"scorecard_error": str(exc)}, None
    return {k: sc.report[k] for k in SCORECARD_KEYS}, sc


def _wait_for_program(link, fc_proc, timeout_s: float) -> bool:
    """Wait for the started program's HEARTBEAT; False when it exits first or the time
    is up."""
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if link.wait_for_peer(0.1):
            return True
        if fc_proc.exited():
            return link.wait_for_peer(0.05)
    return False


def _refused_why(mission: Mission, url: str, fc_proc) -> str:
    code = fc_proc.exit_code
    how = (
        f"it exited with status {code} before connecting"
        if code is not None
        else f"it did not connect within startup_timeout_s = {mission.fc.startup_timeout_s:g} s"
    )
    return f"mission {mission.name}: the flight computer {fc_proc.command!r} on {url}: {how}"


def _fc_fate(fc_proc, fate: str) -> dict:
    """The summary keys of a command-started flight computer's fate."""
    return {
        "fc_fate": fate,
        "fc_crashed": fate == "crashed",
        "fc_hung": fate == "hung",
        "fc_refused": fate == "refused",
        "fc_exit_code": fc_proc.exit_code,
        "fc_stderr_tail": fc_proc.tail(),
    }


def _move_effective(path: Path, log) -> None:
    dest = log.dir / "config" / "effective-rocket.toml"
    dest.write_text(path.read_text())

    info = read_json(log.dir / "run.json")
    info["effective_rocket"] = "config/effective-rocket.toml"
    write_json(log.dir / "run.json", info)


def _fault_effects(session: MissionSession, summary: dict) -> dict:
    """Summary keys that show what the injected faults did."""
    sensors = session.sensors
    counts: dict[str, int] = {}
    for ev in (summary.get("can") or {}).get("health_events", []):
        counts[ev["kind"]] = counts.get(ev["kind"], 0) + 1
    fc = session.fc
    return {
        "servo_health_counts": counts,
        "sensor_dropped": dict(sensors.dropped),
        "sensor_biased": dict(sensors.biased),
        "imu_saturated_samples": sensors.saturated,
        "gps_no_fix_messages": sensors.gps_no_fix,
        "gps_fix_lost_s": sensors.fix_lost_s(session.session_time()),
        "link_fault_dropped": getattr(fc, "dropped", 0),
        "link_fault_delayed": getattr(fc, "delayed", 0),
        "link_max_delay_s": getattr(fc, "max_delay_s", 0.0),
        "fc_answer_lag_max_s": session.max_answer_lag_s,
        "wind_overlays": len(session.sim.wind.overlays),
        "drift_m": math.hypot(session.sim.s[sv.N], session.sim.s[sv.E]),
        "can_error_frames": (summary.get("can") or {}).get("error_frames", 0),
    }


def _unhandled(summary: dict) -> int:
    """Servo faults the link never answered with a policy action.

    A fault is handled by a policy event after it, or by one still in force (a servo
    already flying on its policy when a second fault shows up); the policy ends when
    the servo has recovered from every fault. Bus faults (no servo) are handled by any
    policy event after them.
    """
    from links.can.health import FAULT_KINDS

    events = (summary.get("can") or {}).get("health_events", [])
    faults = set(FAULT_KINDS)
    pending: dict[str | None, int] = {}
    active: dict[str | None, set[str]] = {}
    in_policy: set[str | None] = set()
    for ev in events:
        who, kind = ev["servo"], ev["kind"]
        if kind in faults:
            active.setdefault(who, set()).add(kind)
            if who not in in_policy:
                pending[who] = pending.get(who, 0) + 1
        elif kind == "policy":
            in_policy.add(who)
            pending[who] = 0
            pending[None] = 0
        elif kind == "recovered":
            left = active.get(who, set())
            left.discard(ev.get("detail", ""))
            if not left:
                in_policy.discard(who)
    return sum(pending.values())

"""The HIL session: one tick after another, the flight controller in the loop.

A tick is the ordered list of stages in ``Session.stages`` (declared once, in
``hil.session.tick.session_stages``): read the flight computer; map channels to fin/TVC commands;
the launch trigger; the servos (real ones report measured positions); the 6DOF; the
sensors out (lockstep: await the answer); the state log; the clock's chores. Lockstep
blocks where a real-time run would wait for the clock, nowhere else.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from dynamics import state as sv
from dynamics.flight import DESCENT, FREE, LANDED, RAIL
from dynamics.offline import FlightDiverged, fixed_step_check
from dynamics.quaternion import to_euler
from dynamics.samples import GroundTruth
from dynamics.simulation import Observation, Simulation
from dynamics.summary import FlightStats, stage_figures
from hil.config import RocketFile
from hil.config.flight_setup import build_simulation, fallback_holds, stage_holds
from hil.config.motor_refs import motor_files
from hil.errors import UserError, WriteFailed
from hil.process.stop_signals import Stop, stop_on_signals
from hil.runs.run_folder import STATE_NAMES, RunLog, state_columns  # noqa: F401 (re-exported)
from hil.session.actuator_map import ActuatorMap, EventWatch
from hil.session.clock_chores import (  # noqa: F401 (time_base and the floor names: re-exported)
    FLOOR_S,
    FLUSH_S,
    MAX_FLOOR_US,
    TIME_FLOOR_FILE,
    ClockChores,
    TimeFloor,
    time_base,
    time_base_us,
)
from hil.session.pacing import (
    MachineTime,
    Pacer,
    QuietGc,
    RealtimeGrant,
    acquire_realtime,
    not_held_warning,
    own_work_verdict,
    set_timer_slack,
)
from hil.session.quantiles import LogHistogram
from hil.session.sensor_suite import SensorSuite
from hil.session.status_line import StatusFields, fc_altitude_error, format_status
from hil.session.tick import Tick, session_stages
from hil.session.tick_times import TickTimes
from links.mavlink.inbound import InboundCheck

if TYPE_CHECKING:  # pymavlink is loaded by the commands that open a link, not by replay
    from links.mavlink.link import FlightControllerLink, LinkEvent

CLOCKS = ("realtime", "lockstep", "fast")
PROGRESS_S = 5.0  # wall seconds between progress lines (SessionOptions.progress)
MAX_STATUSTEXTS = 100  # the summary's fc_statustexts: the first ones (the log has them all)
PHASE_CODE = {"pad": -1.0, RAIL: 0.0, FREE: 1.0, DESCENT: 2.0, LANDED: 3.0}


@dataclass(frozen=True)
class SessionOptions:
    """How a session runs: clock, rates, duration, launch trigger, log folder, seed."""

    clock: str = "realtime"
    rate_hz: float = 1000.0
    sensor_rate_hz: float = 250.0
    duration_s: float | None = None
    launch_on: str = "now"  # now | arm | time:T
    log_dir: str = "runs"
    seed: int = 1
    hardware: bool = False  # a serial link: real time only
    status: bool = True
    progress: bool = False  # without the status line: a short progress line every 5 s
    after_landing_s: float = 1.0
    rt_priority: bool = True  # realtime clock: SCHED_FIFO, locked memory, a pinned core


def parse_launch(text: str) -> tuple[str, float]:
    """--launch-on as (kind, time): now, arm or time:T."""
    if text in ("now", "arm"):
        return text, 0.0
    if text.startswith("time:"):
        try:
            t = float(text[5:])
        except ValueError:
            t = -1.0
        if t >= 0.0:
            return "time", t
    raise UserError(f"--launch-on {text!r}: expected arm, now or time:T (T in s)")


def open_run_log(
    rocket: RocketFile, options: SessionOptions, extra: list[Path] = (), name: str | None = None
) -> RunLog:
    """The run's folder, with a snapshot of the rocket file and its motor file; named
    ``<time>-<name>-<pid>``, ``name`` the rocket's unless given (a mission's)."""
    configs = [Path(rocket.path), *extra]
    for motor_rel in motor_files(rocket.raw):  # a staged rocket's every stage's
        configs.append(Path(rocket.path).parent / motor_rel)
    n_fins = sum(f.count for f in rocket.airframe.fins)
    meta = {
        "seed": options.seed,
        "clock": options.clock,
        "rate_hz": options.rate_hz,
        "sensor_rate_hz": options.sensor_rate_hz,
        "launch_on": options.launch_on,
        "duration_s": options.duration_s,
        "rocket_file": Path(rocket.path).name,
        # replays hold the chute fallbacks as the run did (absent in older runs: none)
        "chute_fallback_delay_s": fallback_holds(rocket),
    }
    holds = stage_holds(rocket)
    if holds is not None:  # a staged rocket: the stage events' fallbacks, for its replay
        meta["stage_fallback_delay_s"] = holds
    return RunLog(
        options.log_dir, name or rocket.airframe.name, state_columns(n_fins), meta, configs
    )


def check_options(options: SessionOptions, real_time_servos: bool = False) -> None:
    """Refuse options a session cannot run with (UserError), before anything is opened
    or waited for. ``real_time_servos``: CAN servos on a real bus (anything but
    ``virtual``: udp_multicast counts, its frames cross processes in real time)."""
    if options.clock not in CLOCKS:
        raise UserError(f"--clock {options.clock!r}: expected one of {', '.join(CLOCKS)}")
    if options.hardware and options.clock != "realtime":
        raise UserError(
            f"--clock {options.clock} against a serial (hardware) link: a real board "
            "stamps sensors with its own clock and ignores time_usec, so hardware runs "
            "in real time only (use --clock realtime)"
        )
    if real_time_servos and options.clock != "realtime":
        raise UserError(
            f"--clock {options.clock} with CAN servos on a real bus (anything but "
            "virtual:, udp_multicast included): servos run in real time only (use "
            "--clock realtime, or virtual: servos)"
        )
    if not 10.0 <= options.rate_hz <= 5000.0:
        raise UserError(f"--rate {options.rate_hz}: expected 10..5000 Hz")
    if not 1.0 <= options.sensor_rate_hz <= options.rate_hz:
        raise UserError(
            f"--sensor-rate {options.sensor_rate_hz}: expected 1 Hz up to "
            f"the physics rate ({options.rate_hz:g} Hz)"
        )
    parse_launch(options.launch_on)


def unflown_summary(ended: str, why: str, run_dir: Path | str | None) -> dict:
    """The summary of a run folder whose session never started (refused, no peer, a
    signal while waiting): ``flew`` false and why, so nobody takes it for a flight."""
    return {
        "ended": ended,
        "flew": False,
        "why": why,
        "run_dir": None if run_dir is None else str(run_dir),
        "ticks": 0,
        "sim_time_s": 0.0,
    }


def _held(signum, frame) -> None:
    """SIGTERM or SIGHUP while a run writes its summary: the run is ending already."""


class Session:
    """A run of one rocket against one flight-controller link (and optional CAN servos)."""

    def __init__(
        self,
        rocket: RocketFile,
        fc: FlightControllerLink,
        options: SessionOptions,
        servos=None,
        out=None,
        log: RunLog | None = None,
    ) -> None:
        check_options(options, real_time_servos=getattr(servos, "real_time_only", False))
        hil_opt = rocket.hil.options  # validated at load ([hil] ranges)
        self.rocket = rocket
        self.fc = fc
        from links.mavlink.link import LockstepPolicy

        self.lockstep = LockstepPolicy(
            resend_s=hil_opt.lockstep_resend_s,
            notice_s=hil_opt.lockstep_timeout_s,
            spin_s=hil_opt.lockstep_spin_s,
        )
        self.opt = options
        fc.set_clock_mode(options.clock)  # which answers count (the link's answer rule)
        self.servos = servos
        # sys.stderr as it is at the call (a caller may have redirected it), not at import
        self.out = sys.stderr if out is None else out
        self.launch_kind, self.launch_t = parse_launch(options.launch_on)
        self.dt_us = round(1e6 / options.rate_hz)
        self.dt = self.dt_us / 1e6
        self.sim: Simulation = build_simulation(
            rocket,
            seed=options.seed,
            fallback_hold=fallback_holds(rocket),
            stage_hold=stage_holds(rocket),
        )
        x_cg0 = self.sim.model.mass.state(0.0)[1]
        self.map = ActuatorMap(rocket.hil, rocket.airframe, x_cg0)
        self.events = EventWatch(rocket.hil.events)
        self.sensors = SensorSuite(rocket, options.seed, options.sensor_rate_hz)
        self.sensors.bind(self.sim)
        self.stats = FlightStats(self.sim)
        # the fixed step against the rocket's fastest motion, from its offline flight
        self.step_warning = fixed_step_check(
            build_simulation(rocket, seed=options.seed, staged=True), self.dt
        )
        self._observation: Observation | None = None  # of the current state (``observed``)
        self._alt0 = self.sim.altitude()  # the pad: the FC's origin, the scorecard's
        self.controls: tuple[float, ...] = (0.0,) * 16
        self.fc_armed = False  # the armed bit of the last HIL_ACTUATOR_CONTROLS
        self.t_fc_armed: float | None = None  # first seen armed, by either source
        self.launched = False
        self.t_launch: float | None = None
        self.ticks = 0
        self.floor = TimeFloor(Path(options.log_dir) / TIME_FLOOR_FILE, self.dt_us)
        self.time_base_us, self._floor_problem = time_base(self.floor.path, self.dt_us)
        if self._floor_problem is not None:
            self.floor.write(self.time_base_us)
        self.answered = False
        self.rtt = LogHistogram()  # round trips (s), in fixed memory however long the run
        self.sensor_sent_wall: float | None = None  # when the last HIL_SENSOR went out
        self._lockstep_warned = False
        self.messages = {"hil_sensor": 0, "hil_gps": 0, "hil_actuator_controls": 0}
        self.log: RunLog = log if log is not None else open_run_log(rocket, options)
        self.write_failure: WriteFailed | None = None  # the first log write refused
        self._ending = False  # the summary is being written: no write failure stops it
        self.pacer = Pacer(
            self.dt, max_catch_up_s=hil_opt.max_catch_up_s, on_rebase=self._clock_rebased
        )
        self.quiet_gc = QuietGc()
        self.machine_time = MachineTime()  # what the machine took from a real-time loop
        self._fine_slack = False
        self.rt_grant: RealtimeGrant | None = None
        # HIL_SENSOR goes out every ``sensor_every`` ticks, at a phase past the IMU's
        # latency and jitter, so time_usec advances by exactly one sensor period
        self.sensor_every = max(1, round(options.rate_hz / options.sensor_rate_hz))
        imu_cfg = rocket.hil.sensors.imu
        # an IMU sample is taken at the first tick at or after its jittered instant and
        # released ceil(latency / dt) ticks later: the last tick of that spread
        self.sensor_phase = (
            math.ceil(imu_cfg.latency_s / self.dt - 1e-9)
            + math.ceil(4.0 * imu_cfg.jitter_s / self.dt - 1e-9)
        ) % self.sensor_every
        self.chores = ClockChores(
            self._flush,
            self.floor,
            self._status_line
            if options.status
            else (self._progress_line if options.progress else None),
            flush_every_ticks=max(1, round(0.5 / self.dt)),
        )
        self._status_prev = (0.0, 0)  # (t, FC messages) at the last status line
        self._progress_at = time.perf_counter()
        self.wall0 = time.perf_counter()
        self._sim_events_logged = 0
        self._stage_events_logged = 0
        self.statustexts: list[str] = []  # the FC's first STATUSTEXTs, for the summary
        fc.set_event_handler(self._link_event)
        self.inbound = InboundCheck()  # what the flight computer sent that was refused
        self.stages = session_stages(self)  # the tick, in running order
        self.tick_times = TickTimes(slow_s=self.dt)  # each stage's own work
        self._durations: list[float] = []

    # -- helpers ---------------------------------------------------------------------------
    def session_time(self) -> float:
        """Session time of the current tick, s (since the first tick)."""
        return self.ticks * self.dt_us / 1e6

    def time_usec(self) -> int:
        """time_usec of the current tick (the run's time base plus the ticks)."""
        return self.time_base_us + self.ticks * self.dt_us

    def event(self, kind: str, **detail) -> bool:
        """Log an event; False if the log's rate limit for its kind suppressed it. A
        write failure stops the run (``WriteFailed``); once it is ending, none does."""
        if self.log is None:
            return False
        try:
            return self.log.event(self.session_time(), kind, tick=self.ticks, **detail)
        except WriteFailed as exc:
            self.write_failure = self.write_failure or exc
            if self._ending:
                return False
            raise

    def say(self, text: str) -> None:
        """A line on the console, also logged as a message event."""
        print(f"rocket-hil run: {text}", file=self.out, flush=True)
        self.event("message", text=text)

    def _link_event(self, ev: LinkEvent) -> None:
        """What the link reports: a line for the console, or an event for the log."""
        if ev.kind == "message":
            self.say(ev.text)
        else:
            self.event(ev.kind, text=ev.text, **ev.detail)

    # -- the loop ----------------------------------------------------------------------------
    def run(self) -> dict:
        """Run to landing, the duration, Ctrl-C, SIGTERM or SIGHUP, or a log that cannot
        be written; always writes the summary (``ended`` says which; ``signal`` names the
        signal; ``write_failed`` the file and errno)."""
        # the clocks start now, not when the session was built (before a wait for the peer)
        self.wall0 = time.perf_counter()
        if self.ticks == 0:
            self.time_base_us = time_base_us(self.floor.path, self.dt_us)
        ended = "completed"
        stop_signal = None
        try:
            with stop_on_signals():
                try:
                    self.log.event(
                        0.0, "time_base", time_base_us=self.time_base_us, dt_us=self.dt_us
                    )
                    if self._floor_problem is not None:
                        self.say(self._floor_problem)
                    if self.step_warning:
                        self.say(f"WARNING: {self.step_warning}")
                    self._loop()
                except (KeyboardInterrupt, Stop) as exc:
                    ended = "interrupted" if isinstance(exc, KeyboardInterrupt) else "terminated"
                    stop_signal = getattr(exc, "signal_name", None)
                    self._end_event(ended)
                except WriteFailed as exc:
                    # the disk filled (or the like): the flight stops here as at a SIGTERM;
                    # what was written stays readable, the summary names the file
                    self.write_failure = self.write_failure or exc
                    ended = "write failed"
                    self._end_event(ended)
                except FlightDiverged as exc:
                    # the physics lost the flight (a tumble or spin-up the step cannot
                    # follow): the run ends with its logs and a summary that says so
                    ended = f"diverged: {exc}"
                    self._end_event(ended)
                    self.say(f"{exc}: the run ends here; check the rocket file, or a higher --rate")
                except Exception as exc:
                    ended = f"error: {type(exc).__name__}: {exc}"
                    self._end_event(ended)
                    raise
        finally:
            # a second SIGTERM or SIGHUP while the summary is written does not cut it
            with stop_on_signals(handler=_held):
                summary = self._end(ended, stop_signal)
        return summary

    def _end_event(self, reason: str) -> None:
        """The ``end`` event: the run is ending, and no write failure stops that (the
        first is named in the summary)."""
        self._ending = True
        self.event("end", reason=reason)

    def _end(self, ended: str, stop_signal: str | None) -> dict:
        """Stop the flight (servos and link closed), write the summary; never raises a
        write failure: the first one is named in the summary's ``write_failed``."""
        self._ending = True
        self._fly_dropped()
        summary = self.summary(ended)
        if stop_signal is not None:
            summary["signal"] = stop_signal
        if summary["realtime_held"] is False:
            self._realtime_not_held(summary["realtime"], summary["tick_work"])
        if self.servos is not None:
            self.servos.close()
        try:
            self.fc.close()
        except WriteFailed as exc:  # the tlog's last flush
            self.write_failure = self.write_failure or exc
        self.floor.write(self.time_usec() + self.dt_us)
        failure = self.write_failure or self.log.failed
        if failure is not None:
            summary["write_failed"] = failure.as_dict()
            if ended == "completed":  # only the last flush failed: the folder is not whole
                summary["ended"] = "write failed"
        self.log.close(summary)  # names a failure of its last flushes the same way
        return summary

    def _fly_dropped(self) -> None:
        """Each stage that dropped away flown on to the ground, offline (its landing in
        the summary's ``dropped_stages``); none flies the session's own body."""
        from dynamics.offline import fly

        staging = self.sim.staging
        for body in staging.dropped if staging is not None else ():
            wind = body.sim.wind
            if hasattr(wind, "base"):  # a mission's overlays: the rocket's own wind offline
                body.sim.set_wind(wind.base)
            if body.sim.phase != LANDED:
                try:
                    fly(body.sim, "ground", record=False)
                except FlightDiverged:
                    pass  # its landing stays unknown (None)

    def _clock_rebased(self, k: int, gap_s: float) -> None:
        """Real time: a stall of ``gap_s`` before tick ``k`` re-based the clock."""
        self.event(
            "clock_rebased",
            gap_s=round(gap_s, 6),
            max_catch_up_s=self.pacer.max_catch_up_s,
            missed_ticks=int(gap_s / self.dt),
        )

    def _loop(self) -> None:
        opt = self.opt
        self.event("start", clock=opt.clock)
        realtime = opt.clock == "realtime"
        old_slack = None
        landed_at = None
        rebase = realtime  # the schedule starts once the loop's first tick is done
        # real time with CAN servos: what a tick left for after it (the frames on a real
        # bus, the capture's lines) is done then (hil.session.can_servos)
        after_tick = getattr(self.servos, "send_deferred", None) if realtime else None
        if after_tick is not None:
            self.servos.after_ticks()
        try:
            # inside the try: whatever fails from here on, the thread gets its scheduling,
            # affinity and memory back (a test process or a caller's thread runs on after)
            if realtime:
                old_slack = set_timer_slack(1000)
                self._fine_slack = old_slack is not None
                if opt.rt_priority:
                    self.rt_grant = acquire_realtime()
                    self.say(self.rt_grant.describe())
                self.quiet_gc.start()
                self.machine_time.start(self.rt_grant.cpu if self.rt_grant is not None else None)
                self.pacer.start()
            while True:
                t = self.session_time()
                if opt.duration_s is not None and t >= opt.duration_s:
                    self.event("end", reason="duration")
                    break
                if landed_at is not None and t - landed_at >= opt.after_landing_s:
                    self.event("end", reason="landed")
                    break
                if realtime:
                    self.pacer.wait(self.ticks, self._slack)
                self.tick()
                if after_tick is not None:
                    after_tick()
                if rebase:
                    rebase = False
                    self.pacer.rebase(self.ticks)
                if self.sim.phase == LANDED and landed_at is None:
                    landed_at = t
                self.ticks += 1
        finally:
            if realtime:
                self.machine_time.stop()
                self.quiet_gc.stop()
                if old_slack is not None:
                    set_timer_slack(old_slack)
                if self.rt_grant is not None:
                    self.rt_grant.release()

    def _slack(self, deadline: float) -> None:
        """Real time, in the slack before a deadline: one periodic chore, else a small gc."""
        if not self.chores.run_one_due(time.monotonic(), 0.0, self.ticks, self.time_usec()):
            self.quiet_gc.collect_if_due()

    def _flush(self) -> None:
        self.log.flush()
        self.fc.flush()

    def tick(self) -> None:
        """One tick: every stage of ``self.stages``, in order, each one timed
        (``hil.session.tick_times``)."""
        tick = Tick(self.ticks, self.session_time())
        times = self.tick_times
        rows = times.layout(self.stages)
        durations = self._durations
        del durations[:]
        clock = time.perf_counter
        cpu0 = time.thread_time()
        t0 = clock()
        for stage in self.stages:
            stage.run(tick)
            t1 = clock()
            durations.append(t1 - t0)
            t0 = t1
        times.add(rows, durations, time.thread_time() - cpu0)

    def take_answers(self, msgs, tick: Tick) -> None:
        """Take the flight computer's actuator controls (the last one counts)."""
        if not msgs:
            return
        tick.answers.append(msgs)
        m = msgs[-1]
        self.controls = m.controls
        self.fc_armed = m.armed
        self.messages["hil_actuator_controls"] += len(msgs)
        if self.sensor_sent_wall is not None:
            self.rtt.add(time.perf_counter() - self.sensor_sent_wall)
            self.sensor_sent_wall = None
        if not self.answered:
            self.answered = True
            self.event("peer_answering", lockstep=bool(m.lockstep))
        if self.opt.clock == "lockstep" and not m.lockstep and not self._lockstep_warned:
            self._lockstep_warned = True
            self.say(
                "the flight controller does not set the lockstep flag in "
                "HIL_ACTUATOR_CONTROLS: it is not running lockstep (PX4 SITL does; "
                "hardware does not)"
            )

    def take_fc_commands(self, t: float) -> None:
        """Log the flight computer's COMMAND_LONGs and STATUSTEXTs; fire their events."""
        for c in self.fc.take_commands():
            params = self.inbound.command_params(c.params)
            self.event("fc_command", command=c.command, params=list(params))
            for name in self.events.command(t, c.command, params):
                self.fc_event(name, f"command {c.command}")
        for st in self.fc.take_statustexts():
            severity, text = self.inbound.statustext(st.severity, st.text)
            logged = self.event("statustext", severity=severity, text=text)
            if len(self.statustexts) < MAX_STATUSTEXTS:
                self.statustexts.append(text)
            if self.opt.status and logged:  # a flood is not echoed to the terminal either
                print(f"rocket-hil run: FC says: {text}", file=self.out, flush=True)

    def fc_event(self, name: str, how: str) -> None:
        """A flight-computer event (ignition launches, a chute name fires that chute; on
        a staged rocket separation and ignition stage it, ``stage_command``)."""
        self.event("fc_event", what=name, how=how)
        if self.sim.staging is not None and name in ("separation", "ignition"):
            if self.launched:
                self.stage_command(name)
            return
        if name == "ignition":
            if not self.launched:
                self.launched = True
                self.t_launch = self.session_time()
                self.event("launch", trigger="fc ignition")
            return
        if self.launched:
            self.sim.fire_chute(name, f"flight computer ({how})")

    def launch_due(self, t: float) -> bool:
        """Whether the launch trigger (now, time:T, arm) is met at session time ``t``."""
        if self.launch_kind == "now":
            return True
        if self.launch_kind == "time":
            return t >= self.launch_t
        return self.fc_is_armed()

    def fc_is_armed(self) -> bool:
        """Armed by HIL_ACTUATOR_CONTROLS' mode flag or by the flight computer's HEARTBEAT
        (PX4 SITL sends few HEARTBEATs on its simulator link; the controls carry it)."""
        return self.fc_armed or bool(self.fc.peer_armed)

    def observed(self) -> Observation:
        """The physics evaluated at the current state (``Simulation.observe``): once per
        state, when first asked for (a tick whose sensors sample nothing needs none)."""
        if self._observation is None:
            self._observation = self.sim.observe()
        return self._observation

    def state_moved(self) -> None:
        """The physics stage has run: the next ``observed()`` evaluates the new state."""
        self._observation = None

    def stage_command(self, name: str) -> None:
        """The flight computer stages the rocket now (its separation or ignition): logged
        as ``stage_command`` with its tick (what a replay fires again), and why nothing
        happened if it did not."""
        why = self.sim.staging.command(self.sim, name)
        self.event("stage_command", what=name, refused=why)
        if why is not None:
            self.say(f"the flight computer's {name} command did nothing: {why}")
        self.log_stage_events()

    def log_sim_events(self) -> None:
        """Log the simulation's new events (liftoff, rail exit, chutes, landing)."""
        evs = self.sim.events
        while self._sim_events_logged < len(evs):
            e = evs[self._sim_events_logged]
            self.event(e.name, t_flight_s=e.t, detail=e.detail)
            self._sim_events_logged += 1
        if self.sim.staging is not None:
            self.log_stage_events()

    def log_stage_events(self) -> None:
        """Log each new separation and ignition (``stage_event``: who fired it, the flight
        time, and the truth then: altitude, speed, tilt from vertical)."""
        evs = self.sim.staging.events
        while self._stage_events_logged < len(evs):
            e = evs[self._stage_events_logged]
            self._stage_events_logged += 1
            names = {"event": "what", "t_s": "t_flight_s"}
            self.event("stage_event", **{names.get(k, k): v for k, v in e.items()})

    def send_truth(self) -> None:
        """HIL_STATE_QUATERNION: the true state, for a flight computer that wants it."""
        sim = self.sim
        s = sim.s
        lat, lon, alt = self.sensors.gps.frame.to_geodetic(s[sv.N], s[sv.E], s[sv.D])
        obs = self.observed()
        f, air = obs.specific_force, obs.loads.airspeed
        self.fc.send_state(
            self.time_usec(),
            GroundTruth(
                (s[sv.Q0], s[sv.Q1], s[sv.Q2], s[sv.Q3]),
                (s[sv.P], s[sv.Q], s[sv.R]),
                lat,
                lon,
                alt,
                sim.velocity_ned(),
                air,
                air,
                f,
            ),
        )

    def log_row(self, commands, measured: bool) -> None:
        """Append this tick's row to the state log."""
        sim = self.sim
        last = sim.last
        if last is None or not self.launched:
            d = self.observed().loads
            extra = (0.0, 0.0, 0.0, 0.0, d.mass, d.x_cg, 0.0, 0.0, 0.0, 0.0)
        else:
            extra = (
                last.mach,
                last.alpha,
                last.beta,
                last.airspeed,
                last.mass,
                last.x_cg,
                last.thrust,
                last.fx,
                last.fy,
                last.fz,
            )
        phase = PHASE_CODE[sim.phase] if self.launched else PHASE_CODE["pad"]
        deflections = sim.deflections
        if len(deflections) < len(commands):  # a stage dropped away with its fins
            deflections = deflections + (0.0,) * (len(commands) - len(deflections))
        self.log.row(
            (
                float(self.ticks),
                self.session_time(),
                sim.t,
                phase,
                *sim.s,
                *commands,
                *deflections,
                *sim.tvc,
                *extra,
                float(self.launched),
                float(measured),
                time.monotonic(),
            )
        )

    def _progress_line(self, now: float) -> None:
        """A short line every PROGRESS_S of wall time: how far the flight has got."""
        if now - self._progress_at < PROGRESS_S:
            return
        self._progress_at = now
        t = self.session_time()
        where = (
            f"flight time {t - self.t_launch:.1f} s (session {t:.1f} s), altitude "
            f"{self.sim.altitude():.0f} m, {self.sim.phase}"
            if self.launched and self.t_launch is not None
            else f"session {t:.1f} s, on the pad"
        )
        print(f"  ... {where}", file=self.out, flush=True)

    def _status_line(self, now: float) -> None:
        """Print the live status line (``now``: perf_counter)."""
        sim = self.sim
        wall = now - self.wall0
        t = self.session_time()
        n_in = self.messages["hil_actuator_controls"]
        t0, n0 = self._status_prev
        self._status_prev = (t, n_in)
        d = self.observed().loads
        fields = StatusFields(
            t=t,
            real_time_factor=t / wall if wall > 0 else None,
            phase=sim.phase if self.launched else "pad",
            altitude_m=sim.altitude(),
            airspeed_mps=d.airspeed,
            mach=d.mach,
            alpha_deg=math.degrees(d.alpha) if sim.phase == FREE else None,
            fc_rate=(n_in - n0) / (t - t0) if t > t0 else 0.0,
            overruns=self.pacer.overruns if self.opt.clock == "realtime" else 0,
        )
        fields.fc_alt_error_m = self._fc_alt_error()
        fields.fc_refused = (
            self.map.stats.nan + self.map.stats.inf + sum(self.inbound.rejected.values())
        )
        faults: dict[int, frozenset[str]] = {}
        if self.servos is not None:
            fields.can = True
            fields.can_age_s, faults = self.servos.health()
            fields.can_faults = sorted({k for ks in faults.values() for k in ks})
        start = 0
        shown = self._status_sets()
        for fin_set in self.rocket.airframe.fins:
            idx = range(start, start + fin_set.count)
            start += fin_set.count
            if fin_set.name in shown:
                fields.fins.append(
                    (
                        fin_set.name,
                        tuple(math.degrees(sim.deflections[i]) for i in idx),
                        tuple(i in faults for i in idx),
                    )
                )
        print(format_status(fields), file=self.out, flush=True)

    def _fc_alt_error(self) -> float | None:
        """The FC's newest altitude estimate (its telemetry) minus the truth then."""
        watch = self.fc.estimate
        est = None if watch is None else watch.latest
        if est is None:
            return None
        sim = self.sim
        age = self.fc.clock_now() - est.received_at
        return fc_altitude_error(
            est,
            lockstep=self.opt.clock in ("lockstep", "fast"),
            time_base_us=self.time_base_us,
            t_now=self.session_time(),
            age_s=age,
            alt_now=sim.altitude() - self._alt0,
            vz_up_now=-sim.velocity_ned()[2],
        )

    def _status_sets(self) -> set[str]:
        """The fin sets the status line shows: those the flight computer or CAN servos
        drive, else every movable one."""
        driven = {s.fins for s in self.rocket.hil.surfaces}
        if self.servos is not None:
            driven |= {s.fins for s in self.servos.config.servos}
        return driven or {f.name for f in self.rocket.airframe.fins if f.movable}

    # -- the summary -------------------------------------------------------------------------
    def summary(self, ended: str) -> dict:
        """The run's summary (summary.json) as it stands."""
        wall = time.perf_counter() - self.wall0
        t_end = self.session_time()
        flight = self.stats.result()
        rtt = self.rtt

        def pct(p):
            # exact up to 4096 round trips, then within 0.5 % (hil.session.quantiles)
            return rtt.quantile(p) * 1e3 if rtt.n else None

        s = self.sim.s
        roll, pitch, yaw = to_euler(s[sv.Q0], s[sv.Q1], s[sv.Q2], s[sv.Q3])
        link = self.fc.stats()
        rt = self._realtime_stats() if self.opt.clock == "realtime" else None
        if self.step_warning:
            flight["warnings"] = [self.step_warning, *flight["warnings"]]
        out = {
            **flight,
            "ended": ended,
            "flew": self.launched,
            "run_dir": str(self.log.dir) if self.log else None,
            "clock": self.opt.clock,
            "ticks": self.ticks,
            "sim_time_s": t_end,
            "t_launch_s": self.t_launch,
            "fc_armed": self.t_fc_armed is not None,
            "t_fc_armed_s": self.t_fc_armed,
            "wall_time_s": wall,
            "real_time_factor": t_end / wall if wall > 0 else None,
            "realtime": rt,
            "realtime_held": None if rt is None else rt["held"],
            "messages": dict(self.messages),
            "rates_hz": {k: v / t_end for k, v in self.messages.items()} if t_end else {},
            "round_trip_ms": {"min": pct(0), "p50": pct(50), "p99": pct(99), "n": rtt.n},
            "clock_rebased": self.pacer.clock_rebased,
            "link": link,
            "actuator_map": self.map.stats.as_dict(),
            "fc_rejected": self._fc_rejected(),
            "fc_events": dict(self.events.fired),
            "fc_statustexts": list(self.statustexts),
            "fc_drogue_minus_apogee_s": self._drogue_vs_apogee(),
            "final_attitude_deg": [math.degrees(roll), math.degrees(pitch), math.degrees(yaw)],
            "tick_work": self.tick_times.as_dict(),
        }
        if self.sim.staging is None:  # one stage: the staged keys, none of them happened
            out.update(stage_events=[], dropped_stages=[], booster=None)
            out.update(stage_figures([], ""))
        if self.servos is not None:
            out["can"] = self.servos.summary()
        return out

    def _fc_rejected(self) -> dict[str, int]:
        """Values from the flight computer refused, by ``message.field.reason``."""
        out = self.inbound.as_dict()
        if self.events.rejected:
            out["command_long.event_params.nonfinite"] = self.events.rejected
        return out

    def _realtime_not_held(self, rt: dict, work: dict) -> None:
        verdict = own_work_verdict(rt, work)
        self.event(
            "realtime_not_held",
            overrun_pct=rt["overrun_pct"],
            p99_lateness_us=rt["lateness_us"]["p99"],
            thresholds=rt["thresholds"],
            own_work=None if verdict is None else verdict["own_work"],
            stages=None if verdict is None else [n for n, _ in verdict["stages"]],
        )
        print(f"rocket-hil run: {not_held_warning(rt, work)}", file=self.out, flush=True)

    def _realtime_stats(self) -> dict:
        return {
            **self.pacer.stats(),
            "gc_collections": self.quiet_gc.collections,
            "machine": self.machine_time.as_dict(),
            "fine_timer_slack": self._fine_slack,
            "rt": self.rt_grant.as_dict() if self.rt_grant is not None else None,
        }

    def _drogue_vs_apogee(self) -> float | None:
        rec = self.sim.record
        fired = self.events.fired.get("drogue")
        if fired is None or rec.t_apogee is None or self.t_launch is None:
            return None
        return (fired - self.t_launch) - rec.t_apogee

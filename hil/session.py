"""The HIL session: one tick after another, the flight controller in the loop.

One tick, in this order: read actuator commands from the flight-controller link; map
channels to fin/TVC commands; drive the actuators (the servo model, or real servos whose
measured positions come back); advance the 6DOF; sample the sensors; send them; log.
Lockstep blocks where a real-time run would wait for the clock, nowhere else.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from dynamics.flight import DESCENT, FREE, LANDED, RAIL
from dynamics.quaternion import to_euler
from dynamics.simulation import Simulation
from dynamics.summary import FlightStats
from hil.actuator_map import ActuatorMap, EventWatch
from hil.config import RocketFile
from hil.errors import UserError
from hil.flight_setup import build_simulation
from hil.pacing import Pacer, QuietGc, not_held_warning, set_timer_slack
from hil.run_log import RunLog
from hil.sensor_suite import SensorSuite

CLOCKS = ("realtime", "lockstep", "fast")
TIME_FLOOR_FILE = ".time_usec_floor"
FLUSH_S = 0.5  # logs pushed to their files at least this often (wall clock)
FLOOR_S = 0.5  # the time-base floor file rewritten this often
PHASE_CODE = {"pad": -1.0, RAIL: 0.0, FREE: 1.0, DESCENT: 2.0, LANDED: 3.0}
STATE_NAMES = ["n", "e", "d", "u", "v", "w", "q0", "q1", "q2", "q3", "p", "q", "r"]


def time_base_us(floor_path: Path, dt_us: int) -> int:
    """The run's first time_usec: this machine's monotonic clock (µs since it booted,
    like a flight controller's own boot clock, so PX4's time_boot_ms stays small and
    readable), but never below the last run's floor.

    A lockstep run gets ahead of the wall clock, so a new run against the same SITL
    would otherwise start behind where the last one ended; the floor file (written by
    each run in its log folder) keeps time_usec increasing across runs.
    """
    base = int(time.monotonic() * 1e3) * 1000
    try:
        floor = int(floor_path.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        floor = 0
    return max(base, floor + dt_us)


class Stop(Exception):
    """SIGTERM or a requested end: finish the run cleanly and write the summary."""


@dataclass(frozen=True)
class SessionOptions:
    clock: str = "realtime"
    rate_hz: float = 1000.0
    sensor_rate_hz: float = 250.0
    duration_s: float | None = None
    launch_on: str = "now"  # now | arm | time:T
    log_dir: str = "runs"
    seed: int = 1
    hardware: bool = False  # a serial link: real time only
    status: bool = True
    after_landing_s: float = 1.0


def parse_launch(text: str) -> tuple[str, float]:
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


def state_columns(n_fins: int) -> list[str]:
    return (
        ["tick", "t_s", "t_flight_s", "phase", *STATE_NAMES]
        + [f"cmd_{i}" for i in range(n_fins)]
        + [f"defl_{i}" for i in range(n_fins)]
        + [
            "tvc_pitch",
            "tvc_yaw",
            "mach",
            "alpha",
            "beta",
            "airspeed",
            "mass",
            "x_cg",
            "thrust",
            "fx",
            "fy",
            "fz",
            "launched",
            "measured",
            "mono_s",  # the machine's monotonic clock at this tick: the tlog's and CAN log's base
        ]
    )


def open_run_log(rocket: RocketFile, options: SessionOptions, extra: list[Path] = ()) -> RunLog:
    """The run's folder, with a snapshot of the rocket file and its motor file."""
    configs = [Path(rocket.path), *extra]
    motor_rel = rocket.raw.get("motor", {}).get("thrust_curve")
    if motor_rel:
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
    }
    return RunLog(options.log_dir, rocket.airframe.name, state_columns(n_fins), meta, configs)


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


class Session:
    """A run of one rocket against one flight-controller link (and optional CAN servos)."""

    def __init__(
        self,
        rocket: RocketFile,
        fc,
        options: SessionOptions,
        servos=None,
        out=sys.stderr,
        log: RunLog | None = None,
    ) -> None:
        check_options(options, real_time_servos=getattr(servos, "real_time_only", False))
        self.rocket = rocket
        self.fc = fc
        self.opt = options
        self.servos = servos
        self.out = out
        self.launch_kind, self.launch_t = parse_launch(options.launch_on)
        self.dt_us = round(1e6 / options.rate_hz)
        self.dt = self.dt_us / 1e6
        self.sim: Simulation = build_simulation(rocket, seed=options.seed)
        x_cg0 = self.sim.model.mass.state(0.0)[1]
        self.map = ActuatorMap(rocket.hil, rocket.airframe, x_cg0)
        self.events = EventWatch(rocket.hil.events)
        self.sensors = SensorSuite(rocket, options.seed, options.sensor_rate_hz)
        self.sensors.bind(self.sim)
        self.stats = FlightStats(self.sim)
        self.controls: tuple[float, ...] = (0.0,) * 16
        self.fc_armed = False  # the armed bit of the last HIL_ACTUATOR_CONTROLS
        self.t_fc_armed: float | None = None  # first seen armed, by either source
        self.launched = False
        self.t_launch: float | None = None
        self.k = 0
        self._floor_path = Path(options.log_dir) / TIME_FLOOR_FILE
        self.time_base_us = time_base_us(self._floor_path, self.dt_us)
        self._floor_written = 0.0
        self._floor_k = 0
        self.last_controls_wall: float | None = None
        self.answered = False
        self.rtt: list[float] = []
        self._sensor_sent_wall: float | None = None
        self._epoch = None
        self._lockstep_warned = False
        self._peer_lost = False
        self.messages = {"hil_sensor": 0, "hil_gps": 0, "hil_actuator_controls": 0}
        self.log: RunLog = log if log is not None else open_run_log(rocket, options)
        self.pacer = Pacer(self.dt)
        self.quiet_gc = QuietGc()
        self._fine_slack = False
        self._flushed_at = time.monotonic()
        self._last_imu = self._last_baro = self._last_mag = self._last_diff = None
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
        self._flush_every = max(1, round(0.5 / self.dt))
        self._fresh = 0  # fields_updated bits of samples that arrived since the last send
        self._last_status = 0.0
        self.wall0 = time.perf_counter()
        self._sim_events_logged = 0
        self._texts_seen = 0

    # -- helpers ---------------------------------------------------------------------------
    def t(self) -> float:
        return self.k * self.dt_us / 1e6

    def time_usec(self) -> int:
        return self.time_base_us + self.k * self.dt_us

    def _event(self, kind: str, **detail) -> None:
        if self.log is not None:
            self.log.event(self.t(), kind, tick=self.k, **detail)

    def say(self, text: str) -> None:
        print(f"rocket-hil run: {text}", file=self.out, flush=True)
        self._event("message", text=text)

    # -- the loop ----------------------------------------------------------------------------
    def run(self) -> dict:
        """Run to landing, the duration, or Ctrl-C/SIGTERM; always writes the summary."""
        # the clocks start now, not when the session was built (before a wait for the peer)
        self.wall0 = time.perf_counter()
        if self.k == 0:
            self.time_base_us = time_base_us(self._floor_path, self.dt_us)
        self.log.event(0.0, "time_base", time_base_us=self.time_base_us, dt_us=self.dt_us)
        old = signal.getsignal(signal.SIGTERM)
        try:
            signal.signal(signal.SIGTERM, self._on_sigterm)
        except ValueError:
            old = None  # not the main thread: no handler
        ended = "completed"
        try:
            self._loop()
        except (KeyboardInterrupt, Stop) as exc:
            ended = "interrupted" if isinstance(exc, KeyboardInterrupt) else "terminated"
            self._event("end", reason=ended)
        except Exception as exc:
            ended = f"error: {type(exc).__name__}: {exc}"
            self._event("end", reason=ended)
            raise
        finally:
            if old is not None:
                signal.signal(signal.SIGTERM, old)
            summary = self.summary(ended)
            if summary["realtime_held"] is False:
                self._realtime_not_held(summary["realtime"])
            if self.servos is not None:
                self.servos.close()
            self.fc.close()
            self._write_floor(self.time_usec() + self.dt_us)
            self.log.close(summary)
        return summary

    def _on_sigterm(self, signum, frame) -> None:
        raise Stop("SIGTERM")

    def _loop(self) -> None:
        opt = self.opt
        self._event("start", clock=opt.clock)
        realtime = opt.clock == "realtime"
        old_slack = None
        if realtime:
            old_slack = set_timer_slack(1000)
            self._fine_slack = old_slack is not None
            self.quiet_gc.start()
            self.pacer.start()
        landed_at = None
        try:
            while True:
                t = self.t()
                if opt.duration_s is not None and t >= opt.duration_s:
                    self._event("end", reason="duration")
                    break
                if landed_at is not None and t - landed_at >= opt.after_landing_s:
                    self._event("end", reason="landed")
                    break
                if realtime:
                    self.pacer.wait(self.k, self._slack)
                self._tick()
                if self.sim.phase == LANDED and landed_at is None:
                    landed_at = t
                self.k += 1
        finally:
            if realtime:
                self.quiet_gc.stop()
                if old_slack is not None:
                    set_timer_slack(old_slack)

    def _slack(self, deadline: float) -> None:
        """Real time, in the slack before a deadline: one periodic chore, else a small gc."""
        if not self._chore(time.monotonic(), 0.0):
            self.quiet_gc.collect_if_due()

    def _chore(self, now: float, grace: float) -> bool:
        """Run the first periodic chore due ``grace`` s ago or more; True if one ran."""
        if now - self._flushed_at >= FLUSH_S + grace:
            self._flushed_at = now
            self.log.flush()
            flush = getattr(self.fc, "flush", None)
            if flush is not None:
                flush()
            return True
        if now - self._floor_written >= FLOOR_S + grace:
            self._floor_tick()
            return True
        if self.opt.status and time.perf_counter() - self._last_status >= 1.0 + grace:
            self._status()
            return True
        return False

    def _tick(self) -> None:
        opt = self.opt
        t = self.t()
        now = time.monotonic()
        # 1. read the flight controller (non-blocking; lockstep waits after sending)
        self._take(self.fc.poll(0.0), now)
        self._fc_commands(t)
        self._peer_watch(now)
        # 2. channels -> fin and TVC commands
        commands = self.map.fins(self.controls)
        tvc = self.map.tvc(self.controls)
        for name in self.events.channels(t, self.controls):
            self._fc_event(name, "channel")
        if self.t_fc_armed is None and self._fc_is_armed():
            self.t_fc_armed = t
            self._event("fc_armed", source="actuator controls" if self.fc_armed else "heartbeat")
        # launch trigger
        if not self.launched and self._launch_due(t):
            self.launched = True
            self.t_launch = t
            self._event("launch", trigger=self.launch_kind)
        # 3-4. actuators and the 6DOF
        measured = None
        if self.servos is not None:
            measured = self.servos.exchange(t, commands)
        if self.launched:
            self.sim.step(self.dt, commands, measured, tvc)
            self._sim_events()
        else:
            self.sim.commands = commands
            if measured is not None:
                self.sim.deflections = measured
        # 5-6. sensors out
        frame = self.sensors.poll(t)
        if frame.imu is not None:
            self._last_imu = frame.imu
        if frame.baro is not None:
            self._last_baro = frame.baro
        if frame.mag is not None:
            self._last_mag = frame.mag
        if frame.diff is not None:
            self._last_diff = frame.diff
        self._fresh |= self.sensors.mask(frame)
        if self.k % self.sensor_every == self.sensor_phase and self._last_imu is not None:
            mask = self._fresh
            self._fresh = 0
            self.fc.send_sensors(
                self.time_usec(),
                self._last_imu,
                self._last_baro,
                self._last_mag,
                self._last_diff,
                mask,
            )
            self.messages["hil_sensor"] += 1
            self._sensor_sent_wall = time.perf_counter()
            if self.messages["hil_sensor"] % self.rocket.hil.options.system_time_every == 1:
                self.fc.send_system_time(int(time.time() * 1e6), int(t * 1000))
            if self.rocket.hil.options.ground_truth:
                self._send_truth()
            if opt.clock in ("lockstep", "fast"):
                self._lockstep_wait()
        if frame.gps is not None:
            self.fc.send_gps(self.time_usec(), frame.gps)
            self.messages["hil_gps"] += 1
        self.fc.heartbeat_tick(time.monotonic())
        # 7. log
        self._log_row(commands, measured is not None)
        if self.k % 10 == 0 and self.launched and self.sim.last is not None:
            self.stats.update(self.sim.last)
        elif self.launched and self.sim.last is not None:
            self.stats.update(self.sim.last, margin=False)
        if opt.clock == "realtime":
            # the chores run in the slack before the next deadline (``_slack``); here
            # only when a loaded machine has left no slack for half a second
            if not self._chore(time.monotonic(), 0.5):
                self.quiet_gc.collect_if_due(backlog=10)
            return
        self.log.tick()
        if self.k % self._flush_every == 0:
            # also by sim time: a lockstep run outpaces the wall clock, and a run killed
            # at sim time T must leave logs readable to within a second of T
            self.log.flush()
            flush = getattr(self.fc, "flush", None)
            if flush is not None:
                flush()
        self._floor_tick()
        if opt.status:
            self._status()

    def _take(self, msgs, now: float) -> None:
        if not msgs:
            return
        m = msgs[-1]
        self.controls = m.controls
        self.fc_armed = m.armed
        self.last_controls_wall = now
        self.messages["hil_actuator_controls"] += len(msgs)
        if self._sensor_sent_wall is not None:
            self.rtt.append(time.perf_counter() - self._sensor_sent_wall)
            self._sensor_sent_wall = None
        if not self.answered:
            self.answered = True
            self._event("peer_answering", lockstep=bool(m.lockstep))
        if self.opt.clock == "lockstep" and not m.lockstep and not self._lockstep_warned:
            self._lockstep_warned = True
            self.say(
                "the flight controller does not set the lockstep flag in "
                "HIL_ACTUATOR_CONTROLS: it is not running lockstep (PX4 SITL does; "
                "hardware does not)"
            )

    def _lockstep_wait(self) -> None:
        """After HIL_SENSOR: wait for the answer (the peer owns the clock)."""
        conn = getattr(self.fc, "conn", None)
        if conn is not None and conn.url.is_stream and not conn.connected:
            self._wait_for_stream(conn)
        epoch = (conn.reconnects, conn.disconnects) if conn is not None else None
        if epoch != self._epoch:
            self._epoch = epoch
            self.answered = False  # after a reconnect, free-wheel until it answers again
        if not self.answered:
            self._take(self.fc.poll(0.0), time.monotonic())
            return
        if self.opt.clock == "fast" and not getattr(self.fc, "fc_lockstep_seen", False):
            self._take(self.fc.poll(0.0), time.monotonic())
            return
        timeout = self.rocket.hil.options.lockstep_timeout_s
        waited = 0.0
        while True:
            msgs = self.fc.poll(min(timeout, 0.5))
            if msgs:
                self._take(msgs, time.monotonic())
                if waited >= timeout:
                    self.say(f"the flight controller answers again after {waited:.1f} s")
                return
            waited += min(timeout, 0.5)
            if conn is not None and (conn.reconnects, conn.disconnects) != self._epoch:
                self._epoch = (conn.reconnects, conn.disconnects)
                self.answered = False
                self._event("peer_reconnected")
                return
            if waited >= timeout and abs(waited - timeout) < 0.5:
                self.say(
                    f"no HIL_ACTUATOR_CONTROLS for {timeout:g} s: in lockstep the "
                    "flight controller owns the clock, waiting for it (Ctrl-C to end)"
                )
            self.fc.heartbeat_tick(time.monotonic())

    def _wait_for_stream(self, conn) -> None:
        """Lockstep with the stream down: the clock stops until the peer is back."""
        timeout = self.rocket.hil.options.lockstep_timeout_s
        t0 = time.monotonic()
        said = False
        self._event("peer_lost")
        while not conn.connected:
            self._take(self.fc.poll(0.05), time.monotonic())
            self.fc.heartbeat_tick(time.monotonic())
            waited = time.monotonic() - t0
            if not said and waited >= timeout:
                said = True
                self.say(
                    f"the flight controller link has been down for {timeout:g} s: in "
                    "lockstep the flight controller owns the clock, waiting for it to "
                    "reconnect (Ctrl-C to end)"
                )
        waited = time.monotonic() - t0
        self._event("peer_back", waited_s=waited)
        if said:
            self.say(f"the flight controller is back after {waited:.1f} s; continuing")

    def _peer_watch(self, now: float) -> None:
        """Real time: hold the last command, then neutral, when the FC goes quiet."""
        if self.opt.clock != "realtime" or self.last_controls_wall is None:
            return
        quiet = now - self.last_controls_wall
        hold = self.rocket.hil.options.peer_hold_s
        if quiet > hold and not self._peer_lost:
            self._peer_lost = True
            self.controls = (0.0,) * 16
            self._event("peer_lost", held_s=hold)
            self.say(f"no actuator commands for {hold:g} s: fins to neutral")
        elif quiet <= hold and self._peer_lost:
            self._peer_lost = False
            self._event("peer_back")

    def _fc_commands(self, t: float) -> None:
        cmds = getattr(self.fc, "commands", None)
        while cmds:
            c = cmds.popleft()
            self._event("fc_command", command=c.command, params=list(c.params))
            for name in self.events.command(t, c.command, c.params):
                self._fc_event(name, f"command {c.command}")
        texts = getattr(self.fc, "statustexts", None)
        if texts is not None and len(texts) > self._texts_seen:
            for st in texts[self._texts_seen :]:
                self._event("statustext", severity=st.severity, text=st.text)
                if self.opt.status:
                    print(f"rocket-hil run: FC says: {st.text}", file=self.out, flush=True)
            self._texts_seen = len(texts)

    def _fc_event(self, name: str, how: str) -> None:
        self._event("fc_event", what=name, how=how)
        if name == "ignition":
            if not self.launched:
                self.launched = True
                self.t_launch = self.t()
                self._event("launch", trigger="fc ignition")
            return
        if self.launched:
            self.sim.fire_chute(name, f"flight computer ({how})")

    def _launch_due(self, t: float) -> bool:
        if self.launch_kind == "now":
            return True
        if self.launch_kind == "time":
            return t >= self.launch_t
        return self._fc_is_armed()

    def _fc_is_armed(self) -> bool:
        """Armed by HIL_ACTUATOR_CONTROLS' mode flag or by the flight computer's HEARTBEAT
        (PX4 SITL sends few HEARTBEATs on its simulator link; the controls carry it)."""
        return self.fc_armed or bool(getattr(self.fc, "peer_armed", False))

    def _sim_events(self) -> None:
        evs = self.sim.events
        while self._sim_events_logged < len(evs):
            e = evs[self._sim_events_logged]
            self._event(e.name, t_flight_s=e.t, detail=e.detail)
            self._sim_events_logged += 1

    def _send_truth(self) -> None:
        sim = self.sim
        s = sim.s
        lat, lon, alt = self.sensors.gps.frame.to_geodetic(s[0], s[1], s[2])
        f = self.sensors.specific_force  # evaluated by this tick's sensor poll
        air = sim.model.diag.airspeed
        self.fc.send_state(
            self.time_usec(),
            (s[6], s[7], s[8], s[9]),
            (s[10], s[11], s[12]),
            lat,
            lon,
            alt,
            sim.velocity_ned(),
            air,
            air,
            f,
        )

    def _log_row(self, commands, measured: bool) -> None:
        sim = self.sim
        last = sim.last
        if last is None or not self.launched:
            d = sim.model.diag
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
        self.log.row(
            (
                float(self.k),
                self.t(),
                sim.t,
                phase,
                *sim.s,
                *commands,
                *sim.deflections,
                *sim.tvc,
                *extra,
                float(self.launched),
                float(measured),
                time.monotonic(),
            )
        )

    def _status(self) -> None:
        now = time.perf_counter()
        if now - self._last_status < 1.0:
            return
        self._last_status = now
        sim = self.sim
        wall = now - self.wall0
        rtf = self.t() / wall if wall > 0 else 0.0
        d = sim.model.diag
        defl = " ".join(f"{math.degrees(x):+.1f}" for x in sim.deflections[:8])
        phase = sim.phase if self.launched else "pad"
        line = (
            f"t {self.t():7.2f} s  x{rtf:5.2f}  {phase:7s} alt {sim.altitude():8.1f} m  "
            f"V {d.airspeed:6.1f} m/s  M {d.mach:4.2f}  a {math.degrees(d.alpha):+5.1f} deg  "
            f"fins [{defl}]  FC in {self.messages['hil_actuator_controls']} "
            f"out {self.messages['hil_sensor']}  overruns {self.pacer.overruns}"
        )
        if self.servos is not None:
            line += "  " + self.servos.status_line(self.t())
        print(line, file=self.out, flush=True)

    # -- the time base --------------------------------------------------------------------
    def _floor_tick(self) -> None:
        """Keep the time-base floor ahead of what is sent, even if the run is killed."""
        now = time.monotonic()
        if now - self._floor_written < FLOOR_S:
            return
        # ahead by twice the sim time run since the last write, plus a second: a run
        # killed before the next write has still sent less than that
        ahead = 2 * (self.k - self._floor_k) * self.dt_us + 1_000_000
        self._floor_written = now
        self._floor_k = self.k
        self._write_floor(self.time_usec() + ahead)

    def _write_floor(self, value: int) -> None:
        try:
            tmp = self._floor_path.with_suffix(".tmp")
            tmp.write_text(f"{value}\n")
            os.replace(tmp, self._floor_path)
        except OSError:
            pass  # a read-only log folder only loses the guarantee across runs

    # -- the summary -------------------------------------------------------------------------
    def summary(self, ended: str) -> dict:
        wall = time.perf_counter() - self.wall0
        flight = self.stats.result()
        rtt = sorted(self.rtt)

        def pct(p):
            return rtt[min(len(rtt) - 1, int(p / 100 * len(rtt)))] * 1e3 if rtt else None

        s = self.sim.s
        roll, pitch, yaw = to_euler(s[6], s[7], s[8], s[9])
        link = self.fc.stats() if hasattr(self.fc, "stats") else {}
        rt = self._realtime_stats() if self.opt.clock == "realtime" else None
        out = {
            **flight,
            "ended": ended,
            "flew": self.launched,
            "run_dir": str(self.log.dir) if self.log else None,
            "clock": self.opt.clock,
            "ticks": self.k,
            "sim_time_s": self.t(),
            "t_launch_s": self.t_launch,
            "fc_armed": self.t_fc_armed is not None,
            "t_fc_armed_s": self.t_fc_armed,
            "wall_time_s": wall,
            "real_time_factor": self.t() / wall if wall > 0 else None,
            "realtime": rt,
            "realtime_held": None if rt is None else rt["held"],
            "messages": dict(self.messages),
            "rates_hz": {k: v / self.t() for k, v in self.messages.items()} if self.t() else {},
            "round_trip_ms": {"p50": pct(50), "p99": pct(99), "n": len(rtt)},
            "link": link,
            "actuator_map": {"nan": self.map.stats.nan, "clamped": self.map.stats.clamped},
            "fc_events": dict(self.events.fired),
            "fc_drogue_minus_apogee_s": self._drogue_vs_apogee(),
            "final_attitude_deg": [math.degrees(roll), math.degrees(pitch), math.degrees(yaw)],
        }
        if self.servos is not None:
            out["can"] = self.servos.summary()
        return out

    def _realtime_not_held(self, rt: dict) -> None:
        self._event(
            "realtime_not_held",
            overrun_pct=rt["overrun_pct"],
            p99_lateness_us=rt["lateness_us"]["p99"],
            thresholds=rt["thresholds"],
        )
        print(f"rocket-hil run: {not_held_warning(rt)}", file=self.out, flush=True)

    def _realtime_stats(self) -> dict:
        return {
            **self.pacer.stats(),
            "gc_collections": self.quiet_gc.collections,
            "fine_timer_slack": self._fine_slack,
        }

    def _drogue_vs_apogee(self) -> float | None:
        rec = self.sim.record
        fired = self.events.fired.get("drogue")
        if fired is None or rec.t_apogee is None or self.t_launch is None:
            return None
        return (fired - self.t_launch) - rec.t_apogee

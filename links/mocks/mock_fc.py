"""A loopback flight controller: a real MAVLink peer speaking PX4's side of HIL.

It connects like PX4 SITL does (TCP client to the simulator on 4560 by default, any
pymavlink URL works), sends HEARTBEAT first (``announce_lockstep``: one lockstep
HIL_ACTUATOR_CONTROLS before it), answers every HIL_SENSOR (id 0) with one
HIL_ACTUATOR_CONTROLS carrying the sensor's time_usec (lockstep, flags bit 0) or
streams them at its own rate, and flies a small autopilot on what HIL_SENSOR tells it:
an attitude estimate, roll/pitch/yaw-rate damping through a per-fin mixer, baro apogee
detection driving a drogue channel and a main channel, and (``staging``) a staged
rocket's separation and air start (``links.mocks.fc_staging``). It never reads ground
truth.
"""

from __future__ import annotations

import math
import random
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from links.errors import UserError
from links.mavlink import encode
from links.mavlink.connection import Connection
from links.mavlink.counters import LinkCounters
from links.mavlink.hot import pack_hil_actuator_controls, split_hot
from links.mavlink.wire import (
    FIELDS_ACCEL,
    FIELDS_BARO,
    FIELDS_GYRO,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_TYPE_ROCKET,
    mavlink,
    new_codec,
)
from links.mocks.fc_apogee import ApogeeDetector, MainDeployDetector
from links.mocks.fc_estimator import AttitudeEstimator
from links.mocks.fc_mixer import FinChannel, FinMixer, cruciform, rate_damping
from links.mocks.fc_staging import StagingConfig, StagingLogic
from links.mocks.fc_telemetry import NavEstimate, TelemetryConfig, TelemetryStreamer

N_CONTROLS = 16


@dataclass(frozen=True)
class MomentChannels:
    """Channels taking the roll, pitch and yaw commands themselves (the simulator's
    x/plus/tri mixes); -1 for none."""

    roll: int = 0
    pitch: int = 1
    yaw: int = 2


@dataclass
class MockFcConfig:
    """What the mock autopilot does. Gains are per rad/s of body rate.

    The defaults suit a typical rocket: light roll damping, and no pitch/yaw-rate damping
    (on canards it fights the gravity turn). ``fins``/``placement`` is the first mixed fin
    set; ``extra_surfaces`` more (fins, placement) sets; ``moment_channels`` sends the
    roll/pitch/yaw commands unmixed as well.
    """

    fins: list[FinChannel] = field(default_factory=cruciform)
    placement: str = "tail"
    kp: float = 0.05
    kq: float = 0.0
    kr: float = 0.0
    lockstep: bool = True
    rate_hz: float = 200.0
    arm_after_s: float | None = None
    drogue_channel: int | None = None
    main_channel: int | None = None
    main_alt_m: float | None = None
    min_climb_m: float = 20.0
    apogee_hysteresis_m: float = 5.0
    source_system: int = 1
    source_component: int = 1
    heartbeat_hz: float = 1.0
    extra_surfaces: tuple[tuple[tuple[FinChannel, ...], str], ...] = ()
    moment_channels: MomentChannels | None = None
    corrupt_every: int = 0  # a noisy wire: one bit flipped in every Nth frame sent (0: none)
    stray_every: int = 0  # a stray 0xFD byte before every Nth frame sent (0: none)
    wire_seed: int = 1  # where the flipped bits land
    # its navigation estimate sent as telemetry (ATTITUDE_QUATERNION, LOCAL_POSITION_NED,
    # ALTITUDE, GLOBAL_POSITION_INT, ESTIMATOR_STATUS); rate_hz 0: none (see fc_telemetry)
    telemetry: TelemetryConfig = field(default_factory=TelemetryConfig)
    # its ground-station port, as PX4 SITL's UDP 18570 (udpin:127.0.0.1:18570): the
    # telemetry and STATUSTEXTs go there (and a HEARTBEAT), to whoever sent to it,
    # instead of the simulator link; None: everything on the simulator link
    gcs_url: str | None = None
    # with ``gcs_url``: no HEARTBEAT (on either link) until a ground station has reached
    # that port (udpin: sent to it). A simulator that waits for this FC's HEARTBEAT before
    # its first HIL_SENSOR (run --wait-peer) then flies with the telemetry already
    # streaming: its recording holds every message from the first sample, however long
    # the ground station took to show up
    hold_for_gcs: bool = False
    # lockstep: one HIL_ACTUATOR_CONTROLS (outputs zero, the lockstep flag, time_usec 0)
    # before its first HEARTBEAT. The simulator free-wheels until a flight computer has
    # answered once, so without it the tick the first real answer lands on depends on
    # how soon this FC gets the CPU; with it, a simulator that waits for the peer (run
    # --wait-peer) has its answer before the first HIL_SENSOR and waits for every answer
    # from that one on: the run does not depend on wall time. Off by default: the
    # time_usec 0 is not an FC clock reading (tlog replay and the scorecard's clock
    # pairing would take it as one)
    announce_lockstep: bool = False
    # a staged rocket: burnout from the accelerometer, separation, the tilt check and
    # the air start on these channels (None: it stages nothing)
    staging: StagingConfig | None = None


@dataclass(frozen=True)
class FcEvent:
    """Something the mock decided: ``sim_t`` from HIL_SENSOR time (s since first sample)."""

    sim_t: float
    text: str


class MockFlightController:
    """The loopback FC. Call ``run()`` (blocking; in a thread or a process) or ``step()``."""

    def __init__(
        self,
        url: str = "tcp:127.0.0.1:4560",
        config: MockFcConfig | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
        connect_timeout_s: float = 10.0,
        on_wait: Callable[[str], None] | None = None,
    ) -> None:
        self.cfg = config or MockFcConfig()
        self.url = url
        self._clock = clock
        self.counters = LinkCounters()
        self._mav = new_codec(self.cfg.source_system, self.cfg.source_component)
        self._parser = new_codec(self.cfg.source_system, self.cfg.source_component)
        self._on_wait = on_wait  # told what it waits for, and every 5 s that it still does
        self.conn = self._open(url, connect_timeout_s)
        self.mixer = FinMixer(self.cfg.fins, self.cfg.placement)
        self.mixers = [self.mixer] + [FinMixer(list(f), p) for f, p in self.cfg.extra_surfaces]
        self.estimator = AttitudeEstimator()
        self.nav = NavEstimate(self.cfg.telemetry)
        self.telemetry = TelemetryStreamer(self.cfg.telemetry)
        self.apogee = ApogeeDetector(self.cfg.min_climb_m, self.cfg.apogee_hysteresis_m)
        self.main = MainDeployDetector(self.cfg.main_alt_m) if self.cfg.main_alt_m else None
        self.staging = StagingLogic(self.cfg.staging) if self.cfg.staging is not None else None
        self.armed = False
        self.events: list[FcEvent] = []
        self.controls = [0.0] * N_CONTROLS
        self.sensors_received = 0
        self.actuators_sent = 0
        self.first_time_usec: int | None = None
        self.last_time_usec: int | None = None
        self.last_pressure_alt: float | None = None
        self.drogue_fired = False
        self.main_fired = False
        self._boot = clock()
        self._next_heartbeat = 0.0
        self._announced = False
        self._next_output = 0.0
        self._last_imu_usec: int | None = None
        self.time_backwards = 0  # HIL_SENSOR time_usec before the previous one
        self.repeats = 0  # HIL_SENSOR with the previous one's time_usec (a resend)
        self._inject: deque[bytes] = deque()
        self._frames_out = 0
        self._wire_rng = random.Random(self.cfg.wire_seed)
        self.corrupted = 0  # frames sent with a flipped bit (``corrupt_every``)
        self._last_rx: float | None = None  # when the last bytes arrived
        self._epoch = (self.conn.reconnects, self.conn.disconnects)
        self.gcs: Connection | None = None
        self.gcs_datagrams_in = 0
        if self.cfg.gcs_url:
            try:
                self.gcs = Connection(
                    self.cfg.gcs_url, clock=clock, role="mock FC ground-station port"
                )
            except BaseException:
                self.conn.close()
                raise

    def _open(self, url: str, timeout_s: float) -> Connection:
        t0 = self._clock()
        deadline, next_note = t0 + timeout_s, t0
        while True:
            try:
                conn = Connection(url, retry_interval_s=0.2, clock=self._clock)
                if self._on_wait is not None and next_note > t0:
                    self._on_wait(f"connected to the simulator at {url}")
                return conn
            except UserError:
                # like PX4: retry until the simulator is listening
                now = self._clock()
                if now >= deadline:
                    raise
                if self._on_wait is not None and now >= next_note:
                    self._on_wait(
                        f"waiting for a simulator to listen at {url} (nothing accepts the "
                        "connection yet: start `rocket-hil run ROCKET --fc tcpin:...` there); "
                        "retrying every 0.05 s, a note every 5 s"
                        if next_note == t0
                        else f"still waiting for a simulator at {url} ({now - t0:.0f} s)"
                    )
                    next_note = now + 5.0
                time.sleep(0.05)

    @property
    def boot_s(self) -> float:
        """Its clock's reading at boot: without lockstep its time_usec (as a board's
        hrt_absolute_time) is the µs since then."""
        return self._boot

    @property
    def sim_time_s(self) -> float:
        """Seconds of HIL_SENSOR time since the first sample received."""
        if self.first_time_usec is None or self.last_time_usec is None:
            return 0.0
        return (self.last_time_usec - self.first_time_usec) * 1e-6

    # -- out ---------------------------------------------------------------------------------

    def _send(self, msg: mavlink.MAVLink_message) -> None:
        self._send_frame(msg.pack(self._mav), msg.get_type())

    def _send_frame(self, buf: bytes, msg_type: str) -> None:
        """One frame packed with the current sequence number onto the simulator link,
        through the wire faults; counted."""
        buf = self._wire(buf)
        self._mav.seq = (self._mav.seq + 1) & 0xFF
        if self.conn.write(buf):
            self.counters.count_sent(msg_type, len(buf))

    def _send_gcs(self, msg: mavlink.MAVLink_message) -> bool:
        """Send on the ground-station port (False without one, or nobody there yet)."""
        if self.gcs is None:
            return False
        buf = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) & 0xFF
        return self.gcs.write(buf)

    def _send_telemetry(self, msg: mavlink.MAVLink_message) -> None:
        if self.gcs is not None:
            self._send_gcs(msg)
        else:
            self._send(msg)

    def _wire(self, buf: bytes) -> bytes:
        """The wire faults of ``corrupt_every`` / ``stray_every`` applied to one frame."""
        self._frames_out += 1
        n = self._frames_out
        cfg = self.cfg
        if cfg.corrupt_every and n % cfg.corrupt_every == 0:
            b = bytearray(buf)
            b[self._wire_rng.randrange(len(b))] ^= 1 << self._wire_rng.randrange(8)
            buf = bytes(b)
            self.corrupted += 1
        if cfg.stray_every and n % cfg.stray_every == 0:
            buf = b"\xfd" + buf
        return buf

    def _event(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.events.append(FcEvent(self.sim_time_s, text))
        self._send_telemetry(encode.statustext(text, severity))

    def _heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_HIL_ENABLED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        hb = encode.heartbeat(MAV_TYPE_ROCKET, mavlink.MAV_AUTOPILOT_PX4, base, 0, status)
        self._send(hb)
        self._send_gcs(hb)

    def _send_controls(self, time_usec: int, flags: int) -> None:
        mode = MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
        out = self.controls if self.armed else [0.0] * N_CONTROLS
        self.actuators_sent += 1
        mav = self._mav
        buf = pack_hil_actuator_controls(
            mav.seq, mav.srcSystem, mav.srcComponent, time_usec, out, mode, flags
        )
        self._send_frame(buf, "HIL_ACTUATOR_CONTROLS")

    # -- state changes -------------------------------------------------------------------

    def arm(self, why: str = "") -> None:
        """Arm (and say so in a STATUSTEXT)."""
        if not self.armed:
            self.armed = True
            self._event("armed" + (f" ({why})" if why else ""))

    def disarm(self, why: str = "") -> None:
        """Disarm (and say so in a STATUSTEXT)."""
        if self.armed:
            self.armed = False
            self._event("disarmed" + (f" ({why})" if why else ""))

    # -- in ----------------------------------------------------------------------------------

    def _on_sensor(self, m: mavlink.MAVLink_message) -> None:
        if m.id != 0:
            return
        self.sensors_received += 1
        t_us = m.time_usec
        if t_us == self.last_time_usec:
            # a resent HIL_SENSOR (its answer was lost): like PX4, the clock does not
            # advance; the same outputs are answered again
            self.repeats += 1
            if self.cfg.lockstep:
                self._send_controls(t_us, 1)
            return
        if self.last_time_usec is not None and t_us < self.last_time_usec:
            # PX4 in lockstep cannot run its clock backwards either
            self.time_backwards += 1
            if self.time_backwards == 1:
                self._event("HIL_SENSOR time_usec went backwards", mavlink.MAV_SEVERITY_ERROR)
        if self.first_time_usec is None:
            self.first_time_usec = t_us
        self.last_time_usec = t_us
        fu = m.fields_updated
        imu_ok = (fu & (FIELDS_ACCEL | FIELDS_GYRO)) == (FIELDS_ACCEL | FIELDS_GYRO)
        if imu_ok:
            dt = 0.0 if self._last_imu_usec is None else (t_us - self._last_imu_usec) * 1e-6
            self._last_imu_usec = t_us
            if 0.0 <= dt < 0.5:
                self.estimator.update(dt, m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro)
                self.nav.on_imu(dt, self.estimator, m.xacc, m.yacc, m.zacc)
            if self.staging is not None and math.isfinite(m.xacc):
                tilt = math.degrees(self.estimator.body_x_up_angle())
                for text, severity in self.staging.update(
                    self.sim_time_s, m.xacc, tilt, self.armed
                ):
                    self._event(text, getattr(mavlink, f"MAV_SEVERITY_{severity}"))
        cfg = self.cfg
        if cfg.arm_after_s is not None and not self.armed and not self.apogee.detected:
            if self.sim_time_s >= cfg.arm_after_s:
                self.arm(f"after {cfg.arm_after_s:g} s")
        if (fu & FIELDS_BARO) == FIELDS_BARO:
            alt = m.pressure_alt
            self.last_pressure_alt = alt
            t = self.sim_time_s
            if math.isfinite(alt):
                self.nav.on_baro(t, alt)
            if self.apogee.update(t, alt):
                self._event("apogee detected", mavlink.MAV_SEVERITY_NOTICE)
                if cfg.drogue_channel is not None and self.armed:
                    self.drogue_fired = True
            if self.main is not None and self.apogee.ground_alt is not None:
                if self.main.update(t, alt - self.apogee.ground_alt, self.apogee.detected):
                    self._event("main altitude reached", mavlink.MAV_SEVERITY_NOTICE)
                    if cfg.main_channel is not None and self.armed:
                        self.main_fired = True
        if imu_ok:
            self._control(m.xgyro, m.ygyro, m.zgyro)
        if cfg.lockstep:
            self._send_controls(t_us, 1)
        # after the answer: telemetry never delays the lockstep step. Its stamps are the
        # clock its answers carry: the sensor's in lockstep, else its own (as PX4's are)
        t_fc = t_us if cfg.lockstep else int((self._clock() - self._boot) * 1e6)
        for tm in self.telemetry.due(t_fc, self.estimator, self.nav):
            self._send_telemetry(tm)

    def _control(self, p: float, q: float, r: float) -> None:
        cfg = self.cfg
        u_roll, u_pitch, u_yaw = rate_damping(p, q, r, cfg.kp, cfg.kq, cfg.kr)
        for mixer in self.mixers:
            mixer.mix(u_roll, u_pitch, u_yaw, self.controls)
        mc = cfg.moment_channels
        if mc is not None:
            for ch, u in ((mc.roll, u_roll), (mc.pitch, u_pitch), (mc.yaw, u_yaw)):
                if ch >= 0:
                    self.controls[ch] = 1.0 if u > 1.0 else (-1.0 if u < -1.0 else u)
        if self.staging is not None:
            self.staging.drive(self.controls)
        if self.drogue_fired:
            self.controls[cfg.drogue_channel] = 1.0
        if self.main_fired:
            self.controls[cfg.main_channel] = 1.0

    def _on_command(self, m: mavlink.MAVLink_message) -> None:
        result = mavlink.MAV_RESULT_UNSUPPORTED
        if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if m.param1 >= 0.5:
                self.arm("command")
            else:
                self.disarm("command")
            result = mavlink.MAV_RESULT_ACCEPTED
        self._send(mavlink.MAVLink_command_ack_message(m.command, result, 0, 0, 0, 0))

    def _handle(self, m: mavlink.MAVLink_message) -> None:
        mid = m.get_msgId()
        if mid == mavlink.MAVLINK_MSG_ID_BAD_DATA:
            self.counters.count_malformed(m.reason)
            return
        if mid == mavlink.MAVLINK_MSG_ID_UNKNOWN:
            self.counters.count_unknown(-1)
            return
        self.counters.count_received(m.get_type())
        if mid == mavlink.MAVLINK_MSG_ID_HIL_SENSOR:
            self._on_sensor(m)
        elif mid == mavlink.MAVLINK_MSG_ID_COMMAND_LONG:
            self._on_command(m)
        elif mid == mavlink.MAVLINK_MSG_ID_HIL_GPS and self.cfg.telemetry.rate_hz > 0:
            self.nav.on_gps(m)
        else:
            self.counters.count_ignored(m.get_type())

    def inject(self, raw: bytes) -> None:
        """Queue raw bytes (garbage, corrupted frames) to go out on the next ``step``."""
        self._inject.append(bytes(raw))

    def step(self, timeout_s: float = 0.01) -> None:
        """One pass: heartbeat when due, read and answer, stream outputs if not lockstep."""
        while self._inject:
            self.conn.write(self._inject.popleft())
        if self.gcs is not None:
            for _ in range(64):  # a ground station's frames: read (its address), not obeyed
                data = self.gcs.read()
                if not data:
                    break
                self.gcs_datagrams_in += 1
        now = self._clock()
        if now >= self._next_heartbeat and not self._holding():
            if not self._announced and self.cfg.announce_lockstep and self.cfg.lockstep:
                self._announced = True
                self._send_controls(0, 1)  # before the HEARTBEAT: see announce_lockstep
            self._next_heartbeat = now + 1.0 / self.cfg.heartbeat_hz
            self._heartbeat()
        wait = timeout_s
        if not self.cfg.lockstep:
            wait = max(0.0, min(timeout_s, self._next_output - now))
        if self.conn.wait(wait):
            for _ in range(64):
                data = self.conn.read()
                if not data:
                    break
                self.counters.bytes_received += len(data)
                self._last_rx = self._clock()
                if self._parser.buf_len() == 0:
                    # the exchange's HIL_SENSOR, unpacked by hand (see links.mavlink.hot);
                    # anything else, or anything after a partial frame, goes to pymavlink
                    hot = split_hot(data)
                    if hot is not None:
                        self._handle(hot[0])
                        data = data[hot[1] :]
                msgs = self._parser.parse_buffer(data) if data else None
                if msgs:
                    for m in msgs:
                        self._handle(m)
                if not self.conn.readable():
                    break  # a poll: cheaper than the read that would find nothing
        else:
            self.conn.service()
        if not self.cfg.lockstep:
            now = self._clock()
            if now >= self._next_output:
                self._next_output = now + 1.0 / self.cfg.rate_hz
                self._send_controls(int((now - self._boot) * 1e6), 0)

    def _holding(self) -> bool:
        """``hold_for_gcs`` and no ground station has reached the port yet."""
        return self.cfg.hold_for_gcs and self.gcs is not None and not self.gcs.connected

    def session_over(self, quiet_s: float | None = None) -> str | None:
        """Why the simulator's session has ended, or None while it lasts.

        A session begins with the first HIL_SENSOR and ends when the link drops or is
        taken over by another peer (a stream closed, a reconnect), or when nothing has
        arrived for ``quiet_s`` seconds (UDP has no close; None or 0: never by quiet).
        A peer that leaves before sending any HIL_SENSOR has not begun one.
        """
        epoch = (self.conn.reconnects, self.conn.disconnects)
        if self.sensors_received == 0:
            self._epoch = epoch
            return None
        if epoch != self._epoch:
            return "the simulator disconnected"
        if quiet_s and self._last_rx is not None and self._clock() - self._last_rx >= quiet_s:
            return f"nothing from the simulator for {quiet_s:g} s"
        return None

    def run(
        self,
        stop: threading.Event | None = None,
        max_duration_s: float | None = None,
        *,
        end_with_session: bool = False,
        quiet_s: float | None = None,
    ) -> str | None:
        """Serve until ``stop`` is set, ``max_duration_s`` (wall clock) has passed, or
        (``end_with_session``) the simulator's session is over; returns why it is over
        (``session_over``), None otherwise."""
        t_end = None if max_duration_s is None else self._clock() + max_duration_s
        while not (stop is not None and stop.is_set()):
            if t_end is not None and self._clock() >= t_end:
                break
            self.step(0.02)
            if end_with_session:
                why = self.session_over(quiet_s)
                if why is not None:
                    return why
        return None

    def status_line(self) -> str:
        """One line for a console: link, arming, session time (its sensor clock), sensors
        in, outputs out, the barometric altitude above sea level, the baro apogee peak."""
        alt = self.last_pressure_alt
        apo = self.apogee.apogee_time
        return (
            f"mock-fc {self.url}: {'up' if self.conn.connected else 'waiting'}"
            f" {'ARMED' if self.armed else 'disarmed'} session_t={self.sim_time_s:.2f}s"
            f" sensors={self.sensors_received} outputs={self.actuators_sent}"
            f" baro_alt_msl={'-' if alt is None else f'{alt:.1f}'}m"
            f" malformed={self.counters.malformed}"
            f" apogee_peak={'-' if apo is None else f'{apo:.2f}s'}"
        )

    def close(self) -> None:
        """Close the link (and the ground-station port)."""
        self.conn.close()
        if self.gcs is not None:
            self.gcs.close()

"""The flight-controller link: HIL sensors out, actuator commands and FC events in.

``FlightControllerLink`` is the one interface the session loop uses. ``MavlinkLink`` is
its implementation over any pymavlink URL (tcpin/tcp/udpin/udpout/serial); a test or
loopback peer is just another MAVLink endpoint on a real 127.0.0.1 socket or a pty.
"""

from __future__ import annotations

import abc
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import dynamics.samples as samples
from dynamics.samples import (
    ActuatorControls,
    BaroSample,
    DiffPressureSample,
    GpsSample,
    ImuSample,
    MagSample,
)
from links.mavlink import encode
from links.mavlink.answer_rule import EARLY, AnswerRule
from links.mavlink.connection import Connection
from links.mavlink.counters import LinkCounters
from links.mavlink.fc_estimate import WATCHED, EstimateWatch
from links.mavlink.frame_budget import FrameBudget
from links.mavlink.framer import Framer
from links.mavlink.gcs_forward import NOT_FORWARDED_FROM_FC, GcsForwarder
from links.mavlink.hot import pack_hil_sensor
from links.mavlink.telemetry_tap import TelemetryTap
from links.mavlink.tlog import TlogWriter
from links.mavlink.wire import (
    HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
    MAV_AUTOPILOT_INVALID,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_TYPE_ROCKET,
    mavlink,
    new_codec,
)

DEFAULT_SOURCE_SYSTEM = 1
# not an autopilot id: a ground station forwarded to the FC can tell us apart from it
DEFAULT_SOURCE_COMPONENT = 220
GCS_POLL_S = 0.005  # longest a blocking poll goes without reading the ground station
FRAMES_PER_POLL = 128  # frames one poll decodes at most (a burst); the rest counted, not decoded
FRAMES_PER_S = 5000.0  # and on average over time (a token bucket): a flood's cost is bounded
# each HIL_SENSOR sent adds this many frames to the bucket: a flight computer answering a
# fast lockstep run (its answer, a STATUSTEXT, a HEARTBEAT per exchange) is never taken
# for a flood, whatever the pace, while unsolicited frames stay bounded by the time rate
FRAMES_PER_SENSOR = 4
BYTES_PER_POLL = 1 << 18  # read at most this much per poll (the newest answer is in there)
RESEND_S = 0.2  # lockstep: resend the unanswered HIL_SENSOR after this long
# udpin: a new address takes the peer over only once the current one has been quiet this
# long (a restarted FC), never while it talks (a ground station sending to the wrong port)
UDP_TAKEOVER_QUIET_S = 0.3
# memory bounds under a flood: the recent STATUSTEXTs kept for a look, and the texts and
# commands waiting for the loop to take them (past these the oldest are dropped, counted)
STATUSTEXTS_KEPT = 256
PENDING_MAX = 4096
_SKIM_KEPT = 4  # under a flood, the last few frames of each salvaged id (the newest may be bad)
# lockstep: this many stale answers in a row, none taken, and the rule is said once
STALE_WARN_AFTER = 10
# under a flood the newest of these is still decoded: the answer, the peer, its commands
_SALVAGED = frozenset(
    (
        mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS,
        mavlink.MAVLINK_MSG_ID_HEARTBEAT,
        mavlink.MAVLINK_MSG_ID_COMMAND_LONG,
    )
)


class _Skim:
    """``Framer.skim``'s keeper: the last few frames of each salvaged id, in arrival order."""

    def __init__(self) -> None:
        self.kept: dict[int, deque[tuple[int, bytes]]] = {}
        self.order = 0

    def __call__(self, msgid: int, raw: bytes) -> None:
        self.order += 1
        self.kept.setdefault(msgid, deque(maxlen=_SKIM_KEPT)).append((self.order, raw))


@dataclass(frozen=True, slots=True)
class StatusText:
    """A STATUSTEXT from the peer, with our clock's receive time."""

    t: float
    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class CommandLong:
    """A COMMAND_LONG from the peer (e.g. MAV_CMD_DO_PARACHUTE), with receive time."""

    t: float
    command: int
    params: tuple[float, float, float, float, float, float, float]
    source_system: int
    source_component: int


@dataclass(frozen=True, slots=True)
class LinkEvent:
    """Something the link did or saw, for the run's event log.

    ``kind`` is the event name (``lockstep_resend``, ``peer_lost``, ``peer_back``,
    ``peer_reconnected``, ``link``; ``message`` is a line for the person at the console).
    """

    kind: str
    text: str
    detail: dict


_yield_cpu = getattr(os, "sched_yield", lambda: None)


@dataclass(frozen=True, slots=True)
class LockstepPolicy:
    """How long a lockstep exchange waits: resend the same HIL_SENSOR after ``resend_s``
    without an answer (again every ``resend_s``); say so after ``notice_s``.

    For the first ``spin_s`` the wait polls the socket without sleeping, yielding the core
    to any other runnable task: a thread asleep in ``select`` wakes tens of µs after its
    answer has arrived (on a virtual machine often more), and in lockstep that latency is
    on the critical path of every exchange. Only where this process runs no other Python
    thread: one that spins holds the interpreter lock another thread may need (a flight
    computer stand-in in a thread of the same process answers later, not sooner).
    """

    resend_s: float = RESEND_S
    notice_s: float = 3.0
    spin_s: float = 0.0


class FlightControllerLink(abc.ABC):
    """What the session loop needs from a flight controller, whatever carries it.

    The primitives (``send_*``, ``poll``) do the I/O; the policies (``await_answer``,
    ``peer_quiet``) decide how long to wait, what to resend and what to report, through
    the handler given to ``set_event_handler``.
    """

    peer_armed: bool = False  # the armed bit of the peer's last HEARTBEAT
    clock_mode: str = "realtime"  # the session's clock: realtime | lockstep | fast
    # the FC's newest altitude estimate from its telemetry (None: this link reads none)
    estimate: EstimateWatch | None = None
    _event_handler: Callable[[LinkEvent], None] | None = None

    def clock_now(self) -> float:
        """The clock the link stamps what it receives with (``estimate.received_at``)."""
        return time.monotonic()

    @abc.abstractmethod
    def send_sensors(
        self,
        time_usec: int,
        imu: ImuSample | None,
        baro: BaroSample | None,
        mag: MagSample | None,
        diff: DiffPressureSample | None,
        fields_updated: int,
    ) -> None:
        """Send one HIL_SENSOR; ``fields_updated`` from ``encode.fields_updated``."""

    @abc.abstractmethod
    def send_gps(self, time_usec: int, gps: GpsSample) -> None:
        """Send one HIL_GPS."""

    @abc.abstractmethod
    def send_state(self, time_usec: int, truth: samples.GroundTruth) -> None:
        """Send ground truth as HIL_STATE_QUATERNION (see ``encode.hil_state_quaternion``)."""

    @abc.abstractmethod
    def send_system_time(self, time_unix_usec: int, time_boot_ms: int) -> None:
        """Send SYSTEM_TIME."""

    @abc.abstractmethod
    def send_command_long(
        self,
        command: int,
        params: tuple[float, ...] = (),
        target_system: int = 1,
        target_component: int = 1,
    ) -> None:
        """Send a COMMAND_LONG to the flight controller (up to 7 params, rest 0)."""

    @abc.abstractmethod
    def heartbeat_tick(self, monotonic_now: float) -> None:
        """Send our HEARTBEAT when due: fast until the peer's is seen, then 1 Hz."""

    @abc.abstractmethod
    def poll(self, timeout_s: float = 0.0) -> list[ActuatorControls]:
        """Read what has arrived, waiting up to ``timeout_s`` for an actuator message."""

    @abc.abstractmethod
    def await_answer(self, policy: LockstepPolicy, fast: bool = False) -> list[ActuatorControls]:
        """Lockstep, after a HIL_SENSOR: wait for its answer (the peer owns the clock).

        Until the peer has answered once (and after it reconnects) nothing is waited for.
        A lost answer costs a bounded wait: the same HIL_SENSOR goes again after
        ``policy.resend_s``. A stream that is down is waited for. ``fast``: wait only once
        the peer has answered in lockstep. Returns what arrived, like ``poll``.
        """

    @abc.abstractmethod
    def peer_quiet(self, now: float, hold_s: float) -> bool:
        """Real time: True while no actuator command came for more than ``hold_s``
        (after the first one); ``now`` is ``time.monotonic()``."""

    @abc.abstractmethod
    def take_commands(self) -> list[CommandLong]:
        """The COMMAND_LONGs received since the last call."""

    @abc.abstractmethod
    def take_statustexts(self) -> list[StatusText]:
        """The STATUSTEXTs received since the last call."""

    @abc.abstractmethod
    def wait_for_peer(self, timeout_s: float) -> bool:
        """Send heartbeats and read until the peer's HEARTBEAT arrives; False on timeout."""

    def set_clock_mode(self, clock: str) -> None:
        """The session's clock (``realtime``, ``lockstep`` or ``fast``): which answers
        count. In lockstep (and fast, once the peer answers in lockstep) only the answer
        whose time_usec is the HIL_SENSOR's just sent; in real time the newest."""
        self.clock_mode = clock

    def set_event_handler(self, handler: Callable[[LinkEvent], None] | None) -> None:
        """Where the link reports what it did (resends, a peer lost or taken over)."""
        self._event_handler = handler

    def flush(self) -> None:  # noqa: B027 - optional: a link without logs has nothing to push
        """Push buffered logs to their files now."""

    @abc.abstractmethod
    def stats(self) -> dict:
        """Link statistics for the run summary."""

    @abc.abstractmethod
    def close(self) -> None:
        """Close the port and the logs."""


class MavlinkLink(FlightControllerLink):
    """``FlightControllerLink`` over a pymavlink URL, logging every frame to a .tlog.

    ``clock`` (seconds, monotonic) stamps the tlog, the receive times and the heartbeat
    schedule; pass the run's one clock. Peer state: ``peer_seen``, ``peer_armed``,
    ``last_peer_heartbeat``; FC events: ``statustexts``, ``commands`` (a deque the loop
    pops), ``last_fc_time_usec`` (HIL_ACTUATOR_CONTROLS.time_usec, the FC's clock).

    ``gcs_url`` bridges a ground station to the FC through this link (see
    ``links.mavlink.gcs_forward``); ``poll`` services it, so it works with any clock.
    ``telemetry_url`` connects to the FC's ground-station port (PX4 SITL's UDP 18570)
    and records its telemetry in the same tlog (see ``links.mavlink.telemetry_tap``);
    its STATUSTEXTs join this link's. ``estimate`` holds the FC's newest altitude
    estimate from either.

    Inbound bytes go through a resynchronising framer (``links.mavlink.framer``); one
    ``poll`` decodes at most ``frames_per_poll`` frames and ``frames_per_s`` on average,
    the rest of a flood is counted (``flood_dropped_frames``) with only the newest
    HIL_ACTUATOR_CONTROLS, HEARTBEAT and COMMAND_LONG decoded. On ``udpin`` a verified
    frame from a new address takes the peer over (a restarted flight computer on a new
    port), counted in ``reconnects`` like a TCP reconnect.
    """

    def __init__(
        self,
        url: str,
        *,
        clock: Callable[[], float] = time.monotonic,
        tlog_path: str | None = None,
        source_system: int = DEFAULT_SOURCE_SYSTEM,
        source_component: int = DEFAULT_SOURCE_COMPONENT,
        heartbeat_fast_hz: float = 10.0,
        heartbeat_hz: float = 1.0,
        peer_timeout_s: float = 3.0,
        retry_interval_s: float = 0.5,
        on_statustext: Callable[[StatusText], None] | None = None,
        on_event: Callable[[str], None] | None = None,
        gcs_url: str | None = None,
        telemetry_url: str | None = None,
        frames_per_poll: int = FRAMES_PER_POLL,
        frames_per_s: float = FRAMES_PER_S,
    ) -> None:
        self._clock = clock
        self.counters = LinkCounters()
        self._mav = new_codec(source_system, source_component)
        self._parser = new_codec(source_system, source_component)
        self._framer = Framer(self._parser, self.counters.count_malformed, self._unknown)
        self.on_event = on_event
        self._budget = FrameBudget(frames_per_poll, frames_per_s)
        self.conn = Connection(
            url, retry_interval_s=retry_interval_s, clock=clock, on_event=self._link_text
        )
        self.tlog = TlogWriter(tlog_path, clock) if tlog_path else None
        self.gcs: GcsForwarder | None = None
        self.telemetry: TelemetryTap | None = None
        try:
            self.gcs = (
                GcsForwarder(gcs_url, clock=clock, on_refused=self._gcs_refused)
                if gcs_url
                else None
            )
            if telemetry_url:
                self.telemetry = TelemetryTap(telemetry_url, clock=clock, tlog=self.tlog)
        except BaseException:
            self.conn.close()
            if self.gcs is not None:
                self.gcs.close()
            if self.tlog is not None:
                self.tlog.close()
            raise
        self.estimate = EstimateWatch()
        self._fast_period = 1.0 / heartbeat_fast_hz
        self._slow_period = 1.0 / heartbeat_hz
        self.peer_timeout_s = peer_timeout_s
        self._next_heartbeat = -1e300
        self._stream_epoch = self.conn.reconnects + self.conn.disconnects
        self.on_statustext = on_statustext
        self.peer_seen = False
        self.peer_armed = False
        self.peer_system = 0
        self.peer_component = 0
        self.last_peer_heartbeat: float | None = None
        self.last_fc_time_usec: int | None = None
        self.fc_lockstep_seen = False
        self.statustexts: deque[StatusText] = deque(maxlen=STATUSTEXTS_KEPT)  # the newest
        self.statustexts_received = 0
        self._texts_pending: deque[StatusText] = deque()
        self.commands: deque[CommandLong] = deque()
        self.pending_dropped = 0  # texts and commands dropped before the loop took them
        # lockstep state: the last HIL_SENSOR as sent, and whether this peer answers
        self._sensor_buf: bytes | None = None
        self._sensor_usec: int | None = None
        self.answers = AnswerRule()  # which HIL_ACTUATOR_CONTROLS count, by time_usec
        self._answering = False
        self._answer_epoch = self._epoch()
        self._never_matches = False  # a lockstep peer whose answers never match: no wait
        self._stale_warned = False
        self.lockstep_resends = 0
        self.sensors_sent = 0  # HIL_SENSORs sent (resends not counted)
        # HIL_SENSORs sent before the first HIL_ACTUATOR_CONTROLS of any kind came: the
        # flight computer's boot, which the simulator free-wheels through
        self.sensors_before_first_answer: int | None = None
        self.lockstep_spun = 0  # answers taken while spinning (LockstepPolicy.spin_s)
        self._last_controls_at: float | None = None
        self._quiet = False
        self._peer_frame_at = -1e300  # udpin: when the peer's last verified frame came
        self.foreign_frames = 0  # udpin: verified frames from another address, not taken over

    # -- out ---------------------------------------------------------------------------------

    def _send(self, msg: mavlink.MAVLink_message) -> bytes:
        return self._send_frame(msg.pack(self._mav), msg.get_type())

    def _send_frame(self, buf: bytes, msg_type: str) -> bytes:
        """Send one frame packed with the current sequence number; count and log it."""
        self._mav.seq = (self._mav.seq + 1) & 0xFF
        if self.conn.write(buf):
            self.counters.count_sent(msg_type, len(buf))
            if self.tlog is not None:
                self.tlog.write(buf)
        return buf

    def send_sensors(self, time_usec, imu, baro, mag, diff, fields_updated) -> None:
        """Send HIL_SENSOR (hand-packed; non-finite or out-of-range values clamped and counted)."""
        # the hot path: packed by hand, the same bytes as pymavlink's (see links.mavlink.hot)
        mav = self._mav
        time_usec = int(time_usec)
        self.sensors_sent += 1
        buf = pack_hil_sensor(
            mav.seq,
            mav.srcSystem,
            mav.srcComponent,
            time_usec,
            encode.hil_sensor_values(self.counters.clamps, imu, baro, mag, diff),
            int(fields_updated) & 0xFFFFFFFF,
        )
        self._sensor_buf = self._send_frame(buf, "HIL_SENSOR")
        self._sensor_usec = time_usec
        self.answers.sent(time_usec)
        self._budget.credit(FRAMES_PER_SENSOR)

    def send_gps(self, time_usec: int, gps: GpsSample) -> None:
        """Send HIL_GPS."""
        self._send(encode.hil_gps(self.counters.clamps, time_usec, gps))

    def send_state(self, time_usec: int, truth: samples.GroundTruth) -> None:
        """Send HIL_STATE_QUATERNION, the ground truth."""
        self._send(encode.hil_state_quaternion(self.counters.clamps, time_usec, truth))

    def send_system_time(self, time_unix_usec: int, time_boot_ms: int) -> None:
        """Send SYSTEM_TIME."""
        self._send(encode.system_time(self.counters.clamps, time_unix_usec, time_boot_ms))

    def send_command_long(
        self,
        command: int,
        params: tuple[float, ...] = (),
        target_system: int = 1,
        target_component: int = 1,
    ) -> None:
        """Send COMMAND_LONG to the flight computer."""
        p = [float(x) for x in params[:7]] + [0.0] * (7 - min(len(params), 7))
        self._send(
            mavlink.MAVLink_command_long_message(target_system, target_component, command, 0, *p)
        )

    def heartbeat_tick(self, monotonic_now: float) -> None:
        """Send our HEARTBEAT when one is due (and the telemetry port's)."""
        epoch = self.conn.reconnects + self.conn.disconnects
        if epoch != self._stream_epoch:
            # a new stream: the peer must show itself again before we slow down
            self._stream_epoch = epoch
            self.peer_seen = False
            self._next_heartbeat = -1e300
        if self.telemetry is not None:
            self.telemetry.heartbeat_tick(monotonic_now)
        if self.peer_seen and not self.peer_alive(monotonic_now):
            self.peer_seen = False
        if monotonic_now < self._next_heartbeat:
            if self.tlog is not None:
                self.tlog.tick()
            return
        period = self._slow_period if self.peer_seen else self._fast_period
        self._next_heartbeat = monotonic_now + period
        self._send(encode.heartbeat(MAV_TYPE_ROCKET, MAV_AUTOPILOT_INVALID))
        if self.tlog is not None:
            self.tlog.tick()

    def clock_now(self) -> float:
        """The run's clock (s), which stamps the tlog and the receive times."""
        return self._clock()

    def peer_alive(self, monotonic_now: float) -> bool:
        """The peer's HEARTBEAT was seen within ``peer_timeout_s``."""
        t = self.last_peer_heartbeat
        return t is not None and monotonic_now - t <= self.peer_timeout_s

    def wait_for_peer(self, timeout_s: float) -> bool:
        """Send heartbeats and read until the peer's HEARTBEAT arrives; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while not self.peer_seen:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self.heartbeat_tick(self._clock())
            self.poll(min(0.02, left))
        return True

    # -- events ------------------------------------------------------------------------------

    def _emit(self, kind: str, text: str, **detail) -> None:
        if self.on_event is not None:
            self.on_event(text)
        if self._event_handler is not None:
            self._event_handler(LinkEvent(kind, text, detail))

    def _link_text(self, text: str) -> None:
        self._emit("link", text)

    def _epoch(self) -> int:
        """Changes whenever the peer may be a new one (a reconnect, a new UDP address)."""
        return self.conn.reconnects + self.conn.disconnects

    # -- lockstep ----------------------------------------------------------------------------

    def await_answer(self, policy: LockstepPolicy, fast: bool = False) -> list[ActuatorControls]:
        """Lockstep: wait for the answer to the HIL_SENSOR just sent, resending it by ``policy``."""
        got: list[ActuatorControls] = []
        if self.conn.url.is_stream and not self.conn.connected:
            got += self._wait_for_stream(policy)
        epoch = self._epoch()
        if epoch != self._answer_epoch:
            self._new_peer(epoch)  # free-wheel until it answers
        if not self._answering or (fast and not self.fc_lockstep_seen) or got:
            return got + self.poll(0.0)
        t0 = time.monotonic()
        stale0 = sum(self.answers.stale.values())
        if policy.spin_s > 0.0 and threading.active_count() == 1:
            msgs = self._spin_for_answer(t0 + policy.spin_s)
            if msgs:
                self.lockstep_spun += 1
                return msgs
        next_resend = t0 + policy.resend_s
        said = False
        while True:
            now = time.monotonic()
            msgs = self.poll(max(0.0, min(next_resend - now, 0.05)))
            if msgs:
                if said:
                    waited = time.monotonic() - t0
                    self._emit(
                        "message", f"the flight controller answers again after {waited:.1f} s"
                    )
                return msgs
            if not self._answering:
                return []  # its answers never match: free-wheel (said once, see _stale)
            now = time.monotonic()
            if self._epoch() != self._answer_epoch:
                self._new_peer(self._epoch())
                self._emit("peer_reconnected", f"link {self.conn.url.text}: a new peer")
                return []
            if now >= next_resend:
                self._resend_sensor(now - t0)
                next_resend = now + policy.resend_s
            if not said and now - t0 >= policy.notice_s:
                said = True
                stale = sum(self.answers.stale.values()) - stale0
                what = (
                    f"no HIL_ACTUATOR_CONTROLS answering HIL_SENSOR time_usec "
                    f"{self._sensor_usec} ({stale} others came, with another time_usec: "
                    "dropped)"
                    if stale
                    else "no HIL_ACTUATOR_CONTROLS"
                )
                self._emit(
                    "message",
                    f"{what} for {policy.notice_s:g} s: in lockstep the flight controller "
                    "owns the clock, waiting for it (Ctrl-C to end)",
                )
            self.heartbeat_tick(self._clock())

    def _new_peer(self, epoch: int) -> None:
        """A reconnect or a new address: free-wheel until this peer answers."""
        self._answer_epoch = epoch
        self._answering = False
        self._never_matches = False

    def _stale(self, kind: str, t_us: int, lockstep_flag: bool) -> None:
        """Lockstep: an answer that does not answer the HIL_SENSOR just sent, dropped."""
        if kind == EARLY:
            # before the first HIL_SENSOR (the loopback FC's announcement): a peer in
            # lockstep, whose answers are waited for from the first HIL_SENSOR on
            if lockstep_flag and not self._answering and not self._never_matches:
                self._answering = True
                self._answer_epoch = self._epoch()
            return
        sensor = self._sensor_usec
        if (
            self.answers.progress
            and lockstep_flag
            and not self._answering
            and not self._never_matches
        ):
            # the answer to an earlier HIL_SENSOR of the free-wheel (a flight computer
            # slower than the simulator at the start): it answers; wait for the next one
            self._answering = True
            self._answer_epoch = self._epoch()
        self._emit(
            "lockstep_stale_answer",
            f"HIL_ACTUATOR_CONTROLS time_usec {t_us} ({kind}) does not answer HIL_SENSOR "
            f"time_usec {sensor}: dropped",
            stale=kind,
            time_usec=t_us,
            sensor_time_usec=sensor,
        )
        answers = self.answers
        if answers.streak >= STALE_WARN_AFTER and not self._never_matches:
            self._never_matches = True
            self._answering = False  # no waiting on answers that never count
            if not self._stale_warned:
                self._stale_warned = True
                self._emit(
                    "message",
                    f"the flight controller's HIL_ACTUATOR_CONTROLS do not answer the "
                    f"HIL_SENSOR just sent: {answers.streak} in a row carried another "
                    f"time_usec (the last {t_us}, {kind}, for HIL_SENSOR {sensor}). In "
                    "lockstep an answer counts only when its time_usec equals that of the "
                    "HIL_SENSOR just sent (PX4 SITL's do); the others are dropped and "
                    "counted (link.lockstep_stale_answers), and the simulator runs on "
                    "without waiting until one matches",
                )

    def _spin_for_answer(self, until: float) -> list[ActuatorControls]:
        """Poll without sleeping until monotonic time ``until``; the controls if they came."""
        conn = self.conn
        while True:
            if conn.readable():
                msgs = self.poll(0.0)
                if msgs:
                    return msgs
            if time.monotonic() >= until:
                return []
            _yield_cpu()  # another runnable task on this core goes first

    def _resend_sensor(self, waited_s: float) -> None:
        """The same HIL_SENSOR bytes again: PX4 takes a repeated time_usec without
        advancing its clock, and answers it."""
        buf, usec = self._sensor_buf, self._sensor_usec
        if buf is None or usec is None:
            return
        self.lockstep_resends += 1
        if self.conn.write(buf):
            self.counters.bytes_sent += len(buf)
            if self.tlog is not None:
                self.tlog.write(buf)
        self._emit(
            "lockstep_resend",
            f"no answer to HIL_SENSOR time_usec {usec} after {waited_s:.2f} s: sent it again",
            time_usec=usec,
            waited_s=round(waited_s, 4),
            resends=self.lockstep_resends,
        )

    def _wait_for_stream(self, policy: LockstepPolicy) -> list[ActuatorControls]:
        """Lockstep with the stream down: the clock stops until the peer is back."""
        t0 = time.monotonic()
        said = False
        got: list[ActuatorControls] = []
        self._emit("peer_lost", f"link {self.conn.url.text}: down, waiting for the peer")
        while not self.conn.connected:
            got += self.poll(0.05)
            self.heartbeat_tick(self._clock())
            waited = time.monotonic() - t0
            if not said and waited >= policy.notice_s:
                said = True
                self._emit(
                    "message",
                    f"the flight controller link has been down for {policy.notice_s:g} s: in "
                    "lockstep the flight controller owns the clock, waiting for it to "
                    "reconnect (Ctrl-C to end)",
                )
        waited = time.monotonic() - t0
        self._emit("peer_back", f"link {self.conn.url.text}: back", waited_s=waited)
        if said:
            self._emit("message", f"the flight controller is back after {waited:.1f} s; continuing")
        return got

    def peer_quiet(self, now: float, hold_s: float) -> bool:
        """Whether the flight computer has sent no actuator controls for ``hold_s``."""
        t = self._last_controls_at
        if t is None:
            return False
        quiet = now - t > hold_s
        if quiet and not self._quiet:
            self._quiet = True
            self._emit("peer_lost", f"no actuator commands for {hold_s:g} s", held_s=hold_s)
            self._emit("message", f"no actuator commands for {hold_s:g} s: fins to neutral")
        elif not quiet and self._quiet:
            self._quiet = False
            self._emit("peer_back", "actuator commands again")
        return quiet

    def _pending(self, queue: deque, item) -> None:
        """Queue ``item`` for the loop; past PENDING_MAX the oldest is dropped and counted."""
        if len(queue) >= PENDING_MAX:
            queue.popleft()
            self.pending_dropped += 1
        queue.append(item)

    def take_commands(self) -> list[CommandLong]:
        """The COMMAND_LONGs received since the last call."""
        out = list(self.commands)
        self.commands.clear()
        return out

    def take_statustexts(self) -> list[StatusText]:
        """The STATUSTEXTs received since the last call."""
        out = list(self._texts_pending)
        self._texts_pending.clear()
        return out

    # -- in ----------------------------------------------------------------------------------

    def poll(self, timeout_s: float = 0.0) -> list[ActuatorControls]:
        """The actuator controls received, waiting up to ``timeout_s`` for the first."""
        out: list[ActuatorControls] = []
        # waits are real durations, whatever time base ``clock`` stamps with
        deadline = time.monotonic() + timeout_s
        gcs = self.gcs
        budget = start = self._budget.available()
        conn = self.conn
        ready = False  # the last wait saw bytes: no need to ask again
        while True:
            if gcs is not None:
                self._from_gcs(gcs)
            if self.telemetry is not None:
                self._from_telemetry(self.telemetry)
            # a read that would find nothing is skipped (a poll costs a third of that read)
            if ready or conn.readable():
                budget = self._drain(out, budget)
                if out:
                    break
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            if (gcs is not None or self.telemetry is not None) and remaining > GCS_POLL_S:
                remaining = GCS_POLL_S  # a blocking wait still lets the GCS through
            ready = conn.wait(remaining)
            if not ready:
                conn.service()
        self._budget.spend(start - budget)
        if out:
            self._last_controls_at = time.monotonic()
            self._never_matches = False  # (lockstep) one has matched: waited for again
            if not self._answering:
                self._answering = True
                self._answer_epoch = self._epoch()
        return out

    def _from_gcs(self, gcs: GcsForwarder) -> None:
        for buf in gcs.take():
            if self.conn.write(buf) and self.tlog is not None:
                self.tlog.write(buf)

    def _gcs_refused(self, mtype: str, sysid: int, compid: int) -> None:
        """The ground station sent a message only the simulator may send: refused."""
        if self.gcs is not None and self.gcs.refused == 1:
            self._emit(
                "message",
                f"the ground station (--gcs) sent {mtype}: refused, not forwarded to the "
                "flight controller nor logged (only the simulator sends HIL messages; each "
                "one is counted in link.gcs_refused)",
            )
        self._emit(
            "gcs_refused",
            f"{mtype} from the ground station (system {sysid}, component {compid}) refused",
            msg_type=mtype,
            source_system=sysid,
            source_component=compid,
        )

    def _from_telemetry(self, tap: TelemetryTap) -> None:
        for m in tap.take():
            mid = m.get_msgId()
            if mid in WATCHED:
                self.estimate.feed(m, self._clock())
            elif mid == mavlink.MAVLINK_MSG_ID_STATUSTEXT:
                self._statustext(m)

    def _statustext(self, m: mavlink.MAVLink_message) -> None:
        text = m.text if isinstance(m.text, str) else m.text.decode("utf-8", "replace")
        st = StatusText(self._clock(), m.severity, text)
        self.statustexts.append(st)
        self.statustexts_received += 1
        self._pending(self._texts_pending, st)
        if self.on_statustext is not None:
            self.on_statustext(st)

    def _drain(self, out: list[ActuatorControls], budget: int) -> int:
        """Read what is waiting (up to BYTES_PER_POLL), decode up to ``budget`` frames;
        returns the budget left. Past the budget, frames are only counted, except the
        newest of each ``_SALVAGED`` id, decoded once at the end."""
        conn = self.conn
        framer = self._framer
        datagram = conn.is_datagram
        skim: _Skim | None = None  # made only under a flood
        walked = 0
        nread = 0
        while nread < BYTES_PER_POLL:
            data = conn.read()
            if not data:
                break
            nread += len(data)
            self.counters.bytes_received += len(data)
            framer.feed(data)
            msgs = framer.take(budget) if budget > 0 else []
            budget -= len(msgs)
            if budget <= 0 and framer.pending:
                before = framer.discarded_bytes
                if skim is None:
                    skim = _Skim()
                walked += framer.skim(_SALVAGED, skim)
                self.counters.flood_dropped_bytes += framer.discarded_bytes - before
            if datagram:
                framer.reset()  # a frame never continues in the next datagram
                if msgs:
                    self._udp_source(conn.last_source)
            for m in msgs:
                self._handle(m, out)
            if not datagram and len(data) < 4096:
                break
        if skim is not None and skim.kept:
            newest = []
            for kept in skim.kept.values():
                found = framer.decode_newest([raw for _order, raw in kept])
                if found is not None:
                    newest.append((kept[found[0]][0], found[1]))
            for _i, m in sorted(newest, key=lambda im: im[0]):
                self._handle(m, out)
            walked -= len(newest)
        self.counters.flood_dropped_frames += walked
        return budget

    def _udp_source(self, src: tuple | None) -> None:
        """A verified frame came from ``src``: the peer's, or a new address that takes over
        once the peer has been quiet for UDP_TAKEOVER_QUIET_S."""
        conn = self.conn
        if src is None or conn.url.kind != "udpin":
            return
        now = time.monotonic()
        if src != conn.udp_peer:
            if conn.udp_peer is not None and now - self._peer_frame_at < UDP_TAKEOVER_QUIET_S:
                self.foreign_frames += 1
                return
            conn.adopt_peer(src)
        self._peer_frame_at = now

    def _unknown(self, msgid: int, raw: bytes | None) -> None:
        self.counters.count_unknown(msgid)
        if raw is not None and self.gcs is not None:
            # another dialect's message, maybe: the ground station may know it (a false
            # start is only bytes it drops); our scan goes on from the byte after the marker
            self.gcs.to_gcs(raw)

    def _handle(self, m: mavlink.MAVLink_message, out: list[ActuatorControls]) -> None:
        mid = m.get_msgId()  # a verified frame of a known message (the framer's job)
        mtype = m.get_type()
        self.counters.count_received(mtype)
        buf = m.get_msgbuf()
        if self.tlog is not None:
            self.tlog.write(buf)
        if self.gcs is not None:
            if mid in NOT_FORWARDED_FROM_FC:
                self.gcs.not_forwarded += 1
            else:
                self.gcs.to_gcs(buf)
        if mid == mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS:
            t_us = m.time_usec
            self.last_fc_time_usec = t_us
            if self.sensors_before_first_answer is None:  # it answers the last one sent
                self.sensors_before_first_answer = max(self.sensors_sent - 1, 0)
            lockstep_flag = bool(m.flags & HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
            if lockstep_flag:
                self.fc_lockstep_seen = True
            mode = self.clock_mode
            if mode == "lockstep" or (mode == "fast" and self.fc_lockstep_seen):
                kind = self.answers.lockstep(t_us)
                if kind is not None:
                    self._stale(kind, t_us, lockstep_flag)
                    return
            else:
                self.answers.realtime(t_us, time.monotonic())  # counted; the newest wins
            out.append(ActuatorControls(t_us, tuple(m.controls), m.mode, m.flags))
        elif mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            self.last_peer_heartbeat = self._clock()
            self.peer_seen = True
            self.peer_armed = bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
            self.peer_system = m.get_srcSystem()
            self.peer_component = m.get_srcComponent()
        elif mid == mavlink.MAVLINK_MSG_ID_STATUSTEXT:
            self._statustext(m)
        elif mid == mavlink.MAVLINK_MSG_ID_COMMAND_LONG:
            self._pending(
                self.commands,
                CommandLong(
                    self._clock(),
                    m.command,
                    (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7),
                    m.get_srcSystem(),
                    m.get_srcComponent(),
                ),
            )
        else:
            if mid in WATCHED:
                self.estimate.feed(m, self._clock())
            self.counters.count_ignored(mtype)

    # -- summary -------------------------------------------------------------------------

    def stats(self) -> dict:
        """The link's counters for the summary."""
        d = self.counters.as_dict()
        d.update(
            url=self.conn.url.text,
            reconnects=self.conn.reconnects,
            disconnects=self.conn.disconnects,
            tx_dropped=self.conn.tx_dropped,
            last_peer_heartbeat=self.last_peer_heartbeat,
            peer_armed=self.peer_armed,
            fc_lockstep_seen=self.fc_lockstep_seen,
            lockstep_resends=self.lockstep_resends,
            lockstep_answers_spun=self.lockstep_spun,
            udp_foreign_frames=self.foreign_frames,
            lockstep_duplicate_answers=self.answers.stale["duplicate"],
            gcs_refused=self.gcs.refused if self.gcs is not None else 0,
            lockstep_stale_answers=dict(self.answers.stale),
            lockstep_answers_taken=self.answers.taken,
            lockstep_early_answers=self.answers.early,
            sensors_before_first_answer=self.sensors_before_first_answer,
            realtime_suspect_answers=dict(self.answers.suspect),
            frames_decoded=self._framer.frames,
            bytes_discarded=self._framer.discarded_bytes,
            last_fc_time_usec=self.last_fc_time_usec,
            statustexts=self.statustexts_received,
            pending_dropped=self.pending_dropped,
            tlog_frames=self.tlog.frames if self.tlog is not None else 0,
        )
        if self.gcs is not None:
            d["gcs"] = self.gcs.stats()
        if self.telemetry is not None:
            d["fc_telemetry"] = self.telemetry.stats()
        d["fc_estimate"] = {"taken": self.estimate.taken, "refused": self.estimate.refused}
        return d

    def flush(self) -> None:
        """Push the tlog to the file now."""
        if self.tlog is not None:
            self.tlog.flush()

    def close(self) -> None:
        """Close the connection, the telemetry and ground-station ports and the tlog."""
        self.conn.close()
        if self.gcs is not None:
            self.gcs.close()
        if self.telemetry is not None:
            self.telemetry.close()
        if self.tlog is not None:
            self.tlog.close()

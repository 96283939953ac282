"""Fin servos on a DroneCAN bus: commands out, measured deflections and health back.

``sim-drives``: ``command`` sends ArrayCommand at ``command_rate_hz``; ``poll`` reads
Status/NodeStatus and returns each fin's measured deflection. ``fc-drives``: listen only;
the flight computer's ArrayCommand gives the commanded deflections, the servos' Status
the measured ones. Faults are handled per ``on_fault`` (see ``links.can.health``).
Every number read off the bus is checked first (``links.can.value_check``): a Status with
an impossible value is refused, counted (``rejected``) and faults its servo; it is never
flown, held or used by the health checks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import can

from links.can import codec
from links.can.bus import drain
from links.can.capture import BusCapture
from links.can.config import CanConfig
from links.can.echo import SentFrames
from links.can.health import (
    BUS_STATE,
    COMMANDER,
    ERROR_FRAMES,
    MAPPING,
    NODE_ID_COLLISION,
    POLICY,
    SECOND_COMMANDER,
    TX_ERROR,
    HealthEvent,
    ServoFaultAbort,
    ServoWatch,
)
from links.can.value_check import ServoLimits

MEASURED = "measured"
HOLD_LAST = "hold-last"
MODEL = "model"

_DEG = math.pi / 180.0
_NAN = math.nan
_SEND_TIMEOUT_S = 0.005
_MAX_RX_PER_POLL = 5000
_REPEAT_EVENT_S = 1.0  # error frames / tx errors / collisions: at most one event a second


@dataclass(frozen=True, slots=True)
class ServoReading:
    """One fin after ``poll``: the deflection to fly on (rad) and where it comes from.

    ``source`` is ``measured`` (the servo's Status), ``hold-last`` (a fault: the last
    measured value held) or ``model`` (a fault: ``deflection`` is the commanded value, to
    be passed through the simulator's own servo model). ``commanded`` is the last command
    (rad, fin side; NaN before any); ``age_s`` the feedback age (inf before any Status).
    """

    deflection: float
    source: str
    commanded: float
    age_s: float
    speed: float
    force: float
    faults: frozenset[str]


class CanServoLink:
    """DroneCAN fin servos on ``bus``; ``clock()`` is the run's monotonic time (s).

    Capture: pass a ``BusCapture`` to log every frame sent and received. The caller owns
    the bus; ``close()`` sends neutral and flushes but does not shut the bus down.
    """

    def __init__(
        self,
        config: CanConfig,
        bus: can.BusABC,
        clock: Callable[[], float],
        capture: BusCapture | None = None,
    ):
        if config.mode == "simulated":
            raise ValueError("can.mode 'simulated' uses no CAN link")
        self.config = config
        self.bus = bus
        self.clock = clock
        self.capture = capture
        self.servos = config.servos
        self.listen_only = config.mode == "fc-drives"
        self.events: list[HealthEvent] = []
        n = len(self.servos)
        self._n = n
        self._key = {(s.node_id, s.actuator_id): i for i, s in enumerate(self.servos)}
        self._act = {s.actuator_id: i for i, s in enumerate(self.servos)}
        self._node: dict[int, list[int]] = {}
        for i, s in enumerate(self.servos):
            self._node.setdefault(s.node_id, []).append(i)
        self._ctype = (
            codec.COMMAND_TYPE_UNITLESS
            if config.command_type == "unitless"
            else codec.COMMAND_TYPE_POSITION
        )
        self._full_scale = [s.max_deflection_deg * _DEG for s in self.servos]
        self._limits = [ServoLimits.of(s, config.feedback_margin_deg) for s in self.servos]
        self.rejected: dict[str, int] = {}  # refused values by ``message.field.reason``
        self._period = 1.0 / config.command_rate_hz
        self._ns_period = 1.0 / config.node_status_rate_hz
        self._ramp_rate = config.ramp_rate_deg_s * _DEG
        self._watch = [
            ServoWatch(
                s.name,
                config.feedback_timeout_s,
                config.node_offline_s,
                config.tracking_error_deg * _DEG,
                config.tracking_timeout_s,
                config.noise_deg * _DEG,
            )
            for s in self.servos
        ]
        self._target = [0.0] * n  # fin-side deflection asked for, rad
        self._out = [_NAN] * n  # servo-side angle last put on the wire, rad
        self._commanded = [_NAN] * n  # fin-side deflection last commanded, rad
        self._measured = [_NAN] * n  # fin-side, rad
        self._speed = [_NAN] * n
        self._force = [_NAN] * n
        self._held = [0.0] * n
        self._faulted = [False] * n
        self._enabled = False
        self._ramping = False
        self._t_last_send: float | None = None
        self._next_cmd_t = -math.inf
        self._next_ns_t = -math.inf
        self._t0: float | None = None
        self._tids = codec.TransferIds()
        self._decoder = codec.Decoder()
        self._pool = codec.FramePool()  # the ArrayCommand's frames, reused
        self._commanders: set[int] = set()
        self._commander: int | None = None
        self._mapping_seen: set[tuple[int, int]] = set()
        self._last_repeat: dict[str, float] = {}
        self._bus_state = can.BusState.ACTIVE
        self.error_frames = 0
        self.tx_errors = 0
        self.collisions = 0
        self.frames_sent = 0
        self._sent = SentFrames()
        self.frames_received = 0
        # real time with the servos elsewhere: a tick's frames are queued and put on the
        # bus after the tick (``send_deferred``), not inside it (see ``CanServos``)
        self.defer_sends = False
        self._deferred: list[tuple[float, list[can.Message]]] = []
        self._closed = False

    # ---- commands -------------------------------------------------------------------

    def command(self, t: float, deflections_by_servo: Sequence[float]) -> bool:
        """Ask for fin deflections (rad, one per ``config.servos``); True if a frame went out.

        Sent at most at ``command_rate_hz``. The first command after enabling ramps from the
        measured position at ``ramp_rate_deg_s``. In ``fc-drives`` nothing is sent.
        """
        if self.listen_only or self._closed:
            return False
        tgt = self._target
        for i in range(self._n):
            tgt[i] = deflections_by_servo[i]
        if not self._enabled:
            self._enable()
        self._maybe_node_status(t)
        if t + 1e-9 < self._next_cmd_t:
            return False
        nxt = self._next_cmd_t + self._period
        self._next_cmd_t = nxt if nxt > t else t + self._period
        out = self._out
        servos = self.servos
        if self._ramping:
            dt = self._period if self._t_last_send is None else t - self._t_last_send
            step = self._ramp_rate * dt
            done = True
            for i in range(self._n):
                goal = servos[i].servo_angle(tgt[i])
                o = out[i]
                if o != o:  # unknown start (no Status yet): no ramp for this one
                    out[i] = goal
                    continue
                d = goal - o
                if d > step:
                    out[i] = o + step
                    done = False
                elif d < -step:
                    out[i] = o - step
                    done = False
                else:
                    out[i] = goal
            self._ramping = not done
        else:
            for i in range(self._n):
                out[i] = servos[i].servo_angle(tgt[i])
        return self._send_array(t, out)

    def _enable(self) -> None:
        self._enabled = True
        ramp = False
        for i, s in enumerate(self.servos):
            m = self._measured[i]
            if m == m:
                self._out[i] = s.servo_angle(m)
                ramp = True
            else:
                self._out[i] = _NAN
        self._ramping = ramp
        self._t_last_send = None

    def neutral(self, t: float | None = None) -> bool:
        """Send every fin to zero deflection now (servo at trim); re-arms the enable ramp."""
        if self.listen_only:
            return False
        t = self.clock() if t is None else t
        for i, s in enumerate(self.servos):
            self._out[i] = s.servo_angle(0.0)
            self._target[i] = 0.0
        self._enabled = False
        self._ramping = False
        return self._send_array(t, self._out)

    def _wire_value(self, i: int, angle: float) -> float:
        if self._ctype == codec.COMMAND_TYPE_UNITLESS:
            u = angle / self._full_scale[i]
            return -1.0 if u < -1.0 else (1.0 if u > 1.0 else u)
        return angle

    def _send_array(self, t: float, angles: Sequence[float]) -> bool:
        servos = self.servos
        cmds = [
            codec.ActuatorCommand(s.actuator_id, self._ctype, self._wire_value(i, angles[i]))
            for i, s in enumerate(servos)
        ]
        for i, s in enumerate(servos):
            self._commanded[i] = s.deflection(angles[i])
        self._t_last_send = t
        ok = True
        for k in range(0, len(cmds), codec.MAX_COMMANDS_PER_MESSAGE):
            tid = self._tids.next(codec.ARRAY_COMMAND_DTID)
            msgs = codec.encode_array_command(
                cmds[k : k + codec.MAX_COMMANDS_PER_MESSAGE],
                self.config.node_id,
                tid,
                self.config.priority,
                pool=None if self.defer_sends else self._pool,  # queued frames stay
            )
            ok = self._send(t, msgs) and ok
        return ok

    def _send(self, t: float, msgs: list[can.Message]) -> bool:
        if self.defer_sends:
            self._deferred.append((t, msgs))
            return True
        return self._put(t, msgs)

    def send_deferred(self) -> int:
        """Put the queued frames on the bus, in the order they were made; how many
        transfers went (``defer_sends``)."""
        queued = self._deferred
        n = len(queued)
        for t, msgs in queued:
            self._put(t, msgs)
        del queued[:]
        return n

    def _put(self, t: float, msgs: list[can.Message]) -> bool:
        for m in msgs:
            m.timestamp = t
            try:
                self.bus.send(m, timeout=_SEND_TIMEOUT_S)
            except (can.CanError, OSError) as exc:
                self.tx_errors += 1
                self._repeat_event(t, TX_ERROR, f"{type(exc).__name__}: {exc}")
                return False  # the rest of this transfer is useless without this frame
            self.frames_sent += 1
            self._sent.remember(m)
            if self.capture is not None:
                self.capture.record(m, is_rx=False)
        return True

    def _maybe_node_status(self, t: float) -> None:
        if self.listen_only or t + 1e-9 < self._next_ns_t:
            return
        if self._t0 is None:
            self._t0 = t
        self._next_ns_t = t + self._ns_period
        health = codec.HEALTH_WARNING if any(self._faulted) else codec.HEALTH_OK
        msgs = codec.encode_node_status(
            int(t - self._t0),
            health,
            codec.MODE_OPERATIONAL,
            self.config.node_id,
            self._tids.next(codec.NODE_STATUS_DTID),
        )
        self._send(t, msgs)

    # ---- feedback -------------------------------------------------------------------

    def poll(self, t: float) -> tuple[ServoReading, ...]:
        """Read everything waiting on the bus and return one reading per servo.

        Raises ServoFaultAbort when a servo becomes faulted and ``on_fault`` is ``abort``.
        """
        self.receive(t)
        return self.readings(t)

    def receive(self, t: float) -> None:
        """Take everything waiting on the bus (the first half of ``poll``)."""
        for msg in drain(self.bus, _MAX_RX_PER_POLL):
            self._on_message(t, msg)

    def readings(self, t: float) -> tuple[ServoReading, ...]:
        """The bus state, our NodeStatus when due, and one reading per servo after the
        health checks (the second half of ``poll``; raises as ``poll`` does)."""
        self._check_bus_state(t)
        self._maybe_node_status(t)
        return self._readings(t)

    def _on_message(self, t: float, msg: can.Message) -> None:
        if self._sent.is_echo(msg):
            return  # our own frame handed back (captured already as sent)
        self.frames_received += 1
        if self.capture is not None:
            self.capture.record(msg, is_rx=True)
        if msg.is_error_frame:
            self.error_frames += 1
            self._repeat_event(t, ERROR_FRAMES, f"{self.error_frames} error frames so far")
            return
        if not msg.is_extended_id:
            return
        src = msg.arbitration_id & 0x7F
        if src == self.config.node_id:
            # not one of our own frames: someone else has our node ID
            self.collisions += 1
            self._repeat_event(
                t,
                NODE_ID_COLLISION,
                f"another node sends with our node ID {src} (frame ID 0x{msg.arbitration_id:08X})",
            )
        d = self._decoder.feed(msg)
        if d is None:
            return
        if isinstance(d, codec.ActuatorStatus):
            self._on_status(t, d)
        elif isinstance(d, codec.NodeStatusMsg):
            if d.mode not in codec.MODE_NAMES:
                self._count("node_status.mode.range")
            for i in self._node.get(d.source_node, ()):
                self._watch[i].on_node_status(t, d.health, d.mode, d.uptime_sec, self.events)
        elif isinstance(d, codec.ArrayCommandMsg) and d.source_node != self.config.node_id:
            self._on_array_command(t, d)

    def _on_status(self, t: float, d: codec.ActuatorStatus) -> None:
        i = self._key.get((d.source_node, d.actuator_id))
        if i is None:
            j = self._act.get(d.actuator_id)
            if j is not None and (d.source_node, d.actuator_id) not in self._mapping_seen:
                self._mapping_seen.add((d.source_node, d.actuator_id))
                self.events.append(
                    HealthEvent(
                        t,
                        self.servos[j].name,
                        MAPPING,
                        f"Status for actuator {d.actuator_id} from node {d.source_node},"
                        f" configured node {self.servos[j].node_id}",
                    )
                )
            return
        problems = self._limits[i].status_problems(d)
        if problems:
            for key in problems:
                self._count(key)
            self._watch[i].on_invalid(t, self._limits[i].describe(d, problems))
            return
        pos = d.position
        self._measured[i] = self.servos[i].deflection(pos)
        self._speed[i] = d.speed / (self.servos[i].sign * self.servos[i].scale)
        self._force[i] = d.force
        self._watch[i].on_status(t, pos)

    def _on_array_command(self, t: float, d: codec.ArrayCommandMsg) -> None:
        src = d.source_node
        if src not in self._commanders:
            self._commanders.add(src)
            acts = sorted(c.actuator_id for c in d.commands if c.actuator_id in self._act)
            if self.listen_only and self._commander is None:
                self._commander = src
                self.events.append(HealthEvent(t, None, COMMANDER, f"node {src} drives {acts}"))
            else:
                self.events.append(
                    HealthEvent(
                        t,
                        None,
                        SECOND_COMMANDER,
                        f"node {src} also sends ArrayCommand (our actuators among them: {acts})",
                    )
                )
        if not self.listen_only or src != self._commander:
            return
        for c in d.commands:
            i = self._act.get(c.actuator_id)
            if i is None:
                continue
            if c.command_type == codec.COMMAND_TYPE_POSITION:
                angle = c.value
            elif c.command_type == codec.COMMAND_TYPE_UNITLESS:
                angle = c.value * self._full_scale[i]
            else:
                continue
            angle, problem = self._limits[i].command_angle(angle)
            if problem is not None:
                self._count(problem)
            if angle is None:
                continue
            self._out[i] = angle
            self._commanded[i] = self.servos[i].deflection(angle)

    def _count(self, key: str) -> None:
        self.rejected[key] = self.rejected.get(key, 0) + 1

    def _check_bus_state(self, t: float) -> None:
        try:
            state = self.bus.state
        except (NotImplementedError, can.CanError, OSError):
            return
        if state != self._bus_state:
            self.events.append(
                HealthEvent(t, None, BUS_STATE, f"{self._bus_state.name} -> {state.name}")
            )
            self._bus_state = state
            off = state == can.BusState.ERROR  # python-can's name for bus-off
            for w in self._watch:
                w.bus_off = off

    def _repeat_event(self, t: float, kind: str, detail: str) -> None:
        last = self._last_repeat.get(kind)
        if last is None or t - last >= _REPEAT_EVENT_S - 1e-9:
            self._last_repeat[kind] = t
            self.events.append(HealthEvent(t, None, kind, detail))

    def _readings(self, t: float) -> tuple[ServoReading, ...]:
        policy = self.config.on_fault
        out = []
        for i in range(self._n):
            w = self._watch[i]
            cmd_servo = self._out[i]
            n_before = len(self.events)
            faulted = w.evaluate(t, cmd_servo, self.events)
            was = self._faulted[i]
            self._faulted[i] = faulted
            meas = self._measured[i]
            if not faulted:
                src = MEASURED
                value = meas if meas == meas else 0.0
                self._held[i] = value
            elif policy == "abort":
                ev = self.events[n_before] if len(self.events) > n_before else None
                raise ServoFaultAbort(ev or HealthEvent(t, w.name, POLICY, "abort"))
            elif policy == "model":
                src = MODEL
                c = self._commanded[i]
                value = c if c == c else 0.0
            else:
                src = HOLD_LAST
                value = self._held[i]
            if faulted and not was:
                self.events.append(
                    HealthEvent(
                        t, w.name, POLICY, f"{policy}: flying on {math.degrees(value):.2f} deg"
                    )
                )
            out.append(
                ServoReading(
                    value,
                    src,
                    self._commanded[i],
                    w.feedback_age(t),
                    self._speed[i],
                    self._force[i],
                    w.active,
                )
            )
        return tuple(out)

    # ---- status and shutdown --------------------------------------------------------

    @property
    def watches(self) -> tuple[ServoWatch, ...]:
        """The per-servo fault watches, in ``config.servos`` order."""
        return tuple(self._watch)

    @property
    def faulted(self) -> tuple[bool, ...]:
        """Per servo: faulted at the last poll."""
        return tuple(self._faulted)

    def status_line(self, t: float) -> str:
        """One line for a live display: each fin's measured deflection, feedback age, faults."""
        parts = []
        for i, s in enumerate(self.servos):
            w = self._watch[i]
            age = w.feedback_age(t)
            age_s = "--" if math.isinf(age) else f"{age * 1e3:.0f}ms"
            m = self._measured[i]
            m_s = "--" if m != m else f"{math.degrees(m):+.1f}"
            flt = ",".join(sorted(w.active)) or "ok"
            bad = f" refused {w.invalid_count}" if w.invalid_count else ""
            parts.append(f"{s.name} {m_s}deg {age_s} {flt}{bad}")
        return " | ".join(parts)

    def close(self) -> None:
        """Send neutral, then flush the bus and the capture (idempotent; never raises)."""
        if self._closed:
            return
        self.defer_sends = False
        try:
            self.send_deferred()
            self.neutral()
        except Exception:  # noqa: BLE001 - close runs on every exit path and must finish
            pass
        self._closed = True
        try:
            self.bus.flush_tx_buffer()
        except Exception:  # noqa: BLE001
            pass
        if self.capture is not None:
            self.capture.flush()

    def __enter__(self) -> CanServoLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

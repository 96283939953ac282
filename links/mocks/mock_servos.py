"""Loopback DroneCAN servo nodes: obey ArrayCommand with the servo model, answer Status.

Each servo is (node ID, actuator ID, ``ServoParams``); several servos may share a node.
``step(t)`` is driven by the clock of whoever runs the nodes (a test's sim clock, or
``run_realtime``). Failures are injected per actuator with ``inject``; see ``FAILURES``.
"""

from __future__ import annotations

import dataclasses
import math
import random
import threading
import time
from collections.abc import Sequence

import can

from dynamics.actuators import ServoModel, ServoParams
from links.can import codec
from links.can.bus import drain

STUCK = "stuck"  # holds its position (or ``position`` rad) whatever the command
SLOW = "slow"  # rate limit multiplied by ``factor``
NOISY = "noisy"  # Gaussian noise of ``sigma`` rad on the reported position
SILENT = "silent"  # moves, but sends no Status
INTERMITTENT = "intermittent"  # Status only in the first ``duty`` of every ``period`` s
WRONG_SIGN = "wrong-sign"  # turns the opposite way
OFFLINE = "offline"  # no Status, no NodeStatus, ignores commands
FAILURES = (STUCK, SLOW, NOISY, SILENT, INTERMITTENT, WRONG_SIGN, OFFLINE)
_MAX_RX_PER_STEP = 5000


class _Servo:
    __slots__ = (
        "node_id",
        "actuator_id",
        "params",
        "model",
        "command",
        "hinge_moment",
        "failure",
        "stuck_at",
        "sigma",
        "period",
        "duty",
        "next_status_t",
    )

    def __init__(self, node_id: int, actuator_id: int, params: ServoParams):
        self.node_id = node_id
        self.actuator_id = actuator_id
        self.params = params
        self.model = ServoModel(params)
        self.command: float | None = None  # rad; None until the first ArrayCommand
        self.hinge_moment = 0.0
        self.failure: str | None = None
        self.stuck_at = 0.0
        self.sigma = 0.0
        self.period = 0.5
        self.duty = 0.5
        self.next_status_t = -math.inf


class _Node:
    __slots__ = ("node_id", "health", "mode", "tids", "next_t")

    def __init__(self, node_id: int):
        self.node_id = node_id
        self.health = codec.HEALTH_OK
        self.mode = codec.MODE_OPERATIONAL
        self.tids = codec.TransferIds()
        self.next_t = -math.inf


class MockServoNodes:
    """DroneCAN servo nodes on ``bus`` for loopback benches and tests.

    ``unitless_full_scale_deg`` is the angle a UNITLESS command of 1.0 means.
    ``max_substep_s`` bounds the servo model step when ``step`` is called sparsely.
    ``stagger``: the servos' Status slots spread over the period (False: all at once).
    """

    def __init__(
        self,
        bus: can.BusABC,
        servos: Sequence[tuple[int, int, ServoParams]],
        status_rate_hz: float = 100.0,
        node_status_rate_hz: float = 1.0,
        unitless_full_scale_deg: float = 20.0,
        max_substep_s: float = 0.001,
        seed: int = 0,
        stagger: bool = True,
    ):
        self.bus = bus
        self._stagger = stagger
        self._servos = [_Servo(n, a, p) for n, a, p in servos]
        self._by_act = {s.actuator_id: s for s in self._servos}
        if len(self._by_act) != len(self._servos):
            raise ValueError("actuator IDs must be unique on one bus (ArrayCommand is a broadcast)")
        self._nodes = {s.node_id: _Node(s.node_id) for s in self._servos}
        self._status_period = 1.0 / status_rate_hz
        self._ns_period = 1.0 / node_status_rate_hz
        self._full_scale = math.radians(unitless_full_scale_deg)
        self._max_substep = max_substep_s
        self._rng = random.Random(seed)
        self._decoder = codec.Decoder()
        self._pool = codec.FramePool()  # a Status's frames, reused
        self._t: float | None = None
        self._t0: float | None = None
        self.commands_received = 0
        self.commanders: set[int] = set()

    # ---- control of the mock --------------------------------------------------------

    def _servo(self, actuator_id: int) -> _Servo:
        try:
            return self._by_act[actuator_id]
        except KeyError:
            raise KeyError(f"no mock servo with actuator ID {actuator_id}") from None

    def inject(
        self,
        actuator_id: int,
        kind: str,
        *,
        position: float | None = None,
        factor: float = 0.1,
        sigma: float = math.radians(2.0),
        period: float = 0.5,
        duty: float = 0.5,
    ) -> None:
        """Make one servo fail as ``kind`` (one of ``FAILURES``) from now on."""
        if kind not in FAILURES:
            raise ValueError(f"unknown failure {kind!r}; expected one of {', '.join(FAILURES)}")
        s = self._servo(actuator_id)
        self.clear(actuator_id)
        s.failure = kind
        if kind == STUCK:
            s.stuck_at = s.model.position if position is None else position
        elif kind == SLOW:
            pos = s.model.position
            slow = dataclasses.replace(s.params, rate_limit_dps=s.params.rate_limit_dps * factor)
            s.model = ServoModel(slow)
            s.model.reset(pos)
        elif kind == NOISY:
            s.sigma = sigma
        elif kind == INTERMITTENT:
            s.period = period
            s.duty = duty

    def clear(self, actuator_id: int | None = None) -> None:
        """Remove injected failures (of one servo, or all)."""
        targets = self._servos if actuator_id is None else [self._servo(actuator_id)]
        for s in targets:
            if s.failure == SLOW:
                pos = s.model.position
                s.model = ServoModel(s.params)
                s.model.reset(pos)
            s.failure = None

    def reset(self, actuator_id: int, position: float) -> None:
        """Put one servo at rest at ``position`` rad (as if moved there by hand)."""
        self._servo(actuator_id).model.reset(position)

    def set_hinge_moment(self, actuator_id: int, moment_nm: float) -> None:
        """The aerodynamic load on a fin (N m, positive in the sense of positive angle)."""
        self._servo(actuator_id).hinge_moment = moment_nm

    def set_node_health(self, node_id: int, health: int, mode: int = codec.MODE_OPERATIONAL):
        """What a node reports in its NodeStatus."""
        node = self._nodes[node_id]
        node.health = health
        node.mode = mode

    def error_burst(self, count: int = 10) -> None:
        """Put ``count`` error frames on the bus now (what a driver reports for bus errors)."""
        for _ in range(count):
            self.bus.send(can.Message(is_error_frame=True, arbitration_id=0, dlc=0))

    def position(self, actuator_id: int) -> float:
        """A servo's true output angle, rad."""
        s = self._servo(actuator_id)
        return s.stuck_at if s.failure == STUCK else s.model.position

    def command_of(self, actuator_id: int) -> float | None:
        """The last command a servo received, rad (None before any)."""
        return self._servo(actuator_id).command

    # ---- the nodes at work ----------------------------------------------------------

    def handle(self, msg: can.Message) -> None:
        """Take one received frame (ArrayCommand transfers are applied when complete)."""
        d = self._decoder.feed(msg)
        if not isinstance(d, codec.ArrayCommandMsg):
            return
        self.commands_received += 1
        self.commanders.add(d.source_node)
        for c in d.commands:
            s = self._by_act.get(c.actuator_id)
            if s is None or s.failure == OFFLINE:
                continue
            if c.command_type == codec.COMMAND_TYPE_POSITION:
                s.command = c.value
            elif c.command_type == codec.COMMAND_TYPE_UNITLESS:
                s.command = max(-1.0, min(1.0, c.value)) * self._full_scale

    def step(self, t: float) -> None:
        """Receive what is waiting, advance the servos to ``t``, publish what is due."""
        for msg in drain(self.bus, _MAX_RX_PER_STEP):
            self.handle(msg)
        if self._t is None:
            self._t = t
            self._t0 = t
            if self._stagger:
                # servo k of n publishes (k + 1) / (n + 1) of a period after the start, as
                # free-running servos do: never all on one tick, nor on the first command's
                n = len(self._servos)
                for k, s in enumerate(self._servos):
                    s.next_status_t = t + self._status_period * (k + 1) / (n + 1)
        dt = t - self._t
        if dt > 0.0:
            # the steps of a run's clock are sums of floats (1 ms comes as 1.0000000000021
            # ms): not a reason for a second sub-step; and h to the nanosecond, so that
            # the servo model's transition (cached per step) is not computed afresh
            n = max(1, math.ceil(dt / self._max_substep - 1e-6))
            h = round(dt / n, 9)
            for s in self._servos:
                if s.failure == STUCK or s.command is None:
                    continue
                cmd = -s.command if s.failure == WRONG_SIGN else s.command
                for _ in range(n):
                    s.model.step(cmd, h, s.hinge_moment)
            self._t = t
        self._publish(t)

    def _publish(self, t: float) -> None:
        for s in self._servos:
            if t + 1e-9 < s.next_status_t:
                continue
            nxt = s.next_status_t + self._status_period
            s.next_status_t = nxt if nxt > t else t + self._status_period
            f = s.failure
            if f in (SILENT, OFFLINE):
                continue
            if f == INTERMITTENT:
                phase = (t - self._t0 + 1e-9) % s.period  # 1e-9: slot times are sums of floats
                if phase >= s.duty * s.period - 1e-9:
                    continue
            pos = s.stuck_at if f == STUCK else s.model.position
            if f == NOISY:
                pos += self._rng.gauss(0.0, s.sigma)
            speed = 0.0 if f == STUCK else s.model.rate
            stall = s.params.stall_torque_nm
            power = (
                min(100, round(100.0 * abs(s.hinge_moment) / stall))
                if stall > 0.0
                else codec.POWER_UNKNOWN
            )
            node = self._nodes[s.node_id]
            msgs = codec.encode_status(
                s.actuator_id,
                pos,
                s.node_id,
                node.tids.next(codec.STATUS_DTID),
                force=s.hinge_moment,
                speed=speed,
                power_rating_pct=power,
                pool=self._pool,
            )
            self._send(msgs)
        for node in self._nodes.values():
            if t + 1e-9 < node.next_t:
                continue
            node.next_t = t + self._ns_period
            if all(s.failure == OFFLINE for s in self._servos if s.node_id == node.node_id):
                continue
            msgs = codec.encode_node_status(
                int(t - self._t0),
                node.health,
                node.mode,
                node.node_id,
                node.tids.next(codec.NODE_STATUS_DTID),
            )
            self._send(msgs)

    def _send(self, msgs: list[can.Message]) -> None:
        for m in msgs:
            try:
                self.bus.send(m)
            except can.CanError:
                return  # a real node drops the transfer when its queue is full

    def run_realtime(
        self,
        duration_s: float | None = None,
        stop: threading.Event | None = None,
        tick_s: float = 0.001,
    ) -> None:
        """Serve in real time (monotonic clock) until ``stop`` is set or ``duration_s`` ends."""
        t0 = time.monotonic()
        while stop is None or not stop.is_set():
            now = time.monotonic() - t0
            if duration_s is not None and now >= duration_s:
                break
            msg = self.bus.recv(timeout=tick_s)
            if msg is not None:
                self.handle(msg)
            self.step(time.monotonic() - t0)

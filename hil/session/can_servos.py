"""Fin servos on a CAN bus inside the session: command them, fly on what they report.

``CanServos.exchange(t, commands)`` is one tick of the servo side: send the commands
(sim-drives) or only listen (fc-drives), step loopback servo nodes if this run hosts them,
read the servos' Status and return the deflection of every fin to fly on. Faulted servos
follow the configured policy: ``hold-last`` (the link holds the last measurement),
``model`` (the simulator's own servo model flies the commanded value), ``abort``.
Fins with no CAN servo (and fixed fins) use the simulator's servo model or 0.

On a real bus (anything but ``virtual:``, so real time only) the frames a tick makes
are put on the bus after the tick, before the next deadline (``send_deferred``, called
by the session's loop), not inside it: a frame that wakes a servo process on another
CPU of a virtual machine costs some 65 us in ``sendto`` (the wake-up), 100 to 200 us
on the tick that sends the ArrayCommand. The frames keep the tick's time stamp. In
real time on any bus the capture's lines are formatted after the tick too (same
stamps, same order: ``after_ticks``); what the sends and the capture took there is in
the summary (``can.sent_after_tick``).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from dynamics.actuators import ServoModel, ServoParams
from dynamics.rocket import Airframe
from hil.errors import UserError
from links.can.bus import open_config_bus
from links.can.capture import BusCapture
from links.can.config import CanConfig
from links.can.health import ServoFaultAbort
from links.can.servo_link import CanServoLink


class ServoAbort(UserError):
    """A servo fault under on_fault = "abort": the run ends, logs and summary written."""

    exit_code = 1


class CanServos:
    """The CAN servo side of a run (see the module docstring).

    ``clock`` is a wall clock (default ``time.monotonic``) used only to stamp what is sent
    between ticks; ``capture_path`` a python-can log file for the whole bus;
    ``host_mocks`` runs loopback servo nodes (``self.mock``) on the same virtual bus.
    """

    def __init__(
        self,
        config: CanConfig,
        airframe: Airframe,
        servo: ServoParams,
        movable: dict[int, ServoParams],
        clock=None,
        capture_path: Path | None = None,
        host_mocks: bool = False,
        mock_seed: int = 0,
        on_event=None,
    ) -> None:
        self.config = config
        self.on_event = on_event
        self.real_time_only = config.interface != "virtual"
        index = {}
        start = 0
        for fins in airframe.fins:
            for k in range(fins.count):
                index[(fins.name, k)] = start + k
            start += fins.count
        self.n_fins = start
        self.slots = [index[(s.fins, s.index)] for s in config.servos]
        self._can_slots = frozenset(self.slots)  # their models step only on a fault
        self.models = {i: ServoModel(p) for i, p in movable.items()}
        self._wall = clock if clock is not None else time.monotonic
        self._t_prev: float | None = None
        self._wall_prev = 0.0
        self.bus = open_config_bus(config)
        self.mock_bus = None
        self.mock = None
        try:
            # the capture is stamped on the wall clock (the machine's monotonic clock, like
            # the tlog): one time base for every frame; the state log's mono_s maps it
            self.capture = BusCapture(str(capture_path), self._wall) if capture_path else None
            self.link = CanServoLink(config, self.bus, self.now, self.capture)
            if host_mocks:
                self._host_mocks(servo, mock_seed)
        except Exception:
            self.bus.shutdown()
            if self.mock_bus is not None:
                self.mock_bus.shutdown()
            raise
        # a real bus: the tick's frames go out after it (see the module docstring)
        self.link.defer_sends = self.real_time_only and self.mock is None
        self._after_n = 0  # sends after a tick: how many, their total and longest time
        self._after_s = 0.0
        self._after_max_s = 0.0
        self._events_seen = 0
        # the last exchange's time (s): CAN out, loopback servos, CAN in, servo health
        self.parts_s = [0.0, 0.0, 0.0, 0.0]
        self.last = [0.0] * self.n_fins
        self._readings: tuple = ()
        self._closed = False

    def now(self) -> float:
        """The run's time (s): the last tick's time plus the wall time since that tick.

        Frames sent between ticks (neutral on exit) are stamped on the same time base
        as the ticks, whatever the clock mode of the run.
        """
        if self._t_prev is None:
            return 0.0
        return self._t_prev + (self._wall() - self._wall_prev)

    def _host_mocks(self, servo: ServoParams, seed: int) -> None:
        """Loopback servo nodes on a second handle of the same virtual bus, in this process."""
        import can

        from links.mocks.mock_servos import MockServoNodes

        if self.config.interface != "virtual":
            raise UserError(
                "--mock-servos needs a virtual: CAN bus (loopback servo nodes run in this process)"
            )
        self.mock_bus = can.Bus(
            interface="virtual", channel=self.config.channel, receive_own_messages=False
        )
        full = max(s.max_deflection_deg for s in self.config.servos)
        self.mock = MockServoNodes(
            self.mock_bus,
            [(s.node_id, s.actuator_id, servo) for s in self.config.servos],
            status_rate_hz=max(100.0, self.config.command_rate_hz),
            unitless_full_scale_deg=full,
            seed=seed,
        )

    def exchange(self, t: float, commands: tuple[float, ...]) -> tuple[float, ...]:
        """One tick: commands out (sim-drives), Status in; the deflection of every fin."""
        clock = time.perf_counter
        c0 = clock()
        # to the nanosecond: the run clock's steps are sums of floats, and the servo
        # models cache their transition per step length
        dt = 0.0 if self._t_prev is None else round(t - self._t_prev, 9)
        self._t_prev = t
        self._wall_prev = self._wall()
        link = self.link
        if link._deferred:  # the last tick's frames, if nobody sent them after it
            link.send_deferred()
        if self.config.mode == "sim-drives":
            link.command(t, [commands[i] for i in self.slots])
        c1 = clock()
        if self.mock is not None:
            self.mock.step(t)
        c2 = clock()
        link.receive(t)
        c3 = clock()
        try:
            readings = link.readings(t)
        except ServoFaultAbort as exc:
            raise ServoAbort(f'servo fault with can.on_fault = "abort": {exc}') from None
        parts = self.parts_s
        parts[0] = c1 - c0
        parts[1] = c2 - c1
        parts[2] = c3 - c2
        self._readings = readings
        out = list(self.last)
        for i, model in self.models.items():  # fins without a CAN servo: the model
            if i not in self._can_slots:
                out[i] = model.step(commands[i], dt) if dt > 0.0 else model.position
        for slot, r in zip(self.slots, readings, strict=True):
            if r.source == "model":
                model = self.models.get(slot) or ServoModel()
                self.models.setdefault(slot, model)
                out[slot] = model.step(r.deflection, dt) if dt > 0.0 else model.position
            else:
                if slot in self.models:
                    self.models[slot].reset(r.deflection if math.isfinite(r.deflection) else 0.0)
                out[slot] = r.deflection if math.isfinite(r.deflection) else 0.0
        self.last = out
        if self.on_event is not None and len(self.link.events) > self._events_seen:
            for e in self.health_events():
                self.on_event(e)
        parts[3] = clock() - c3
        return tuple(out)

    def after_ticks(self) -> None:
        """Real time: the session calls ``send_deferred`` after every tick from now on, so
        the capture's lines wait for it (any bus)."""
        if self.capture is not None:
            self.capture.defer = True

    def send_deferred(self) -> None:
        """After a tick: put the frames it made on the bus (a real bus; else nothing)."""
        link = self.link
        capture = self.capture
        if not link._deferred and (capture is None or not capture._pending):
            return
        c0 = time.perf_counter()
        link.send_deferred()
        if capture is not None:
            capture.write_pending()
        d = time.perf_counter() - c0
        self._after_n += 1
        self._after_s += d
        if d > self._after_max_s:
            self._after_max_s = d

    def health_events(self) -> list:
        """Health events not yet handed out (each has t, servo, kind, detail)."""
        new = self.link.events[self._events_seen :]
        self._events_seen = len(self.link.events)
        return new

    def health(self) -> tuple[float, dict[int, frozenset[str]]]:
        """At the last poll: (the oldest servo feedback age in s, inf before any Status;
        {fin index: active faults} of the servos in fault)."""
        rs = self._readings
        if not rs:
            return math.inf, {}
        faults = {slot: r.faults for slot, r in zip(self.slots, rs, strict=True) if r.faults}
        return max(r.age_s for r in rs), faults

    def status_line(self, t: float) -> str:
        """A short text of the servos' health for a live display."""
        age, faults = self.health()
        if math.isinf(age):
            return "CAN no feedback yet"
        kinds = sorted({k for ks in faults.values() for k in ks})
        return f"CAN fault: {', '.join(kinds)}" if kinds else "CAN ok"

    def summary(self) -> dict:
        """The summary's ``can`` table: frames, faults, health events."""
        link = self.link
        return {
            "url": self.config.url,
            "mode": self.config.mode,
            "frames_sent": link.frames_sent,
            "frames_received": link.frames_received,
            "error_frames": link.error_frames,
            "tx_errors": link.tx_errors,
            "collisions": link.collisions,
            "rejected_values": dict(sorted(link.rejected.items())),
            "rejected_by_servo": {
                s.name: w.invalid_count
                for s, w in zip(link.servos, link.watches, strict=True)
                if w.invalid_count
            },
            "health_events": [
                {"t_s": e.t, "servo": e.servo, "kind": e.kind, "detail": e.detail}
                for e in link.events
            ],
            "faulted": list(link.faulted),
            "sent_after_tick": {
                "ticks": self._after_n,
                "mean_us": round(1e6 * self._after_s / self._after_n, 1) if self._after_n else None,
                "max_us": round(1e6 * self._after_max_s, 1),
            },
        }

    def close(self) -> None:
        """Neutral on the bus (every exit path), flush the capture, release the buses.
        Idempotent; the buses are shut down whatever fails before."""
        if self._closed:
            return
        self._closed = True
        try:
            t_end = self.now()
            self.link.close()
            if self.mock is not None and self._t_prev is not None:
                self.mock.step(t_end + 0.01)
        finally:
            try:
                if self.capture is not None:
                    self.capture.close()
            finally:
                self.bus.shutdown()
                if self.mock_bus is not None:
                    self.mock_bus.shutdown()


def can_config(rocket, args):
    """The validated CAN servo config from [can] and --can/--can-mode, or None
    (simulated servos); nothing is opened."""
    from dataclasses import replace

    from links.can.config import validate_can_config

    cfg = rocket.can
    if cfg is None and args.can is None:
        if getattr(args, "mock_servos", False):
            raise UserError(
                f"--mock-servos: {rocket.path} has no [can] table and no --can bus was "
                "given; the loopback servos need a virtual: CAN bus"
            )
        return None
    if cfg is None:
        raise UserError(
            f"--can {args.can}: {rocket.path} has no [can] table saying which "
            "servo drives which fin ([[can.servos]] fins, index, node_id, "
            "actuator_id)"
        )
    if args.can:
        cfg = cfg.with_url(args.can)
    if args.can_mode:
        cfg = replace(cfg, mode=args.can_mode)
    validate_can_config(cfg, rocket.path)
    if cfg.mode == "simulated":
        if args.can and not args.can_mode:
            raise UserError(
                f'--can {args.can}: {rocket.path} sets [can] mode = "simulated" (no CAN); '
                "say which bench mode the bus is for with --can-mode sim-drives or "
                "--can-mode fc-drives"
            )
        if getattr(args, "mock_servos", False):
            raise UserError(
                f'--mock-servos: {rocket.path} sets [can] mode = "simulated" (no CAN); the '
                "loopback servos need a bus: add --can virtual:NAME --can-mode sim-drives"
            )
        return None
    if getattr(args, "mock_servos", False) and cfg.interface != "virtual":
        raise UserError(
            f"--mock-servos needs a virtual: CAN bus (loopback servo nodes run in this "
            f"process), not {cfg.interface}:{cfg.channel}"
        )
    return cfg


_UNSET = object()


def open_can_servos(rocket, args, log, seed: int, cfg=_UNSET):
    """The CAN servo side from [can] and --can/--can-mode (or ``cfg`` from
    ``can_config``), or None (simulated servos)."""
    if cfg is _UNSET:
        cfg = can_config(rocket, args)
    if cfg is None:
        return None

    def on_event(e) -> None:
        log.event(e.t, "servo_health", servo=e.servo, kind=e.kind, detail=e.detail)

    return CanServos(
        cfg,
        rocket.airframe,
        rocket.servo,
        rocket.servo_map(),
        time.monotonic,
        log.path("can.log"),
        host_mocks=args.mock_servos,
        mock_seed=seed,
        on_event=on_event,
    )

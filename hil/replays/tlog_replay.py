"""Replay a flight controller's outputs from a .tlog recorded elsewhere (open loop).

The HIL_ACTUATOR_CONTROLS of the log, each held until the next, go through the rocket's
actuator map and servo models into the physics at a fixed rate. The flight starts at
the first armed message (or a given time). This is close to the recorded flight, not
bit-identical to it: the log says when the flight controller sent each output, not at
which simulator tick it was picked up, and the sensor timing that decided those ticks
is not in a tlog.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from dynamics import state as sv
from dynamics.flight import LANDED
from dynamics.summary import FlightStats
from hil.config import RocketFile
from hil.errors import UserError
from hil.replays.replay import new_simulation
from hil.runs.tlog_check import check_tlog
from hil.session.actuator_map import ActuatorMap, EventWatch

MAV_MODE_FLAG_SAFETY_ARMED = 128


@dataclass(frozen=True)
class ControlsLog:
    """HIL_ACTUATOR_CONTROLS of a tlog: times (s, from the log's first message), outputs."""

    times: list[float]
    controls: list[tuple[float, ...]]
    armed: list[bool]
    time_source: str  # "time_usec" (the FC's stamp) or "tlog" (the logger's receive stamp)


@dataclass
class TlogFlight:
    """The open-loop flight: summary, per-step positions and times, what was used."""

    summary: dict
    times: list[float] = field(default_factory=list)
    positions: list[tuple[float, float, float]] = field(default_factory=list)
    t_launch_log_s: float = 0.0
    messages: int = 0
    messages_used: int = 0
    time_source: str = "time_usec"
    fc_events: dict = field(default_factory=dict)


def read_controls(path: str | Path) -> ControlsLog:
    """Every HIL_ACTUATOR_CONTROLS in a tlog, read by pymavlink, with its time.

    The message's own time_usec is used when it never goes backwards (PX4 stamps it
    with its clock, which in lockstep is the simulator's); otherwise the tlog's stamps.
    """
    from pymavlink import mavutil

    p = Path(path)
    check_tlog(p)  # a plain file whose bytes are records: pymavlink never scans gigabytes
    try:
        mlog = mavutil.mavlink_connection(str(p))
    except Exception as exc:  # pymavlink raises assorted types on a bad file
        raise UserError(f"{p}: cannot read as a tlog: {exc}") from None
    usec, stamp, controls, armed = [], [], [], []
    try:
        while True:
            m = mlog.recv_match(type="HIL_ACTUATOR_CONTROLS")
            if m is None:
                break
            usec.append(m.time_usec)
            stamp.append(getattr(m, "_timestamp", 0.0))
            controls.append(tuple(float(x) for x in m.controls))
            armed.append(bool(m.mode & MAV_MODE_FLAG_SAFETY_ARMED))
    finally:
        mlog.close()
    if not controls:
        raise UserError(f"{p}: no HIL_ACTUATOR_CONTROLS messages in the tlog")
    monotonic = all(b >= a for a, b in zip(usec, usec[1:], strict=False))
    if monotonic and usec[-1] > usec[0]:
        times = [(u - usec[0]) * 1e-6 for u in usec]
        source = "time_usec"
    else:
        times = [s - stamp[0] for s in stamp]
        source = "tlog"
    return ControlsLog(times, controls, armed, source)


def fly_tlog(
    log: ControlsLog,
    rocket: RocketFile,
    launch_at: float | None = None,
    rate_hz: float = 1000.0,
    seed: int | None = None,
) -> TlogFlight:
    """Fly the logged outputs open loop from the launch to the last message or landing.

    ``launch_at``: the launch in s from the first message (default: the first armed one).
    """
    if launch_at is None:
        armed = [t for t, a in zip(log.times, log.armed, strict=True) if a]
        if not armed:
            raise UserError(
                "no armed HIL_ACTUATOR_CONTROLS in the tlog: give the launch time with "
                "--launch-at T (s from the first message)"
            )
        launch_at = armed[0]
    if launch_at < 0.0 or launch_at > log.times[-1]:
        raise UserError(f"--launch-at {launch_at:g}: outside the log (0..{log.times[-1]:g} s)")
    dt_us = round(1e6 / rate_hz)
    dt = dt_us / 1e6
    from hil.config.flight_setup import fallback_holds

    seed = rocket.environment.seed if seed is None else seed
    sim = new_simulation(rocket, seed, fallback_holds(rocket))  # the FC fired, as in a run
    x_cg0 = sim.model.mass.state(0.0)[1]
    amap = ActuatorMap(rocket.hil, rocket.airframe, x_cg0)
    watch = EventWatch(rocket.hil.events)
    stats = FlightStats(sim)
    out = TlogFlight({}, t_launch_log_s=launch_at, messages=len(log.times))
    out.time_source = log.time_source
    times, controls = log.times, log.controls
    j = -1  # the message in force
    n_msg = len(times)
    end = times[-1] - launch_at
    k = 0
    commands, tvc = amap.fins((0.0,) * 16), (0.0, 0.0)
    while sim.phase != LANDED:
        t_flight = k * dt
        if t_flight > end + 1e-9:
            break
        # hold each message from its own time until the next (1e-9: float stamps)
        moved = False
        while j + 1 < n_msg and times[j + 1] - launch_at <= t_flight + 1e-9:
            j += 1
            moved = True
        if moved:
            commands = amap.fins(controls[j])
            tvc = amap.tvc(controls[j])
            for name in watch.channels(t_flight, controls[j]):
                if name != "ignition":
                    sim.fire_chute(name, "flight computer (tlog)")
        sim.step(dt, commands, None, tvc)
        if sim.last is not None:
            stats.update(sim.last, margin=k % 10 == 0)
        out.times.append(sim.t)
        out.positions.append((sim.s[sv.N], sim.s[sv.E], sim.s[sv.D]))
        k += 1
    out.messages_used = j + 1
    out.summary = stats.result()
    out.fc_events = dict(watch.fired)
    return out

"""Exact replays of recorded runs: the logged inputs through the same physics, tick by tick.

A run folder holds everything the physics saw: the rocket file (and motor) snapshot, the
seed, the per-fin commands (or measured servo positions) and TVC angles of every tick,
the flight-computer chute fires, a staged rocket's stage commands (``stage_command``)
and staging faults (``stage_fault``), and mission wind overlays with their ticks.
Replaying those through a fresh ``Simulation`` must give the recorded states bit for
bit (the simulator's own triggers and fallbacks fire again by themselves).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from dynamics import state as sv
from dynamics.flight import FREE, LANDED, Evaluation
from dynamics.simulation import Simulation
from dynamics.summary import FlightStats
from dynamics.wind_overlay import OverlaidWind, Overlay
from hil.config import RocketFile
from hil.config.flight_setup import build_simulation
from hil.errors import UserError
from hil.runs.run_folder import RunRecord, load_run  # noqa: F401 (the reader, re-exported)
from hil.runs.run_rocket import recorded_rocket

MAX_EXTRA_FLIGHT_S = 600.0  # open-loop flights past the record end stop here at the latest


@dataclass
class Trace:
    """Per launched tick: flight time, altitude, Mach, alpha, per-fin deflections."""

    t: list[float] = field(default_factory=list)
    alt: list[float] = field(default_factory=list)
    mach: list[float] = field(default_factory=list)
    alpha_deg: list[float] = field(default_factory=list)  # total angle of attack
    defl_deg: list[tuple[float, ...]] = field(default_factory=list)
    free: list[bool] = field(default_factory=list)  # in free flight (not rail, not chute)
    airspeed: list[float] = field(default_factory=list)  # m/s
    events: list[tuple[float, str]] = field(default_factory=list)  # (flight time, name)


@dataclass
class ReplayResult:
    """What a replay found; ``report()`` is the JSON of ``rocket-hil replay --json``."""

    rows_recorded: int
    rows_replayed: int = 0
    identical: bool = True
    first_differing_tick: int | None = None
    differing_rows: int = 0
    max_position_error_m: float = 0.0
    max_velocity_error_mps: float = 0.0
    max_attitude_error_deg: float = 0.0
    max_rate_error_dps: float = 0.0
    final_position_error_m: float = 0.0
    inputs: str = "commands"
    chute_fires: int = 0
    stage_commands: int = 0
    wind_overlays: int = 0
    extra_steps: int = 0  # open loop: steps flown past the end of the record
    summary: dict = field(default_factory=dict)
    positions: list[tuple[float, float, float]] = field(default_factory=list)
    trace: Trace = field(default_factory=Trace)

    def report(self) -> dict:
        """The JSON of ``rocket-hil replay --json``."""
        return {
            "identical": self.identical,
            "rows_recorded": self.rows_recorded,
            "rows_replayed": self.rows_replayed,
            "differing_rows": self.differing_rows,
            "first_differing_tick": self.first_differing_tick,
            "max_position_error_m": self.max_position_error_m,
            "max_velocity_error_mps": self.max_velocity_error_mps,
            "max_attitude_error_deg": self.max_attitude_error_deg,
            "max_rate_error_dps": self.max_rate_error_dps,
            "final_position_error_m": self.final_position_error_m,
            "inputs": self.inputs,
            "chute_fires": self.chute_fires,
            "stage_commands": self.stage_commands,
            "wind_overlays": self.wind_overlays,
        }


def new_simulation(
    rocket: RocketFile,
    seed: int,
    fallback_hold: dict[str, float] | None = None,
    stage_hold: dict[str, float] | None = None,
) -> Simulation:
    """The simulation exactly as a session builds it (wind wrapped for overlays);
    ``fallback_hold`` as the run held its chute fallbacks, ``stage_hold`` a staged
    rocket's stage-event fallbacks (run.json; a staged rocket is staged as in a
    session, its flight computer's commands replayed)."""
    if rocket.stages and stage_hold is None:
        stage_hold = {}
    sim = build_simulation(rocket, seed=seed, fallback_hold=fallback_hold, stage_hold=stage_hold)
    sim.set_wind(OverlaidWind(sim.wind))
    return sim


STAGE_EVENTS = ("separation", "ignition")


def _inputs_by_tick(
    rec: RunRecord, staged: bool
) -> tuple[dict[int, list[tuple]], list[tuple[int, Overlay]]]:
    """Per tick, in the order the run took them: ("chute", name), ("stage", event) and
    ("fault", kind, late_s); and the wind overlays with their ticks."""
    acts: dict[int, list[tuple]] = {}
    overlays: list[tuple[int, Overlay]] = []
    for e in rec.events:
        kind = e.get("event")
        try:
            if kind == "fc_event":
                name = e.get("what") or e.get("name")
                if name and name != "ignition" and not (staged and name in STAGE_EVENTS):
                    acts.setdefault(int(e["tick"]), []).append(("chute", str(name)))
            elif kind == "stage_command" and staged:
                name = str(e["what"])
                if name not in STAGE_EVENTS:
                    raise ValueError(f"not a stage event: {name!r}")
                acts.setdefault(int(e["tick"]), []).append(("stage", name))
            elif kind == "stage_fault" and staged:
                late = float(e.get("late_s") or 0.0)
                acts.setdefault(int(e["tick"]), []).append(("fault", str(e["fault"]), late))
            elif kind == "wind_overlay":
                o = Overlay(
                    float(e["t0"]),
                    float(e["n"]),
                    float(e["e"]),
                    float(e["d"]),
                    str(e.get("shape", "gust")),
                    float(e.get("duration", 1.0)),
                )
                overlays.append((int(e.get("tick", 0)), o))
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise UserError(
                f"{rec.dir}/events.jsonl: a {kind} event the replay needs is corrupt "
                f"({type(exc).__name__}: {exc}): {json.dumps(e, default=str)[:200]}"
            ) from None
    return acts, overlays


def _apply(res: ReplayResult, sim: Simulation, act: tuple) -> None:
    """One recorded input of a tick, as the run took it."""
    if act[0] == "chute":
        sim.fire_chute(act[1], "flight computer (replayed)")
        res.chute_fires += 1
    elif act[0] == "stage":
        sim.staging.command(sim, act[1])
        res.stage_commands += 1
    elif act[1] == "ignition-fails":
        sim.staging.ignition_fails = True
    else:
        sim.staging.separation_late = act[2]


def replay(
    rec: RunRecord,
    rocket: RocketFile | None = None,
    to_landing: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> ReplayResult:
    """Fly the recorded inputs through the physics; compare with the recorded states.

    ``rocket``: fly another rocket open loop on the same inputs (default: the recorded
    one). ``to_landing``: past the end of the record, hold the last inputs until landing.
    ``progress(rows done, rows recorded)`` is called every 1000 rows.
    """
    rocket = rocket if rocket is not None else recorded_rocket(rec)
    n = sum(f.count for f in rocket.airframe.fins)
    if n != rec.n_fins:
        raise UserError(
            f"config mismatch: {rocket.path} has {n} fins, the run logged commands for "
            f"{rec.n_fins}; the recorded inputs cannot drive it"
        )
    holds = rec.meta.get("chute_fallback_delay_s") or {}
    stage_holds = rec.meta.get("stage_fallback_delay_s") if rocket.stages else None
    sim = new_simulation(rocket, int(rec.meta.get("seed", 1)), holds, stage_holds)
    stats = FlightStats(sim)
    acts, overlays = _inputs_by_tick(rec, bool(rocket.stages))
    c = rec.col
    i_tick, i_launched, i_measured = c("tick"), c("launched"), c("measured")
    i_s, i_cmd, i_defl, i_tvc = (
        c("n"),
        c("cmd_0") if n else 0,
        c("defl_0") if n else 0,
        c("tvc_pitch"),
    )
    res = ReplayResult(rows_recorded=len(rec.rows))
    kinds = set()
    next_overlay = 0
    row = None
    dt = rec.dt
    total = len(rec.rows)
    for k, row in enumerate(rec.rows):
        if progress is not None and k % 1000 == 0:
            progress(k, total)
        if row[i_launched] != 1.0:
            continue
        tick = int(row[i_tick])
        while next_overlay < len(overlays) and overlays[next_overlay][0] <= tick:
            sim.wind.add(overlays[next_overlay][1])
            next_overlay += 1
            res.wind_overlays += 1
        for act in acts.get(tick, ()):
            _apply(res, sim, act)
        commands = tuple(row[i_cmd : i_cmd + n])
        measured = tuple(row[i_defl : i_defl + n]) if row[i_measured] == 1.0 else None
        kinds.add(measured is not None)
        sim.step(dt, commands, measured, (row[i_tvc], row[i_tvc + 1]))
        _observe(res, stats, sim, tick)
        _compare(res, sim.s, row, i_s, tick)
    if to_landing and row is not None and sim.phase != LANDED:
        commands = tuple(row[i_cmd : i_cmd + n])
        measured = tuple(row[i_defl : i_defl + n]) if row[i_measured] == 1.0 else None
        tvc = (row[i_tvc], row[i_tvc + 1])
        limit = sim.t + MAX_EXTRA_FLIGHT_S
        while sim.phase != LANDED and sim.t < limit:
            sim.step(dt, commands, measured, tvc)
            res.extra_steps += 1
            _observe(res, stats, sim, res.rows_replayed + res.extra_steps)
    res.inputs = {
        frozenset({False}): "commands",
        frozenset({True}): "measured servo positions",
    }.get(frozenset(kinds), "commands and measured servo positions")
    res.summary = stats.result()
    res.trace.events = [(e.t, e.name) for e in sim.events]
    return res


AT_REST = Evaluation()  # what the trace shows before the first step: still air, no angles


def _observe(res: ReplayResult, stats: FlightStats, sim: Simulation, k: int) -> None:
    last = sim.last
    if last is not None:
        stats.update(last, margin=k % 10 == 0)
    s = sim.s
    res.positions.append((s[sv.N], s[sv.E], s[sv.D]))
    tr = res.trace
    tr.t.append(sim.t)
    tr.alt.append(-s[sv.D])
    d = AT_REST if last is None else last
    tr.mach.append(d.mach)
    ca = math.cos(d.alpha) * math.cos(d.beta)
    tr.alpha_deg.append(math.degrees(math.acos(max(-1.0, min(1.0, ca)))))
    tr.defl_deg.append(tuple(math.degrees(x) for x in sim.deflections))
    tr.free.append(sim.phase == FREE)
    tr.airspeed.append(d.airspeed)


def _compare(res: ReplayResult, s: list[float], row: list[float], i: int, tick: int) -> None:
    res.rows_replayed += 1
    same = True
    for k in range(13):
        if s[k] != row[i + k]:
            same = False
            break
    dn, de, dd = s[sv.N] - row[i], s[sv.E] - row[i + 1], s[sv.D] - row[i + 2]
    pos = math.sqrt(dn * dn + de * de + dd * dd)
    res.final_position_error_m = pos
    if same:
        return
    res.identical = False
    res.differing_rows += 1
    if res.first_differing_tick is None:
        res.first_differing_tick = tick
    du, dv, dw = s[sv.U] - row[i + 3], s[sv.V] - row[i + 4], s[sv.W] - row[i + 5]
    vel = math.sqrt(du * du + dv * dv + dw * dw)
    dot = abs(sum(s[sv.Q0 + k] * row[i + sv.Q0 + k] for k in range(4)))
    att = math.degrees(2.0 * math.acos(min(1.0, dot)))
    dp, dq, dr = s[sv.P] - row[i + 10], s[sv.Q] - row[i + 11], s[sv.R] - row[i + 12]
    rate = math.degrees(math.sqrt(dp * dp + dq * dq + dr * dr))
    res.max_position_error_m = max(res.max_position_error_m, pos)
    res.max_velocity_error_mps = max(res.max_velocity_error_mps, vel)
    res.max_attitude_error_deg = max(res.max_attitude_error_deg, att)
    res.max_rate_error_dps = max(res.max_rate_error_dps, rate)


def recorded_figures(rec: RunRecord) -> dict:
    """Key figures of the recorded flight: its summary.json, or from the state log."""
    if rec.summary is not None and rec.summary.get("apogee_m") is not None:
        return rec.summary
    c = rec.col
    i_l, i_d, i_ph, i_t = c("launched"), c("d"), c("phase"), c("t_flight_s")
    flown = [r for r in rec.rows if r[i_l] == 1.0]
    out = dict(rec.summary or {})
    if flown:
        top = min(flown, key=lambda r: r[i_d])
        if flown[-1][i_d] > top[i_d]:  # past the peak: it is the apogee
            out["apogee_m"], out["t_apogee_s"] = -top[i_d], top[i_t]
        out.setdefault("max_mach", max(r[c("mach")] for r in flown))
        last = flown[-1]
        if last[i_ph] == 3.0 and out.get("landing_north_m") is None:
            out["landing_north_m"], out["landing_east_m"] = last[c("n")], last[c("e")]
    return out


def recorded_positions(rec: RunRecord) -> list[tuple[float, float, float]]:
    """The recorded (n, e, d) of every launched tick."""
    c = rec.col
    i_l, i_n = c("launched"), c("n")
    return [(r[i_n], r[i_n + 1], r[i_n + 2]) for r in rec.rows if r[i_l] == 1.0]


def max_separation(a: list[tuple[float, ...]], b: list[tuple[float, ...]]) -> float:
    """Largest distance between two trajectories sampled on the same ticks (common span)."""
    worst = 0.0
    for p, q in zip(a, b, strict=False):
        dn, de, dd = p[0] - q[0], p[1] - q[1], p[2] - q[2]
        worst = max(worst, math.sqrt(dn * dn + de * de + dd * dd))
    return worst


def refly(rec: RunRecord, rocket: RocketFile, log_dir: str | Path) -> dict:
    """Refly a recorded run closed loop on ``rocket`` with the loopback flight controller.

    Fast clock, the run's seed, launch trigger, rates and duration; the loopback FC gets
    the rocket's direct-mixed fins (canard or tail from where they sit) and drogue
    channel, default gains. Returns the new run's summary (``run_dir`` names its folder).
    """
    import io
    import threading

    from hil.config.mock_fc_setup import mock_fc_for_rocket
    from hil.session.session import Session, SessionOptions, open_run_log, unflown_summary
    from links.mavlink.link import MavlinkLink
    from links.mocks.mock_fc import MockFlightController

    m = rec.meta
    options = SessionOptions(
        clock="fast",
        rate_hz=float(m.get("rate_hz", 1000.0)),
        sensor_rate_hz=float(m.get("sensor_rate_hz", 250.0)),
        duration_s=m.get("duration_s"),
        launch_on=m.get("launch_on", "now"),
        log_dir=str(log_dir),
        seed=int(m.get("seed", 1)),
        status=False,
    )
    x_cg0 = new_simulation(rocket, options.seed).model.mass.state(0.0)[1]
    cfg = mock_fc_for_rocket(rocket, x_cg0)
    log = open_run_log(rocket, options)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    stop = threading.Event()
    peer: list = []

    def serve() -> None:
        fc = MockFlightController(f"tcp:127.0.0.1:{link.conn.local_port}", cfg)
        peer.append(fc)
        fc.run(stop, 3600.0)
        fc.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        if not link.wait_for_peer(10.0):
            link.close()
            why = "the loopback flight controller did not connect within 10 s"
            log.close(unflown_summary("no peer", why, log.dir))
            raise UserError(why)
        return Session(rocket, link, options, out=io.StringIO(), log=log).run()
    finally:
        stop.set()
        thread.join(5.0)

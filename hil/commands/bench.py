"""Measure speed against the README's aims: one RK4 step, a flight to apogee, the HIL loop
against the mock FC in another process, the CAN servo path."""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

from hil.errors import UserError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("--config", help="rocket file (default: the shipped high-power example)")
    p.add_argument("--steps", type=int, default=20000, help="RK4 steps to time (default 20000)")
    p.add_argument("--dt", type=float, default=0.001, help="real-time step in s (default 1 ms)")
    p.add_argument(
        "--fly-dt",
        type=float,
        default=0.02,
        metavar="S",
        help="the flight to apogee's --dt (default 0.02 s, fly's: the rail step and the "
        "scale of the longest steps; the steps follow the error control)",
    )
    p.add_argument(
        "--examples",
        default=None,
        metavar="NAMES",
        help="the shipped examples flown to apogee by default and at fixed 0.5 ms steps "
        "(time and error side by side): all (the default; none with --quick), none, or "
        "names separated by commas: highpower, highpower-cant0.2, highpower-cant2, "
        "canard, model, model-cant1",
    )
    p.add_argument(
        "--hil-duration",
        type=float,
        default=None,
        metavar="S",
        help="seconds of each HIL measurement (default 10, 2 with --quick)",
    )
    p.add_argument(
        "--realtime-s",
        type=float,
        default=None,
        metavar="S",
        help="seconds of the real-time HIL measurement only (default: --hil-duration); "
        "60 gives the overrun share to 0.002 %%",
    )
    p.add_argument("--quick", action="store_true", help="shorter HIL measurements")
    p.add_argument("--no-hil", action="store_true", help="skip the HIL loop measurements")
    p.add_argument("--no-can", action="store_true", help="skip the CAN servo path measurement")
    p.add_argument(
        "--no-fc-campaign",
        action="store_true",
        help="skip the flight-computer campaign measurement (flights per minute per core)",
    )
    p.add_argument(
        "--fc-flights",
        type=int,
        default=None,
        metavar="N",
        help="flights of the FC campaign measurement (default 4 on 2 slots, 2 with --quick)",
    )
    p.add_argument(
        "--no-rt-priority",
        action="store_true",
        help="the real-time HIL measurement without SCHED_FIFO, locked memory, pinned core",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object (keys as above)")
    p.add_argument(
        "--can-duration",
        type=float,
        default=None,
        metavar="S",
        help="seconds of the CAN path measurement (default 3, 1 with --quick)",
    )


def _proc_cpu_s(pid: int) -> float | None:
    """CPU time (user + system, s) a process has used so far, from /proc; None elsewhere."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def hil_loop(
    path,
    clock: str,
    duration_s: float,
    log_dir: str,
    rt_priority: bool = True,
    profile_dir: str | None = None,
) -> dict:
    """One session at 1 kHz physics / 250 Hz sensors against ``mock-fc`` in a subprocess.

    Besides the wall-clock figures it counts the CPU each side spent on the session
    (the simulator's process time over ``Session.run``, the mock FC's from /proc over the
    same span), per tick and per HIL_SENSOR exchange: figures a loaded machine does not
    change the way it changes steps/s. In real time with ``rt_priority`` the mock FC's
    process gets SCHED_FIFO below the simulator's where permitted
    (``mock_fc_sched_fifo_priority``). ``profile_dir``: both sides under cProfile,
    ``simulator.prof`` and ``mock_fc.prof`` written there.
    """
    import io
    import subprocess
    from pathlib import Path

    from hil.openrocket.rocket_source import load_rocket
    from hil.session.session import Session, SessionOptions, open_run_log
    from links.mavlink.link import MavlinkLink

    rocket = load_rocket(path)
    opts = SessionOptions(
        clock=clock,
        rate_hz=1000.0,
        sensor_rate_hz=250.0,
        duration_s=duration_s,
        log_dir=log_dir,
        status=False,
        rt_priority=rt_priority,
    )
    log = open_run_log(rocket, opts)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(root))
    prof_args: list[str] = []
    if profile_dir is not None:
        prof_args = ["-m", "cProfile", "-o", str(Path(profile_dir) / "mock_fc.prof")]
    fc = subprocess.Popen(
        [sys.executable, *prof_args, "-m", "hil", "mock-fc",
         f"tcp:127.0.0.1:{link.conn.local_port}",
         "--arm-after", "0", "--telemetry-hz", "0", "--duration", str(duration_s * 20 + 30)],
        cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    fc_cpu = None
    fc_priority = None
    if clock == "realtime" and rt_priority:
        # the mock FC stands in for a flight computer with a processor of its own: it gets
        # real-time scheduling too (below the simulator's), as the README advises for a
        # flight computer process (chrt), so the round trip measures the link, not the queue
        from hil.session.pacing import RT_PRIORITY

        try:
            os.sched_setscheduler(fc.pid, os.SCHED_FIFO, os.sched_param(RT_PRIORITY - 5))
            fc_priority = RT_PRIORITY - 5
        except (OSError, AttributeError):
            pass
    try:
        if not link.wait_for_peer(30.0):
            link.close()
            log.close({"ended": "no peer"})
            return {"error": "the mock FC did not connect"}
        session = Session(rocket, link, opts, out=io.StringIO(), log=log)
        fc_cpu0 = _proc_cpu_s(fc.pid)
        cpu0 = time.process_time()
        if profile_dir is not None:
            import cProfile

            prof = cProfile.Profile()
            s = prof.runcall(session.run)
            prof.dump_stats(str(Path(profile_dir) / "simulator.prof"))
        else:
            s = session.run()
        sim_cpu = time.process_time() - cpu0
        fc_cpu1 = _proc_cpu_s(fc.pid)
        if fc_cpu0 is not None and fc_cpu1 is not None:
            fc_cpu = fc_cpu1 - fc_cpu0
    finally:
        if profile_dir is not None:
            try:  # the mock FC ends with the session: let it write its profile
                fc.wait(10)
            except subprocess.TimeoutExpired:
                pass
        fc.terminate()
        try:
            fc.wait(5)
        except subprocess.TimeoutExpired:
            fc.kill()
    exchanges = s["messages"]["hil_sensor"]
    out = {
        "duration_s": duration_s,
        "rate_hz": 1000.0,
        "sensor_rate_hz": 250.0,
        "ticks": s["ticks"],
        "wall_time_s": s["wall_time_s"],
        "steps_per_s": s["ticks"] / s["wall_time_s"] if s["wall_time_s"] else None,
        "real_time_factor": s["real_time_factor"],
        "round_trip_ms": s["round_trip_ms"],
        "hil_sensor_sent": exchanges,
        "malformed": s["link"].get("malformed"),
        "simulator_cpu_s": sim_cpu,
        "simulator_cpu_us_per_tick": 1e6 * sim_cpu / s["ticks"] if s["ticks"] else None,
        "simulator_cpu_us_per_exchange": 1e6 * sim_cpu / exchanges if exchanges else None,
        "mock_fc_cpu_s": fc_cpu,
        "mock_fc_cpu_us_per_exchange": (
            1e6 * fc_cpu / exchanges if exchanges and fc_cpu is not None else None
        ),
        "load_average": _load(),
        "mock_fc_sched_fifo_priority": fc_priority,
    }
    if clock == "realtime":
        out["realtime"] = s["realtime"]
    return out


def _load() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (None where the platform has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _pcts(samples_s: list[float]) -> dict:
    if not samples_s:
        return {"p50": None, "p99": None, "n": 0}
    xs = sorted(samples_s)
    pick = lambda q: xs[min(len(xs) - 1, int(q * len(xs)))] * 1e6  # noqa: E731
    return {"p50": pick(0.50), "p99": pick(0.99), "n": len(xs)}


def can_path(duration_s: float, rate_hz: float = 100.0, status_rate_hz: float = 1000.0) -> dict:
    """Latency through the CAN servo path on a virtual bus, loopback servos in a thread.

    Four servos; every command period a new ArrayCommand goes out (``CanServoLink``) and
    the link polls until the mock node has applied it (``command_to_applied``) and until
    the first Status from that servo after that is in (``command_to_status``; it includes
    the wait for the mock's next Status slot, at most 1/``status_rate_hz``).
    """
    import math
    import threading

    import can

    from dynamics.actuators import ServoParams
    from links.can.config import CanConfig, CanServo
    from links.can.servo_link import CanServoLink
    from links.mocks.mock_servos import MockServoNodes

    channel = f"rocket-hil-bench-{os.getpid()}-{time.monotonic_ns()}"
    servos = tuple(CanServo("fin", i, 21 + i, i) for i in range(4))
    cfg = CanConfig(
        interface="virtual",
        channel=channel,
        mode="sim-drives",
        servos=servos,
        command_rate_hz=rate_hz,
        ramp_rate_deg_s=1e6,
    )
    bus = can.Bus(interface="virtual", channel=channel)
    mock_bus = can.Bus(interface="virtual", channel=channel)
    t0 = time.monotonic()
    clock = lambda: time.monotonic() - t0  # noqa: E731
    link = CanServoLink(cfg, bus, clock)
    mock = MockServoNodes(
        mock_bus,
        [(s.node_id, s.actuator_id, ServoParams()) for s in servos],
        status_rate_hz=status_rate_hz,
    )
    stop = threading.Event()
    server = threading.Thread(target=mock.run_realtime, kwargs={"stop": stop}, daemon=True)
    server.start()
    to_status: list[float] = []
    to_applied: list[float] = []
    period = 1.0 / rate_hz
    k = 0
    try:
        while clock() < duration_s:
            k += 1
            value = math.radians(5.0 if k % 2 else -5.0)
            t_send = clock()
            link.command(t_send, [value] * 4)
            applied = status = None
            deadline = t_send + period
            while clock() < deadline and (applied is None or status is None):
                t = clock()
                readings = link.poll(t)
                got = mock.command_of(0)
                if applied is None and got is not None and abs(got - value) < 1e-3:
                    applied = t - t_send
                t_status = t - readings[0].age_s
                if status is None and applied is not None and t_status >= t_send + applied:
                    status = t_status - t_send
                time.sleep(50e-6)  # let the servo thread have the interpreter
            if applied is not None:
                to_applied.append(applied)
            if status is not None:
                to_status.append(status)
            while clock() < deadline:
                link.poll(clock())
                time.sleep(200e-6)
        wall = clock()
    finally:
        stop.set()
        server.join(2.0)
        link.close()
        bus.shutdown()
        mock_bus.shutdown()
    return {
        "duration_s": wall,
        "command_rate_hz": rate_hz,
        "status_rate_hz": status_rate_hz,
        "servos": len(servos),
        "commands": k,
        "can_command_to_status_us": _pcts(to_status),
        "can_command_to_applied_us": _pcts(to_applied),
        "frames_sent_per_s": link.frames_sent / wall,
        "frames_received_per_s": link.frames_received / wall,
        "frames_per_s": (link.frames_sent + link.frames_received) / wall,
    }


def machine() -> dict:
    """The machine's Python, platform and CPUs, for the benchmark report."""
    info = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
    }
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


# (key, aim as text, test of the measured value): the README's speed aims
AIMS = (
    ("rk4_step_median_us", "< 100 us", lambda v: v < 100.0),
    ("fly_apogee_wall_s", "< 0.1 s", lambda v: v < 0.1),
    ("fly_apogee_error_pct", "< 0.05 %", lambda v: v < 0.05),
    ("hil_realtime_overrun_pct", "<= 0.1 %", lambda v: v <= 0.1),
    ("hil_realtime_lateness_us", "p99 <= 50 us", lambda v: v["p99"] <= 50.0),
    ("hil_round_trip_ms", "p99 < 2 ms", lambda v: v["p99"] < 2.0),
    ("hil_lockstep_steps_per_s", ">= 5000 steps/s", lambda v: v >= 5000.0),
    ("fc_campaign_flights_per_min_per_core", ">= 10 /min/core", lambda v: v >= 10.0),
)


def _progress(text: str) -> None:
    print(f"rocket-hil bench: {text}", file=sys.stderr, flush=True)


def aims(out: dict) -> dict:
    """{key: {"aim": text, "met": bool}} for every measured figure that has an aim."""
    res = {}
    for key, text, ok in AIMS:
        v = out.get(key)
        if v is not None:
            res[key] = {"aim": text, "met": bool(ok(v))}
    return res


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from dataclasses import replace

    from dynamics.flight import FREE
    from dynamics.offline import fly
    from hil.commands.bench_fly import REFERENCE_DT, examples, parse_names, reference
    from hil.config.configs_path import shipped_config
    from hil.config.flight_setup import build_simulation
    from hil.openrocket.rocket_source import load_rocket

    path = args.config or shipped_config("highpower-transonic.toml")
    rocket = load_rocket(path)
    rocket = replace(rocket, wind=replace(rocket.wind, turbulence_w20=0.0))

    _progress(f"one RK4 step of the full model, {args.steps} steps ...")
    sim = build_simulation(rocket)
    while sim.phase != FREE:
        sim.step(0.001)
    commands = tuple(0.01 for _ in range(sim.n_fins))
    samples = []
    batch = 100
    for _ in range(max(1, args.steps // batch)):
        t0 = time.perf_counter()
        for _ in range(batch):
            sim.step(args.dt, commands)
        samples.append((time.perf_counter() - t0) / batch)
    step_us = statistics.median(samples) * 1e6

    runs = 3 if args.quick else 7
    names = parse_names(args.examples or ("none" if args.quick else "all"))
    _progress(f"fly to apogee at dt {args.fly_dt:g} s, {runs} runs, and at fixed 0.5 ms ...")
    walls, setups = [], []
    for _ in range(runs):  # whole runs, setup included
        t0 = time.perf_counter()
        sim = build_simulation(rocket)
        setups.append(time.perf_counter() - t0)
        fly(sim, until="apogee", dt=args.fly_dt, record=False)
        walls.append(time.perf_counter() - t0)
    apogee = sim.record.apogee_m
    # fixed 0.5 ms RK4 steps: the dt -> 0 flight (with --quick 2 ms: the uncanted rocket's
    # apogee moves by under 1e-5 between the two)
    ref_dt = 0.002 if args.quick else REFERENCE_DT
    ref_apogee = reference(rocket, ref_dt)[1]
    out = {
        "machine": machine(),
        "config": str(path),
        "rk4_step_median_us": step_us,
        "rk4_step_dt_s": args.dt,
        "realtime_core_fraction_at_1khz": step_us * 1e-6 / 0.001,
        "fly_apogee_wall_s": statistics.median(walls),
        "fly_apogee_wall_spread_s": [min(walls), max(walls)],
        "fly_apogee_runs": runs,
        "fly_apogee_dt_s": args.fly_dt,
        "fly_apogee_setup_s": statistics.median(setups),
        "fly_apogee_m": apogee,
        "fly_apogee_converged_m": ref_apogee,
        "fly_apogee_converged_dt_s": ref_dt,
        "fly_apogee_error_pct": 100.0 * abs(apogee - ref_apogee) / ref_apogee,
        "fly_examples": examples(names, _progress),
    }
    if not args.no_hil:
        import tempfile

        d = args.hil_duration or (2.0 if args.quick else 10.0)
        d_rt = args.realtime_s or d
        if not 0.0 < d_rt <= 3600.0 or not 0.0 < d <= 3600.0:
            raise UserError("--realtime-s / --hil-duration: expected 0 < S <= 3600 seconds")
        with tempfile.TemporaryDirectory(prefix="rocket-hil-bench-") as tmp:
            _progress(f"HIL real time, 1 kHz physics / 250 Hz HIL_SENSOR, {d_rt:g} s ...")
            rt_run = hil_loop(path, "realtime", d_rt, tmp, rt_priority=not args.no_rt_priority)
            _progress(f"HIL lockstep over TCP, {d:g} s of simulated time ...")
            ls_run = hil_loop(path, "lockstep", d, tmp)
        rt = rt_run.pop("realtime", None) or {}
        out["hil_realtime_lateness_us"] = rt.pop("lateness_us", None)
        out["hil_realtime_overrun_pct"] = rt.pop("overrun_pct", None)
        out["hil_round_trip_ms"] = rt_run.pop("round_trip_ms", None)
        out["hil_lockstep_steps_per_s"] = ls_run.pop("steps_per_s", None)
        # CPU per exchange: what a loaded machine changes far less than steps/s
        out["hil_lockstep_cpu_us_per_exchange"] = {
            "simulator": ls_run.get("simulator_cpu_us_per_exchange"),
            "mock_fc": ls_run.get("mock_fc_cpu_us_per_exchange"),
        }
        out["hil_lockstep_round_trip_ms"] = ls_run.pop("round_trip_ms", None)
        rt_run.pop("steps_per_s", None)  # paced to the clock: 1000 by construction
        rt_run["realtime"] = rt  # the rest: ticks, overruns, stalls, gc, scheduling got
        out["hil_realtime_1khz"] = rt_run
        out["hil_lockstep_tcp"] = ls_run
    if not args.no_can:
        d = args.can_duration or (1.0 if args.quick else 3.0)
        _progress(f"CAN servo path on a virtual bus, {d:g} s ...")
        can = can_path(d)
        out["can_command_to_status_us"] = can.pop("can_command_to_status_us")
        out["can_frames_per_s"] = can.pop("frames_per_s")
        out["can_path"] = can
    if not args.no_fc_campaign:
        from hil.commands.bench_campaign import fc_campaign

        n = args.fc_flights or (2 if args.quick else 4)
        if not 1 <= n <= 1000:
            raise UserError(f"--fc-flights {n}: expected 1 to 1000 flights")
        _progress(f"FC campaign: {n} canard flights to apogee + 5 s against the loopback FC ...")
        fc = fc_campaign(n, 2)
        out["fc_campaign_flights_per_min_per_core"] = fc.pop("flights_per_min_per_core")
        out["fc_campaign"] = fc
    out["aims"] = aims(out)
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        print()
    else:
        print(format_report(out))
    return 0


def format_report(out: dict) -> str:
    """The figures as text, one line each, with the aim and whether it is met beside it."""
    m = out["machine"]
    lines = [
        f"rocket-hil bench: {Path(out['config']).name} on {m.get('cpu', 'an unknown CPU')}, "
        f"{m['cpus']} CPUs, Python {m['python']}",
        f"{'figure':<44} {'measured':<38} aim",
    ]
    a = out["aims"]

    def row(label: str, value: str, key: str | None = None) -> None:
        aim = a.get(key) if key else None
        tail = f"{aim['aim']} ({'met' if aim['met'] else 'NOT met'})" if aim else ""
        lines.append(f"{label:<44} {value:<38} {tail}".rstrip())

    def load_row(run: dict) -> None:
        if run.get("load_average"):
            row("  load average (1, 5, 15 min)", ", ".join(f"{x:g}" for x in run["load_average"]))

    row("RK4 step, full model", f"{out['rk4_step_median_us']:.0f} us median", "rk4_step_median_us")
    lo, hi = out["fly_apogee_wall_spread_s"]
    row(
        f"fly to apogee, setup included (dt {out['fly_apogee_dt_s']:g} s)",
        f"{out['fly_apogee_wall_s'] * 1e3:.1f} ms ({lo * 1e3:.1f}..{hi * 1e3:.1f}, "
        f"{out['fly_apogee_runs']} runs)",
        "fly_apogee_wall_s",
    )
    row(
        "  its apogee against the converged run",
        f"{out['fly_apogee_error_pct']:.4f} % ({out['fly_apogee_m']:.1f} m)",
        "fly_apogee_error_pct",
    )
    if out.get("fly_examples"):
        row("examples to apogee: wall time, steps", "error in apogee, t_apogee vs 0.5 ms")
        for e in out["fly_examples"]:
            row(
                f"  {e['example']}: {e['wall_s'] * 1e3:.1f} ms, {e['steps']} steps",
                f"{e['apogee_error_pct']:.4f} %, {e['t_apogee_error_pct']:.4f} %",
            )
    if out.get("hil_realtime_1khz"):
        r = out["hil_realtime_1khz"]
        if "error" in r:
            row("HIL real time", r["error"])
        else:
            lat = out["hil_realtime_lateness_us"] or {}
            row(
                f"HIL real time {r['duration_s']:g} s: overruns",
                f"{out['hil_realtime_overrun_pct']:.3f} %",
                "hil_realtime_overrun_pct",
            )
            row(
                "  tick lateness",
                f"p50 {lat.get('p50', 0):.1f} us, p99 {lat.get('p99', 0):.1f} us, "
                f"max {lat.get('max', 0) / 1e3:.2f} ms",
                "hil_realtime_lateness_us",
            )
            rtt = out["hil_round_trip_ms"] or {}
            if rtt.get("p50") is not None:
                row(
                    "  HIL_SENSOR -> HIL_ACTUATOR_CONTROLS",
                    f"p50 {rtt['p50']:.2f} ms, p99 {rtt['p99']:.2f} ms",
                    "hil_round_trip_ms",
                )
            got = (r.get("realtime") or {}).get("rt")
            if got is not None:
                row("  scheduling", _describe_rt(got))
            took = (r.get("realtime") or {}).get("machine") or {}
            if took.get("steal_ms") is not None or took.get("run_delay_ms") is not None:
                row("  the machine took", _describe_machine(took))
            load_row(r)
        ls = out["hil_lockstep_tcp"]
        if "error" in ls:
            row("HIL lockstep", ls["error"])
        else:
            row(
                "HIL lockstep over TCP",
                f"{out['hil_lockstep_steps_per_s']:.0f} steps/s",
                "hil_lockstep_steps_per_s",
            )
            cpu = out.get("hil_lockstep_cpu_us_per_exchange") or {}
            if cpu.get("simulator") is not None:
                fc = cpu.get("mock_fc")
                row(
                    "  CPU per exchange (4 ticks)",
                    f"simulator {cpu['simulator']:.0f} us, mock FC "
                    + ("?" if fc is None else f"{fc:.0f} us"),
                )
            load_row(ls)
    if "fc_campaign" in out:
        fc = out["fc_campaign"]
        row(
            f"FC campaign, canard ({fc['flights']} flights, {fc['slots']} slots)",
            f"{out['fc_campaign_flights_per_min_per_core']:.1f} flights/min/core "
            f"({fc['cpu_s_per_flight']:.1f} s CPU a flight)",
            "fc_campaign_flights_per_min_per_core",
        )
        row(
            "  wall clock",
            f"{fc['wall_s']:.1f} s, {fc['flights_per_min_wall_per_slot']:.1f} flights/min/slot",
        )
        load_row(fc)
    if "can_command_to_status_us" in out:
        c = out["can_command_to_status_us"]
        if c.get("p50") is not None:
            row(
                "CAN ArrayCommand -> Status (virtual bus)",
                f"p50 {c['p50'] / 1e3:.2f} ms, p99 {c['p99'] / 1e3:.2f} ms",
            )
        row("  CAN frames", f"{out['can_frames_per_s']:.0f} /s")
    missed = [k for k, v in a.items() if not v["met"]]
    lines.append("every aim met" if not missed else f"aims not met: {', '.join(missed)}")
    return "\n".join(lines)


def _describe_rt(got: dict) -> str:
    parts = []
    if got.get("sched_fifo_priority") is not None:
        parts.append(f"SCHED_FIFO {got['sched_fifo_priority']}")
    if got.get("memory_locked"):
        parts.append("memory locked")
    if got.get("cpu") is not None:
        parts.append(f"CPU {got['cpu']}")
    return ", ".join(parts) or "normal (not permitted)"


def _describe_machine(took: dict) -> str:
    parts = []
    if took.get("steal_ms") is not None:
        cpu = took.get("steal_cpu")
        parts.append(f"steal {took['steal_ms']:.0f} ms" + ("" if cpu is None else f" (CPU {cpu})"))
    if took.get("run_delay_ms") is not None:
        parts.append(f"run delay {took['run_delay_ms']:.1f} ms")
    if took.get("major_faults"):
        parts.append(f"{took['major_faults']} major page faults")
    return ", ".join(parts)

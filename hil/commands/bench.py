"""Measure speed against the README's aims: one RK4 step, a flight to apogee, the HIL loop
against the mock FC in another process, the bench case (real time with four CAN servos in
a third process, ``hil.commands.bench_can``), the CAN servo path."""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

from hil.commands.bench_hil import hil_loop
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
    p.add_argument(
        "--no-can",
        action="store_true",
        help="skip the CAN servo path measurement and the real-time run with CAN servos",
    )
    p.add_argument(
        "--no-can-realtime",
        action="store_true",
        help="skip only the real-time run with the mock FC and four CAN servos in other "
        "processes (the bench case)",
    )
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
        "--check",
        action="store_true",
        help="exit 1 when an aim is not met (without it bench is a measurement: exit 0)",
    )
    p.add_argument(
        "--can-duration",
        type=float,
        default=None,
        metavar="S",
        help="seconds of the CAN path measurement (default 3, 1 with --quick)",
    )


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
    # the bench case: four CAN servos on the loop too (hil.commands.bench_can)
    ("hil_can_tick_work_p99_us", "<= 350 us", lambda v: v <= 350.0),
    ("hil_can_overrun_pct", "<= 0.3 %", lambda v: v <= 0.3),
    ("hil_can_lateness_p99_us", "<= 100 us", lambda v: v <= 100.0),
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
        if not args.no_can and not args.no_can_realtime:
            from hil.commands.bench_can import figures, measure

            with tempfile.TemporaryDirectory(prefix="rocket-hil-bench-can-") as tmp:
                _progress(
                    f"HIL real time with four CAN servos, mock FC and servos in other "
                    f"processes, {d_rt:g} s ..."
                )
                can_run = measure(d_rt, tmp, rt_priority=not args.no_rt_priority)
            out.update(figures(can_run))
            out["hil_realtime_can"] = can_run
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
    return check_exit(out["aims"], args.check)


def check_exit(aim_table: dict, check: bool) -> int:
    """0 for a measurement; with ``check``, 1 (and why on stderr) when an aim is missed."""
    missed = [k for k, v in aim_table.items() if not v["met"]]
    if not check or not missed:
        return 0
    print(f"rocket-hil bench: --check: aims not met: {', '.join(missed)}", file=sys.stderr)
    return 1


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
            work = r.get("tick_work") or {}
            if work.get("ticks"):
                row("  the loop's own work a tick", _describe_work(work))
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
    if out.get("hil_realtime_can"):
        _can_rows(out["hil_realtime_can"], row)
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


def _describe_work(work: dict) -> str:
    return (
        f"p50 {work['p50_us']:.0f} us, p99 {work['p99_us']:.0f} us, mean {work['mean_us']:.0f} us"
    )


def _can_rows(c: dict, row) -> None:
    """The bench case's rows: where the servos ran, the three aims, the machine, the split."""
    where = (
        "servos in a third process, udp_multicast in a network namespace"
        if c.get("network_namespace")
        else "servos in the simulator's process, virtual bus"
    )
    if "error" in c:
        row("HIL real time, four CAN servos", c["error"])
        return
    rt = c.get("realtime") or {}
    lat = rt.get("lateness_us") or {}
    row(f"HIL real time {c['duration_s']:g} s, four CAN servos", where)
    if c.get("note"):
        row("  note", c["note"])
    row("  overruns", f"{rt.get('overrun_pct', 0):.3f} %", "hil_can_overrun_pct")
    row(
        "  tick lateness",
        f"p50 {lat.get('p50', 0):.1f} us, p99 {lat.get('p99', 0):.1f} us, "
        f"max {lat.get('max', 0) / 1e3:.2f} ms",
        "hil_can_lateness_p99_us",
    )
    work = c.get("tick_work") or {}
    if work.get("ticks"):
        row("  the loop's own work a tick", _describe_work(work), "hil_can_tick_work_p99_us")
        stages = [s for s in work.get("stages", ()) if s["mean_us"] >= 0.5]
        for k in range(0, len(stages), 3):
            row(
                "    by stage (mean us)" if k == 0 else "",
                ", ".join(f"{s['stage']} {s['mean_us']:.0f}" for s in stages[k : k + 3]),
            )
    took = rt.get("machine") or {}
    if took.get("steal_ms") is not None or took.get("run_delay_ms") is not None:
        row("  the machine took", _describe_machine(took))
    if c.get("load_average"):
        row("  load average (1, 5, 15 min)", ", ".join(f"{x:g}" for x in c["load_average"]))

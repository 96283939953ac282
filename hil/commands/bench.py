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


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="rocket file (default: the shipped high-power example)")
    p.add_argument("--steps", type=int, default=20000, help="RK4 steps to time (default 20000)")
    p.add_argument("--dt", type=float, default=0.001, help="real-time step in s (default 1 ms)")
    p.add_argument(
        "--hil-duration",
        type=float,
        default=None,
        metavar="S",
        help="seconds of each HIL measurement (default 10, 2 with --quick)",
    )
    p.add_argument("--quick", action="store_true", help="shorter HIL measurements")
    p.add_argument("--no-hil", action="store_true", help="skip the HIL loop measurements")
    p.add_argument("--no-can", action="store_true", help="skip the CAN servo path measurement")
    p.add_argument(
        "--can-duration",
        type=float,
        default=None,
        metavar="S",
        help="seconds of the CAN path measurement (default 3, 1 with --quick)",
    )


def hil_loop(path, clock: str, duration_s: float, log_dir: str) -> dict:
    """One session at 1 kHz physics / 250 Hz sensors against ``mock-fc`` in a subprocess."""
    import io
    import subprocess
    from pathlib import Path

    from hil.config import load_rocket
    from hil.session import Session, SessionOptions, open_run_log
    from links.mavlink.link import MavlinkLink

    rocket = load_rocket(path)
    opts = SessionOptions(
        clock=clock,
        rate_hz=1000.0,
        sensor_rate_hz=250.0,
        duration_s=duration_s,
        log_dir=log_dir,
        status=False,
    )
    log = open_run_log(rocket, opts)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(root))
    fc = subprocess.Popen(
        [sys.executable, "-m", "hil", "mock-fc", f"tcp:127.0.0.1:{link.conn.local_port}",
         "--arm-after", "0", "--duration", str(duration_s * 20 + 30)],
        cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        if not link.wait_for_peer(30.0):
            link.close()
            log.close({"ended": "no peer"})
            return {"error": "the mock FC did not connect"}
        s = Session(rocket, link, opts, out=io.StringIO(), log=log).run()
    finally:
        fc.terminate()
        try:
            fc.wait(5)
        except subprocess.TimeoutExpired:
            fc.kill()
    out = {
        "duration_s": duration_s,
        "rate_hz": 1000.0,
        "sensor_rate_hz": 250.0,
        "ticks": s["ticks"],
        "wall_time_s": s["wall_time_s"],
        "steps_per_s": s["ticks"] / s["wall_time_s"] if s["wall_time_s"] else None,
        "real_time_factor": s["real_time_factor"],
        "round_trip_ms": s["round_trip_ms"],
        "hil_sensor_sent": s["messages"]["hil_sensor"],
        "malformed": s["link"].get("malformed"),
    }
    if clock == "realtime":
        out["realtime"] = s["realtime"]
    return out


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


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from dynamics.flight import FREE
    from dynamics.offline import fly
    from hil.config import load_rocket
    from hil.configs_path import shipped_config
    from hil.flight_setup import build_simulation

    path = args.config or shipped_config("highpower-transonic.toml")
    rocket = load_rocket(path)
    rocket = replace(rocket, wind=replace(rocket.wind, turbulence_w20=0.0))

    # one RK4 step of the full model in powered free flight with live servos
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

    # offline flight to apogee at the default step, and a converged reference
    walls, setups = [], []
    for _ in range(5):  # the median of five whole runs, setup included
        t0 = time.perf_counter()
        sim = build_simulation(rocket)
        setups.append(time.perf_counter() - t0)
        fly(sim, until="apogee", dt=0.05, record=False)
        walls.append(time.perf_counter() - t0)
    wall, setup = statistics.median(walls), statistics.median(setups)
    apogee = sim.record.apogee_m
    ref = build_simulation(rocket)
    fly(ref, until="apogee", dt=0.001, rail_dt=0.0002, record=False)
    ref_apogee = ref.record.apogee_m
    out = {
        "machine": machine(),
        "config": str(path),
        "rk4_step_median_us": step_us,
        "rk4_step_dt_s": args.dt,
        "realtime_core_fraction_at_1khz": step_us * 1e-6 / 0.001,
        "fly_apogee_wall_s": wall,
        "fly_apogee_setup_s": setup,
        "fly_apogee_m": apogee,
        "fly_apogee_converged_m": ref_apogee,
        "fly_apogee_error_pct": 100.0 * abs(apogee - ref_apogee) / ref_apogee,
    }
    if not args.no_hil:
        import tempfile

        d = args.hil_duration or (2.0 if args.quick else 10.0)
        with tempfile.TemporaryDirectory(prefix="rocket-hil-bench-") as tmp:
            out["hil_realtime_1khz"] = hil_loop(path, "realtime", d, tmp)
            out["hil_lockstep_tcp"] = hil_loop(path, "lockstep", d, tmp)
        rt = out["hil_realtime_1khz"].get("realtime") or {}
        out["hil_realtime_lateness_us"] = rt.get("lateness_us")
        out["hil_realtime_overrun_pct"] = rt.get("overrun_pct")
        out["hil_lockstep_steps_per_s"] = out["hil_lockstep_tcp"].get("steps_per_s")
        out["hil_round_trip_ms"] = out["hil_realtime_1khz"].get("round_trip_ms")
        out["hil_lockstep_round_trip_ms"] = out["hil_lockstep_tcp"].get("round_trip_ms")
    if not args.no_can:
        out["can_path"] = can_path(args.can_duration or (1.0 if args.quick else 3.0))
        out["can_command_to_status_us"] = out["can_path"]["can_command_to_status_us"]
        out["can_frames_per_s"] = out["can_path"]["frames_per_s"]
    json.dump(out, sys.stdout, indent=2)
    print()
    return 0

"""The bench's HIL sessions: the loop against the mock FC in a second process (real time
or lockstep), optionally with CAN servos on the loop (in process, or in a third process)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path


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
    can_url: str | None = None,
    host_mock_servos: bool = False,
) -> dict:
    """One session at 1 kHz physics / 250 Hz sensors against ``mock-fc`` in a subprocess.

    ``can_url``: the rocket file's CAN servos on that bus in ``sim-drives`` (the mock FC
    reads its fin map from the same file); their loopback nodes run in this process
    (``host_mock_servos``, a ``virtual:`` bus) or as ``rocket-hil mock-servos`` in a third
    process (given SCHED_FIFO below the simulator's, as the mock FC is).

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
    fc_map = ["--config", str(path)] if can_url else []
    fc = subprocess.Popen(
        [sys.executable, *prof_args, "-m", "hil", "mock-fc",
         f"tcp:127.0.0.1:{link.conn.local_port}", *fc_map,
         "--arm-after", "0", "--telemetry-hz", "0", "--duration", str(duration_s * 20 + 30)],
        cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    helpers = [fc]
    servo_proc = None
    if can_url and not host_mock_servos:
        servo_proc = subprocess.Popen(
            [sys.executable, "-m", "hil", "mock-servos", "--can", can_url,
             "--config", str(path), "--duration", str(duration_s * 20 + 30)],
            cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        helpers.append(servo_proc)
    fc_cpu = None
    fc_priority = None
    if clock == "realtime" and rt_priority:
        # the mock FC stands in for a flight computer with a processor of its own: it gets
        # real-time scheduling too (below the simulator's), as the README advises for a
        # flight computer process (chrt), so the round trip measures the link, not the queue;
        # the servo nodes likewise
        from hil.session.pacing import RT_PRIORITY

        for proc in helpers:
            try:
                os.sched_setscheduler(proc.pid, os.SCHED_FIFO, os.sched_param(RT_PRIORITY - 5))
                fc_priority = RT_PRIORITY - 5
            except (OSError, AttributeError):
                pass
    servos = None
    try:
        if not link.wait_for_peer(30.0):
            link.close()
            log.close({"ended": "no peer"})
            return {"error": "the mock FC did not connect"}
        if can_url:
            servos = _can_servos(rocket, can_url, host_mock_servos, log)
            if not host_mock_servos and not _servos_heard(servos.bus, 30.0):
                servos.close()
                link.close()
                log.close({"ended": "no servos"})
                return {"error": f"the mock servos did not answer on {can_url}"}
        session = Session(rocket, link, opts, servos=servos, out=io.StringIO(), log=log)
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
        if servos is not None:
            servos.close()  # idempotent: the session closed it unless it never ran
        if profile_dir is not None:
            try:  # the mock FC ends with the session: let it write its profile
                fc.wait(10)
            except subprocess.TimeoutExpired:
                pass
        for proc in helpers:
            proc.terminate()
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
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
    out["tick_work"] = s.get("tick_work")
    if can_url:
        can = s.get("can") or {}
        out["can"] = {
            "url": can_url,
            "mock_servos_in_process": host_mock_servos,
            "frames_sent": can.get("frames_sent"),
            "frames_received": can.get("frames_received"),
            "health_events": len(can.get("health_events") or ()),
            "faulted": can.get("faulted"),
            "sent_after_tick": can.get("sent_after_tick"),
        }
    if clock == "realtime":
        out["realtime"] = s["realtime"]
    return out


def _servos_heard(bus, timeout_s: float) -> bool:
    """Wait until the servo nodes' process is on the bus (its first frame, dropped)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=0.05)
        if msg is not None and msg.is_rx and msg.arbitration_id & 0x7F != 0:
            return True
    return False


def _can_servos(rocket, url: str, host_mocks: bool, log):
    """The rocket file's CAN servos on ``url`` (sim-drives), their capture in the run log."""
    from types import SimpleNamespace

    from hil.session.can_servos import CanServos, can_config

    args = SimpleNamespace(can=url, can_mode="sim-drives", mock_servos=host_mocks)
    cfg = can_config(rocket, args)
    return CanServos(
        cfg,
        rocket.airframe,
        rocket.servo,
        rocket.servo_map(),
        time.monotonic,
        log.path("can.log"),
        host_mocks=host_mocks,
    )


def _load() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (None where the platform has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None

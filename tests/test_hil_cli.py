"""`rocket-hil run` against `rocket-hil mock-fc` in separate processes over 127.0.0.1 TCP
(lockstep, realtime, SIGKILL mid-flight), and a session on a pseudo-terminal standing in
for the USB serial port of a board that reboots mid-flight.
"""

import io
import json
import os
import select
import signal
import threading
import time
from pathlib import Path

import numpy as np

from hil.config import load_rocket
from hil.runs import read_state
from hil.session.session import Session, SessionOptions, open_run_log
from links.mavlink.link import MavlinkLink
from links.mavlink.wire import mavlink, new_codec
from tests.hil_helpers import cli, events, free_port, rocket_copy, tlog_messages

MOCK = ("--canard", "--drogue-channel", "8", "--arm-after", "0.5")


def _run_against_mock(tmp_path, clock, duration, extra=(), config="configs/canard-controlled.toml"):
    port = free_port()
    run = cli(
        "run", str(config), "--fc", f"tcpin:127.0.0.1:{port}",
        "--clock", clock, "--duration", str(duration), "--log", str(tmp_path),
        "--launch-on", "arm", "--json", "--quiet", "--wait-peer", "20", *extra,
    )  # fmt: skip
    # lockstep: the mock answers once before its HEARTBEAT, so the run waits for every
    # answer from its first HIL_SENSOR on (it free-wheels until a first answer otherwise,
    # as far as the FC process's start lets it)
    announce = ("--announce-lockstep",) if clock == "lockstep" else ()
    fc = cli("mock-fc", f"tcp:127.0.0.1:{port}", *MOCK, *announce, "--duration", "40")
    try:
        out, err = run.communicate(timeout=60)
    finally:
        fc.kill()
        fc.communicate(timeout=10)
    assert run.returncode == 0, err
    summary = json.loads(out)
    summary["_stderr"] = err
    return summary


def test_run_against_mock_fc_lockstep(tmp_path):
    s = _run_against_mock(tmp_path, "lockstep", 3.0)
    assert s["ended"] == "completed" and s["sim_time_s"] == 3.0
    assert s["link"]["fc_lockstep_seen"]
    # the mock arms 0.5 s into its clock, which in lockstep is the sensor time: the answer
    # to the HIL_SENSOR of tick 502 (the first goes out at tick 2, with the IMU's first
    # sample) says so, and the launch is on the next tick (the session waits for every
    # answer: the mock announced its lockstep before its HEARTBEAT)
    assert abs(s["t_launch_s"] - 0.503) < 1e-9, s["t_launch_s"]
    # lockstep: 3 s of 250 Hz sensors, each answered once
    assert s["messages"]["hil_sensor"] == 750
    assert s["messages"]["hil_actuator_controls"] >= s["messages"]["hil_sensor"] - 1


def test_spinning_for_the_lockstep_answer_flies_the_same_states(tmp_path):
    # each process here runs one thread, so the simulator polls for every answer without
    # sleeping for [hil] lockstep_spin_s (2 ms by default) before it blocks. How it waits
    # must not change what it flies: the same run with the spin turned off logs the same
    # states, tick for tick, from the launch on (launched when the mock FC arms, 0.5 s of
    # its clock, which lockstep ties to the simulator's)
    off = rocket_copy(tmp_path, "canard-controlled.toml", "[hil]\nlockstep_spin_s = 0.0\n")
    spun = _run_against_mock(tmp_path / "spun", "lockstep", 2.0)
    slept = _run_against_mock(tmp_path / "slept", "lockstep", 2.0, config=off)
    assert slept["link"]["lockstep_answers_spun"] == 0
    assert 0 <= spun["link"]["lockstep_answers_spun"] <= spun["messages"]["hil_actuator_controls"]
    assert spun["t_launch_s"] == slept["t_launch_s"] is not None
    (run_a,) = [d for d in (tmp_path / "spun").iterdir() if d.is_dir()]
    (run_b,) = [d for d in (tmp_path / "slept").iterdir() if d.is_dir()]
    cols, a = read_state(run_a)
    cols_b, b = read_state(run_b)
    assert cols == cols_b and a.shape == b.shape == (2000, len(cols))
    first = int(np.argmax(a[:, cols.index("launched")] > 0.5))
    assert first > 0 and b[first - 1, cols.index("launched")] == 0.0
    for i, c in enumerate(cols):
        if c != "mono_s":  # the machine's clock
            assert np.array_equal(a[first:, i], b[first:, i]), c


def test_run_against_mock_fc_realtime(tmp_path):
    s = _run_against_mock(tmp_path, "realtime", 2.0)
    assert s["ended"] == "completed"
    rt = s["realtime"]
    assert rt["ticks"] == 2000 and s["messages"]["hil_sensor"] == 500
    # how late the ticks were is the machine's business (test_pacing checks the pacer on a
    # stepped clock; `bench` measures the real-time factor); here: the figures are
    # consistent, and the verdict is the README's rule (at most 1 % overruns, p99 <= 1 ms)
    lat = rt["lateness_us"]
    assert 0.0 <= lat["p50"] <= lat["p90"] <= lat["p99"] <= lat["max"]
    assert 0 <= rt["stalls"] <= rt["overruns"] <= rt["ticks"]
    assert s["realtime_held"] == (rt["overrun_pct"] <= 1.0 and lat["p99"] <= 1000.0)
    rtt = s["round_trip_ms"]
    assert 1 <= rtt["n"] <= s["messages"]["hil_actuator_controls"]
    assert 0.0 < rtt["min"] <= rtt["p50"] <= rtt["p99"]
    # real-time scheduling asked for by default: what was got is said at the start (one
    # line) and kept in the summary, whether this machine permits it or not
    got = rt["rt"]
    assert set(got) == {"sched_fifo_priority", "memory_locked", "cpu", "refused"}
    lines = [ln for ln in s["_stderr"].splitlines() if "real time: " in ln]
    assert len(lines) == 1
    if got["sched_fifo_priority"] is not None:
        assert f"SCHED_FIFO priority {got['sched_fifo_priority']}" in lines[0]
    else:
        assert "not permitted: SCHED_FIFO" in lines[0]


def test_no_rt_priority_leaves_the_scheduling_alone(tmp_path):
    s = _run_against_mock(tmp_path, "realtime", 0.5, extra=("--no-rt-priority",))
    assert s["ended"] == "completed" and s["realtime"]["ticks"] == 500
    assert s["realtime"]["rt"] is None
    assert "real time: " not in s["_stderr"]


def test_sigkill_at_20s_leaves_logs_readable_to_19s(tmp_path):
    port = free_port()
    run = cli(
        "run", "configs/canard-controlled.toml", "--fc", f"tcpin:127.0.0.1:{port}",
        "--clock", "lockstep", "--duration", "60", "--log", str(tmp_path),
        "--launch-on", "arm", "--quiet", "--wait-peer", "20",
    )  # fmt: skip
    fc = cli("mock-fc", f"tcp:127.0.0.1:{port}", *MOCK, "--duration", "60")
    try:
        deadline = time.monotonic() + 60
        run_dir = None
        while time.monotonic() < deadline:
            dirs = [d for d in Path(tmp_path).iterdir() if d.is_dir()]
            if dirs and (dirs[0] / "state.json").exists():
                run_dir = dirs[0]
                ncols = len(json.loads((run_dir / "state.json").read_text())["columns"])
                rows = (run_dir / "state.f64").stat().st_size // (8 * ncols)
                if rows > 20000:  # tick 20000 = 20 s of sim time at 1 kHz
                    break
            time.sleep(0.01)
        run.send_signal(signal.SIGKILL)
        run.communicate(timeout=10)
    finally:
        fc.kill()
        fc.communicate(timeout=10)
        if run.poll() is None:
            run.kill()
    assert run.returncode == -signal.SIGKILL
    assert not (run_dir / "summary.json").exists()
    cols, data = read_state(run_dir)
    assert data[-1, cols.index("t_s")] >= 19.0
    ev = events(run_dir)  # every line parses
    assert ev[0]["event"] == "time_base"
    base = ev[0]["time_base_us"]
    sens = tlog_messages(run_dir / "telemetry.tlog", ["HIL_SENSOR"])
    assert (sens[-1].time_usec - base) * 1e-6 >= 19.0


class Board:
    """PX4's end of the USB serial line: a pty master behind a stable symlink."""

    def __init__(self, path):
        self.path = path
        self.codec = new_codec(1, 1)
        self.parser = new_codec(1, 1)
        self.master, slave = os.openpty()
        name = os.ttyname(slave)
        os.close(slave)
        os.symlink(name, path)

    def send(self, msg):
        os.write(self.master, msg.pack(self.codec))
        self.codec.seq = (self.codec.seq + 1) & 0xFF

    def unplug(self):
        os.close(self.master)
        os.unlink(self.path)


REBOOT_AFTER_US = 1_000_000  # the board reboots on the first HIL_SENSOR 1 s after the first


def test_pty_serial_board_reboots_mid_flight_time_never_goes_back(tmp_path):
    dev = str(tmp_path / "ttyACM-fc")
    boards = [Board(dev)]
    seen = []
    before = []  # the time_usec the board answered before it rebooted
    stop = threading.Event()
    links = []

    def px4():
        # answers each HIL_SENSOR (no lockstep flag on hardware) and each HEARTBEAT, armed;
        # reboots on the first HIL_SENSOR 1 s of sim time after the first one: the device
        # goes, and comes back under the same name once the link has seen it go. Events,
        # not wall-time windows: what happens does not depend on the machine's speed
        rebooted = False
        while not stop.is_set():
            b = boards[-1]
            r, _, _ = select.select([b.master], [], [], 0.01)
            if not r:
                continue
            try:
                data = os.read(b.master, 65536)
            except OSError:
                continue
            for m in b.parser.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT":
                    b.send(mavlink.MAVLink_heartbeat_message(2, 12, 128 | 32, 0, 4, 3))
                if m.get_type() != "HIL_SENSOR":
                    continue
                if not rebooted and seen and m.time_usec - seen[0] >= REBOOT_AFTER_US:
                    rebooted = True
                    before.extend(seen)
                    b.unplug()
                    while links and links[0].conn.disconnects == 0 and not stop.is_set():
                        time.sleep(0.002)  # until the link has noticed
                    boards.append(Board(dev))
                    break  # the rest of what was read went to the old board
                seen.append(m.time_usec)
                b.send(mavlink.MAVLink_hil_actuator_controls_message(
                    m.time_usec, [0.0] * 16, 128, 0))  # fmt: skip

    th = threading.Thread(target=px4, daemon=True)
    th.start()
    try:
        rocket = load_rocket(rocket_copy(tmp_path, "canard-controlled.toml"))
        opts = SessionOptions(
            clock="realtime",
            duration_s=3.0,
            log_dir=str(tmp_path / "runs"),
            hardware=True,
            status=False,
        )
        log = open_run_log(rocket, opts)
        link = MavlinkLink(
            f"{dev},921600", tlog_path=str(log.path("telemetry.tlog")), retry_interval_s=0.05
        )
        links.append(link)
        assert link.conn._serial.baudrate == 921600
        assert link.wait_for_peer(3.0)
        summary = Session(rocket, link, opts, out=io.StringIO(), log=log).run()
    finally:
        stop.set()
        th.join(5)
        os.close(boards[-1].master)
    assert summary["ended"] == "completed" and summary["t_launch_s"] == 0.0
    lk = summary["link"]
    assert lk["disconnects"] == 1 and lk["reconnects"] == 1
    # the run kept its clock while the device was gone: 3 s of sim, 250 HIL_SENSOR a second
    assert summary["sim_time_s"] == 3.0 and summary["messages"]["hil_sensor"] == 750
    sent = [m.time_usec for m in tlog_messages(log.dir / "telemetry.tlog", ["HIL_SENSOR"])]
    base = events(log.dir)[0]["time_base_us"]
    # before the reboot the board got every HIL_SENSOR sent, from the run's first on
    assert before and before == sent[: len(before)] and before[0] >= base
    assert before[-1] - before[0] < REBOOT_AFTER_US
    # after it, more of them, each later than any before: time never goes back
    after = seen[len(before) :]
    assert after and after[0] > before[-1] and set(after) <= set(sent)
    assert np.all(np.diff(np.array(seen, dtype=np.int64)) > 0)
    names = [e["event"] for e in events(log.dir)]
    assert "launch" in names

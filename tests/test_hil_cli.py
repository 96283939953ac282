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
from hil.run_log import read_state
from hil.session import Session, SessionOptions, open_run_log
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
    fc = cli("mock-fc", f"tcp:127.0.0.1:{port}", *MOCK, "--duration", "40")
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
    assert s["link"]["fc_lockstep_seen"] and s["t_launch_s"] is not None
    # lockstep: one answer per HIL_SENSOR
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
    assert rt["ticks"] == 2000 and "p99" in rt["lateness_us"] and "overruns" in rt
    assert s["messages"]["hil_sensor"] == 500
    assert s["round_trip_ms"]["n"] > 100
    assert 0.5 < s["real_time_factor"] < 1.1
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


def test_pty_serial_board_reboots_mid_flight_time_never_goes_back(tmp_path):
    dev = str(tmp_path / "ttyACM-fc")
    boards = [Board(dev)]
    seen = []
    stop = threading.Event()

    def px4():
        # answers each HIL_SENSOR (no lockstep flag on hardware), HEARTBEAT at 1 Hz,
        # armed; reboots (device gone 0.4 s, back under the same name) after 1.2 s
        t0 = time.monotonic()
        next_hb = 0.0
        rebooted = False
        while not stop.is_set():
            b = boards[-1]
            now = time.monotonic() - t0
            if not rebooted and now > 1.2:
                rebooted = True
                b.unplug()
                time.sleep(0.4)
                boards.append(Board(dev))
                continue
            if now >= next_hb:
                next_hb = now + 1.0
                b.send(mavlink.MAVLink_heartbeat_message(2, 12, 128 | 32, 0, 4, 3))
            r, _, _ = select.select([b.master], [], [], 0.01)
            if not r:
                continue
            try:
                data = os.read(b.master, 65536)
            except OSError:
                continue
            for m in b.parser.parse_buffer(data) or []:
                if m.get_type() == "HIL_SENSOR":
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
    t = np.array(seen, dtype=np.int64)
    assert len(t) > 400 and np.all(np.diff(t) > 0)
    before = [x for x in seen if x < t[0] + 1_100_000]
    after = [x for x in seen if x > t[0] + 1_800_000]
    assert before and after  # traffic on both sides of the reboot
    # while the device was gone the run kept real time: 3 s of sim in about 3 s
    assert summary["sim_time_s"] == 3.0
    names = [e["event"] for e in events(log.dir)]
    assert "launch" in names

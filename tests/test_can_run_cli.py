"""The CAN servo path from the command line: Ctrl-C, the socketcan error, replaying the
capture, mock-servos / servo-check with a rocket file, and the bench's CAN figures."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import pytest

from hil.cli import main
from hil.commands.bench import can_path
from links.can import codec
from links.can.config import CanConfig, CanServo
from links.can.servo_link import CanServoLink
from tests.hil_helpers import CONFIGS, ROOT, cli, free_port
from tests.test_can_run import array_commands

DEG = math.pi / 180.0
CANARDS = str(CONFIGS / "canard-controlled.toml")


@pytest.fixture(scope="module")
def interrupted_run(tmp_path_factory):
    """A lockstep run with mock servos, interrupted by SIGINT mid-flight: (rc, stderr, dir)."""
    log_dir = tmp_path_factory.mktemp("runs")
    port = free_port()
    run = cli(
        "run", CANARDS, "--fc", f"tcpin:127.0.0.1:{port}", "--clock", "lockstep",
        "--duration", "60", "--launch-on", "arm", "--can", "virtual:sigint",
        "--can-mode", "sim-drives", "--mock-servos", "--log", str(log_dir), "--quiet",
    )  # fmt: skip
    fc = cli(
        "mock-fc", f"tcp:127.0.0.1:{port}", "--fins", "0:0,1:90,2:180,3:270", "--canard",
        "--kp", "0.02", "--arm-after", "0.5", "--duration", "120",
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30.0
        state = None
        while time.monotonic() < deadline and run.poll() is None:
            found = list(log_dir.glob("*/state.f64"))
            if found and found[0].stat().st_size > 8 * 60 * 2500:  # > ~2.5 s of rows
                state = found[0]
                break
            time.sleep(0.05)
        assert state is not None, run.stderr.read() if run.poll() is not None else "slow"
        run.send_signal(signal.SIGINT)
        _, err = run.communicate(timeout=30)
    finally:
        for p in (run, fc):
            if p.poll() is None:
                p.kill()
            p.communicate(timeout=10)
    return run.returncode, err, state.parent


def test_ctrl_c_leaves_neutral_as_the_last_array_command_in_the_capture(interrupted_run):
    rc, err, run_dir = interrupted_run
    assert rc == 130, err
    assert "Traceback" not in err
    cmds = array_commands(run_dir / "can.log")
    ours = [(t, tr) for t, tr in cmds if tr.source_node_id == 100]
    assert len(ours) > 100
    assert any(c.command_value != 0.0 for _, tr in ours[:-1] for c in tr.payload.commands)
    t_last, last = ours[-1]
    assert [(c.actuator_id, c.command_value) for c in last.payload.commands] == [
        (0, 0.0),
        (1, 0.0),
        (2, 0.0),
        (3, 0.0),
    ]
    # stamped on the machine's monotonic clock (the tlog's base), after every tick's frame,
    # and inside the run as its state log's mono_s column saw it
    from hil.runs import read_state

    stamps = [m.timestamp for m in can.LogReader(str(run_dir / "can.log"))]
    assert t_last >= max(stamps[:-3])
    cols, rows = read_state(run_dir)
    mono = rows[:, cols.index("mono_s")]
    assert mono[0] - 1.0 < stamps[0] and t_last < mono[-1] + 5.0
    import json

    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["ended"] == "interrupted"


def test_the_capture_replays_in_process_and_with_can_player(interrupted_run, tmp_path):
    _, _, run_dir = interrupted_run
    path = run_dir / "can.log"
    frames = list(can.LogReader(str(path)))[:3000]
    want = [
        tuple(c.command_value for c in tr.payload.commands)
        for t, tr in array_commands(path)
        if t <= frames[-1].timestamp
    ]
    short = tmp_path / "short.log"
    with can.Logger(str(short)) as w:
        for m in frames:
            w.on_message_received(m)
    tx = can.Bus(interface="virtual", channel="replay_test")
    rx = can.Bus(interface="virtual", channel="replay_test")
    try:
        for m in can.MessageSync(can.LogReader(str(short)), timestamps=False, gap=0.0):
            tx.send(m)
        dec = codec.Decoder()
        got = []
        while (m := rx.recv(timeout=0.2)) is not None:
            d = dec.feed(m)
            if isinstance(d, codec.ArrayCommandMsg):
                got.append(tuple(c.value for c in d.commands))
    finally:
        tx.shutdown()
        rx.shutdown()
    assert len(want) > 50
    # the last transfer of the cut may be incomplete in the cut file
    assert got == want[: len(got)] and len(got) >= len(want) - 1
    done = subprocess.run(
        [sys.executable, "-m", "can.player", "-i", "virtual", "-c", "x",
         "--ignore-timestamps", str(short)],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr


def _refused_before_waiting_for_the_fc(tmp_path, *can_args: str) -> str:
    """stderr of a ``run`` with ``can_args`` that must end with exit 2, no traceback, and
    before it waits for a flight computer."""
    p = cli(
        "run", CANARDS, "--fc", f"tcpin:127.0.0.1:{free_port()}", *can_args,
        "--log", str(tmp_path), "--wait-peer", "30",
    )  # fmt: skip
    _, err = p.communicate(timeout=60)
    assert p.returncode == 2, err
    assert "Traceback" not in err
    assert "waiting for the flight controller" not in err
    return err


def test_socketcan_missing_exits_2_before_waiting_for_the_fc(tmp_path):
    err = _refused_before_waiting_for_the_fc(
        tmp_path, "--can", "socketcan:can0", "--can-mode", "sim-drives"
    )
    assert "socketcan" in err and "can0" in err and "virtual:" in err


def test_can_bus_given_for_a_rocket_with_simulated_servos_asks_for_the_bench_mode(tmp_path):
    # canard-controlled.toml says [can] mode = "simulated": a --can bus alone is not
    # silently ignored, and the error comes before any wait for the flight computer
    err = _refused_before_waiting_for_the_fc(tmp_path, "--can", "virtual:asks")
    assert "--can virtual:asks" in err and '"simulated"' in err and "--can-mode" in err


def test_abort_policy_from_the_command_line_exits_nonzero_with_summary_and_neutral(tmp_path):
    # a tracking limit no real servo meets (0.01 deg for 5 ms): the lagging mock servos
    # fault as soon as the FC moves the canards, and abort ends the run
    text = (CONFIGS / "canard-controlled.toml").read_text()
    text = text.replace('on_fault = "hold-last"', 'on_fault = "abort"\ntracking_error_deg = 0.01'
                        "\ntracking_timeout_s = 0.005")  # fmt: skip
    text = text.replace('"motors/rh-k600.eng"', f'"{CONFIGS / "motors/rh-k600.eng"}"')
    rocket = tmp_path / "abort.toml"
    rocket.write_text(text)
    port = free_port()
    run = cli(
        "run", str(rocket), "--fc", f"tcpin:127.0.0.1:{port}", "--clock", "lockstep",
        "--duration", "20", "--can", "virtual:abort_cli", "--can-mode", "sim-drives",
        "--mock-servos", "--log", str(tmp_path / "runs"), "--quiet",
    )  # fmt: skip
    fc = cli(
        "mock-fc", f"tcp:127.0.0.1:{port}", "--fins", "0:0,1:90,2:180,3:270", "--canard",
        "--kp", "0.02", "--kq", "0.3", "--arm-after", "0", "--duration", "60",
    )  # fmt: skip
    try:
        _, err = run.communicate(timeout=60)
    finally:
        if fc.poll() is None:
            fc.terminate()
        fc.communicate(timeout=10)
    assert run.returncode == 1, err
    assert "Traceback" not in err and "abort" in err and "tracking" in err
    run_dir = next((tmp_path / "runs").glob("*/"))
    import json

    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["ended"].startswith("error: ServoAbort")
    assert any(e["kind"] == "tracking" for e in summary["can"]["health_events"])
    last = array_commands(run_dir / "can.log")[-1][1]
    assert [c.command_value for c in last.payload.commands] == [0.0] * 4


def test_servo_check_with_the_rocket_file_and_mock(capsys):
    rc = main(["servo-check", "--config", CANARDS, "--can", "virtual:sc_cli", "--with-mock",
               "--dwell", "0.4"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0, out
    for i, node in enumerate(range(21, 25)):
        rows = [ln for ln in out.splitlines() if ln.startswith(f"canards[{i}]")]
        assert len(rows) == 3 and all(f"{node}:{i}" in r and r.endswith("ok") for r in rows)
    assert "all servos follow" in out


def test_mock_servos_serves_the_rocket_files_servos(capsys):
    # the command, in real time: it serves the rocket file's four servos, each of which
    # answers a command with its Status (waited for, not timed)
    channel = "mock_servos_cli"
    rc = {}
    cmd = ["mock-servos", "--can", f"virtual:{channel}", "--config", CANARDS,
           "--duration", "1.0"]  # fmt: skip
    th = threading.Thread(target=lambda: rc.setdefault("rc", main(cmd)))
    th.start()
    servos = tuple(CanServo("canards", i, 21 + i, i) for i in range(4))
    cfg = CanConfig(interface="virtual", channel=channel, servos=servos)
    bus = can.Bus(interface="virtual", channel=channel)
    t0 = time.monotonic()
    link = CanServoLink(cfg, bus, lambda: time.monotonic() - t0)
    goal = [5.0 * DEG, -5.0 * DEG, 2.0 * DEG, 0.0]
    readings = ()
    try:
        deadline = t0 + 5.0  # a timeout only
        while time.monotonic() < deadline and th.is_alive():
            t = time.monotonic() - t0
            link.command(t, goal)
            readings = link.poll(t)
            if all(r.source == "measured" for r in readings):
                break
            time.sleep(0.002)
    finally:
        link.close()
        bus.shutdown()
        th.join(5)
    assert [r.source for r in readings] == ["measured"] * 4
    assert rc.get("rc") == 0
    out = capsys.readouterr().out
    assert "serving 21:0, 22:1, 23:2, 24:3" in out


def test_mock_servos_of_the_rocket_file_settle_on_their_command_in_stepped_time():
    # the servos the command builds from the rocket file (servo_set), stepped 1 ms at a
    # time on a sim clock with the link on the same clock: after 1.2 s of that clock
    # each sits on its command to within the rocket file's [servo] deadband (0.1 deg)
    # and backlash (0.2 deg), whatever the machine's speed
    import argparse

    from hil.commands.mock_servos import servo_set
    from links.mocks.mock_servos import MockServoNodes

    args = argparse.Namespace(
        config=CANARDS, can="virtual:mock_servos_stepped", servo=None, motor=None
    )
    args.max_deflection = None
    url, servos, params, _full = servo_set(args)
    assert [(s.node_id, s.actuator_id) for s in servos] == [(21, 0), (22, 1), (23, 2), (24, 3)]
    channel = url.split(":", 1)[1]
    node_bus = can.Bus(interface="virtual", channel=channel)
    bus = can.Bus(interface="virtual", channel=channel)
    clock = {"t": 0.0}
    mock = MockServoNodes(node_bus, [(s.node_id, s.actuator_id, params) for s in servos])
    cfg = CanConfig(interface="virtual", channel=channel, servos=servos)
    link = CanServoLink(cfg, bus, lambda: clock["t"])
    goal = [5.0 * DEG, -5.0 * DEG, 2.0 * DEG, 0.0]
    try:
        for k in range(1, 1201):
            t = clock["t"] = k * 1e-3
            link.command(t, goal)
            mock.step(t)
            readings = link.poll(t)
    finally:
        link.close()
        bus.shutdown()
        node_bus.shutdown()
    for r, g in zip(readings, goal, strict=True):
        assert r.source == "measured"
        assert r.deflection == pytest.approx(g, abs=0.35 * DEG)


def test_bench_reports_the_can_path():
    # how fast is the machine's; what the figures must say whatever it is
    out = can_path(0.3)
    assert (out["servos"], out["command_rate_hz"], out["status_rate_hz"]) == (4, 100.0, 1000.0)
    k = out["commands"]
    assert k >= 1 and out["duration_s"] >= 0.3
    for key in ("can_command_to_status_us", "can_command_to_applied_us"):
        pct = out[key]
        assert set(pct) == {"p50", "p99", "n"} and 1 <= pct["n"] <= k
        assert 0.0 < pct["p50"] <= pct["p99"]
    # each command period sends one ArrayCommand of four servos: 3 frames
    # (links.can.codec); received are the mock's Status and NodeStatus frames
    sent = out["frames_sent_per_s"] * out["duration_s"]
    assert sent >= 3 * k - 1e-6
    assert out["frames_per_s"] == pytest.approx(
        out["frames_sent_per_s"] + out["frames_received_per_s"], rel=1e-12
    )


def test_bench_cli_has_the_can_keys(capsys):
    import json

    rc = main(
        ["bench", "--json", "--no-hil", "--no-fc-campaign", "--no-can-realtime", "--steps",
         "200", "--quick", "--can-duration", "0.3"]
    )  # fmt: skip
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    status = out["can_command_to_status_us"]
    assert 1 <= status["n"] and 0.0 < status["p50"] <= status["p99"]
    path = out["can_path"]  # the rest of can_path's figures
    assert path["servos"] == 4 and path["duration_s"] >= 0.3
    assert out["can_frames_per_s"] == pytest.approx(
        path["frames_sent_per_s"] + path["frames_received_per_s"], rel=1e-12
    )
    assert Path(out["config"]).name == "highpower-transonic.toml"

"""run --fc-telemetry: the flight computer's ground-station port (as PX4 SITL's UDP 18570)
recorded into the run's tlog, over real 127.0.0.1 UDP with pymavlink on both ends, and
scored from there; hostile bytes on that port are counted and never stop the run."""

import json
import math
import os
import threading
import time

import pytest

from hil.cli import main
from hil.scorecard.score import score_run
from links.mavlink.wire import mavlink, mavutil
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import CONFIGS, fly_session, free_port, rocket_copy, tlog_messages

ALT_M = 12.5  # the sender's altitude: the rocket sits on the pad (truth 0 m)
ARM_S = 2.0
MARK_USEC = 987_654_321  # the time_usec of the one HIL_ACTUATOR_CONTROLS the port sends
WARNING = "Failsafe: a warning on the ground-station port"


class GroundStationPort:
    """A PX4-like ground-station port on udpin: silent until a ground station's
    HEARTBEAT arrives, then it streams to that address (LOCAL_POSITION_NED at 50 Hz), with
    one STATUSTEXT warning, one HIL frame, one NaN altitude and junk datagrams mixed in."""

    def __init__(self, port: int) -> None:
        self.mav = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=1, source_component=1
        )
        self.stop = threading.Event()
        self.gcs_heartbeats = 0
        self.sent_lpos = 0
        self.junk = 0
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        t0 = time.monotonic()
        n = 0
        while not self.stop.is_set():
            m = self.mav.recv_match(blocking=True, timeout=0.02)
            if m is not None and m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 255:
                self.gcs_heartbeats += 1
            if not self.gcs_heartbeats:
                continue
            n += 1
            ms = int((time.monotonic() - t0) * 1000)
            self.mav.mav.local_position_ned_send(ms, 0.0, 0.0, -ALT_M, 0.0, 0.0, 0.0)
            self.sent_lpos += 1
            if n == 5:
                self.mav.mav.statustext_send(mavlink.MAV_SEVERITY_WARNING, WARNING.encode())
                self.mav.mav.hil_actuator_controls_send(MARK_USEC, [0.7] * 16, 0, 0)
                self.mav.mav.local_position_ned_send(ms, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0)
            if n % 10 == 0:
                # junk: random bytes, a false start marker, a truncated frame
                self.mav.write(os.urandom(64) + b"\xfd\x09\x00")
                self.junk += 1

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        self.mav.close()


@pytest.fixture(scope="module")
def tapped_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tap")
    port = free_port()
    gs = GroundStationPort(port)
    try:
        summary, run = fly_session(
            rocket_copy(tmp, "model-subsonic.toml"),
            tmp / "runs",
            MockFcConfig(arm_after_s=ARM_S),  # on the pad until then
            clock="realtime",
            launch_on="arm",
            duration_s=ARM_S + 0.5,
            rt_priority=False,
            link_kw={
                "telemetry_url": f"udpout:127.0.0.1:{port}",
                # next to a ground station's forwarding (nobody listens there: dropped)
                "gcs_url": f"udpout:127.0.0.1:{free_port()}",
            },
        )
    finally:
        gs.close()
    return summary, run, gs


def test_telemetry_port_recorded_in_the_tlog_and_scored(tapped_run):
    summary, run, gs = tapped_run
    assert summary["ended"] == "completed"
    assert gs.gcs_heartbeats >= 1 and gs.sent_lpos > 20
    lpos = [
        m
        for m in tlog_messages(run / "telemetry.tlog", ["LOCAL_POSITION_NED"])
        if m.get_srcSystem() == 1 and m.get_srcComponent() == 1
    ]
    assert len(lpos) > 20
    r = score_run(run).report
    assert r["time_alignment"]["method"] == "tlog_receive_time"
    pad = r["fc_altitude_error_m"]["by_phase"]["pad"]
    # the truth on the pad is 0 m, the port said 12.5 m (exact in float32; the first
    # launched tick is micrometres up); the NaN one is not a sample
    assert pad["n"] > 20
    assert r["fc_altitude_error_m"]["n"] <= len([m for m in lpos if math.isfinite(m.z)])
    assert pad["mean"] == pytest.approx(ALT_M, abs=1e-4)
    assert pad["max"] == pytest.approx(ALT_M, abs=1e-4)
    # its STATUSTEXT warning is one of the FC's warnings, at a session time in the run
    w = [x for x in r["fc_warnings"] if x["text"] == WARNING]
    assert len(w) == 1 and 0.0 <= w[0]["t_s"] <= ARM_S + 0.5


def test_hil_frames_and_junk_on_the_port_are_counted_not_recorded(tapped_run):
    summary, run, gs = tapped_run
    tap = summary["link"]["fc_telemetry"]
    assert tap["hil_frames_not_recorded"] == 1
    assert tap["malformed"] >= 1 and gs.junk >= 1
    assert tap["heartbeats_sent"] >= 1
    assert summary["link"]["gcs"]["frames_to_gcs"] + summary["link"]["gcs"]["dropped_no_gcs"] > 0
    assert tap["received"]["LOCAL_POSITION_NED"] >= tap["frames_recorded"] - 2
    marked = [
        m
        for m in tlog_messages(run / "telemetry.tlog", ["HIL_ACTUATOR_CONTROLS"])
        if m.time_usec == MARK_USEC
    ]
    assert marked == []  # the simulator link's own answers are all the tlog holds
    # the NaN altitude was refused by the live estimate, the rest taken
    est = summary["link"]["fc_estimate"]
    assert est["refused"] == 1 and est["taken"] > 20


@pytest.mark.parametrize(
    "url, said",
    [
        ("udp:127.0.0.1:18570", "is not supported"),
        ("udpout:127.0.0.1:0", "bad port"),
        ("18570", "not a known form"),
    ],
)
def test_bad_fc_telemetry_url_is_a_clear_error(tmp_path, capsys, url, said):
    rc = main(
        [
            "run",
            str(CONFIGS / "model-subsonic.toml"),
            "--fc",
            "tcpin:127.0.0.1:0",
            "--fc-telemetry",
            url,
            "--log",
            str(tmp_path / "runs"),
            "--wait-peer",
            "0.1",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2
    assert "--fc-telemetry" in err and said in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists()  # refused before any folder or wait


MISSION = """
[mission]
rocket = "{rocket}"
launch_on = "arm"
clock = "realtime"
duration = 2.5

[fc]
arm_after = 1.5
telemetry_url = "{url}"

[[expect]]
name = "the FC's pad altitude, from its ground-station port"
key = "fc_altitude_error_m.by_phase.pad.mean"
min = 12.4
max = 12.6
"""


def test_mission_records_the_fc_telemetry_port(tmp_path, capsys):
    port = free_port()
    gs = GroundStationPort(port)
    path = tmp_path / "m.toml"
    path.write_text(
        MISSION.format(rocket=CONFIGS / "model-subsonic.toml", url=f"udpout:127.0.0.1:{port}")
    )
    try:
        rc = main(["mission", str(path), "--out", str(tmp_path / "runs"), "--json"])
    finally:
        gs.close()
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["passed"], out["expectations"]
    assert out["summary"]["link"]["fc_telemetry"]["frames_recorded"] > 20


def test_mission_with_a_bad_telemetry_url_is_a_clear_error(tmp_path, capsys):
    path = tmp_path / "m.toml"
    path.write_text(MISSION.format(rocket=CONFIGS / "model-subsonic.toml", url="udp:x:1"))
    assert main(["mission", str(path), "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert "[fc] telemetry_url" in err and "is not supported" in err and "Traceback" not in err


def test_a_flood_on_the_port_is_bounded_counted_and_survived(tmp_path):
    from links.mavlink.telemetry_tap import TelemetryTap
    from links.mavlink.tlog import TlogWriter

    tlog = TlogWriter(str(tmp_path / "t.tlog"), time.monotonic)
    tap = TelemetryTap("udpin:127.0.0.1:0", tlog=tlog, frames_per_poll=50, frames_per_s=1.0)
    sender = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{tap.conn.local_port}", source_system=1, source_component=1
    )
    try:
        for i in range(120):
            sender.mav.local_position_ned_send(i, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0)
            if i % 20 == 0:
                sender.write(os.urandom(40))  # junk datagrams between the frames
        time.sleep(0.2)  # let the datagrams land
        got = tap.take()
        st = tap.stats()
        # one poll decodes at most its budget; the rest it read is counted, not decoded
        assert 0 < len(got) <= 50
        assert st["frames_recorded"] == len(got) == tlog.frames
        assert st["flood_dropped_bytes"] > 0
        # the bucket refills at 1 frame/s: the next poll at once decodes (almost) nothing
        assert len(tap.take()) <= 1
    finally:
        sender.close()
        tap.close()
        tlog.close()


def test_cli_run_records_the_loopback_fc_ground_station_port_as_px4_sitl(tmp_path):
    # the PX4 SITL layout with the loopback FC in its own process: the simulator link on
    # TCP (lockstep), the estimate on a ground-station port of its own (UDP), which
    # `run --fc-telemetry` records; then `scorecard` scores it with the bias it injected
    from tests.hil_helpers import cli

    port, gcs_port = free_port(), free_port()
    run = cli(
        "run", "configs/model-subsonic.toml", "--fc", f"tcpin:127.0.0.1:{port}",
        "--fc-telemetry", f"udpout:127.0.0.1:{gcs_port}", "--clock", "lockstep",
        "--duration", "5", "--log", str(tmp_path), "--launch-on", "arm", "--json", "--quiet",
        "--wait-peer", "20",
    )  # fmt: skip
    fc = cli(
        "mock-fc", f"tcp:127.0.0.1:{port}", "--telemetry-hz", "20", "--telemetry-alt-bias",
        "7", "--telemetry-port", f"udpin:127.0.0.1:{gcs_port}", "--arm-after", "3",
        "--duration", "40",
    )  # fmt: skip
    try:
        out, err = run.communicate(timeout=90)
    finally:
        fc.kill()
        fc.communicate(timeout=10)
    assert run.returncode == 0, err
    s = json.loads(out)
    assert "recording the flight computer's telemetry" in err
    tap = s["link"]["fc_telemetry"]
    assert tap["frames_recorded"] > 50 and tap["received"].get("LOCAL_POSITION_NED", 0) > 20
    # nothing of the estimate came on the simulator link: it all came through the port
    assert "LOCAL_POSITION_NED" not in s["link"]["received"]
    sc = cli("scorecard", s["run_dir"], "--json")
    out, err = sc.communicate(timeout=60)
    assert sc.returncode == 0, err
    r = json.loads(out)
    assert r["time_alignment"]["method"] == "lockstep_time_usec"
    pad = r["fc_altitude_error_m"]["by_phase"]["pad"]
    # the bias on the pad, to within the baro noise averaged (see test_scorecard)
    assert pad["n"] > 20 and abs(pad["mean"] - 7.0) < 0.25, pad


def test_a_busy_telemetry_port_is_a_clear_error_before_any_wait(tmp_path, capsys):
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", 0))
        port = held.getsockname()[1]
        rc = main(
            [
                "run", str(CONFIGS / "model-subsonic.toml"), "--fc", "tcpin:127.0.0.1:0",
                "--fc-telemetry", f"udpin:127.0.0.1:{port}", "--log", str(tmp_path / "runs"),
                "--wait-peer", "30",
            ]
        )  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err
    assert "flight-computer telemetry link (--fc-telemetry)" in err and "busy" in err
    assert "waiting for the flight controller" not in err

"""Ground-station forwarding over real 127.0.0.1 UDP: a GCS arms the mock FC through the
simulator, the session launches on that arm, and the GCS sees the FC's own frames."""

import io
import socket
import threading
import time

import numpy as np

from hil.config import load_rocket
from hil.session.session import Session, SessionOptions, open_run_log
from links.mavlink.link import MavlinkLink
from links.mavlink.wire import mavlink, mavutil, new_codec
from links.mocks.fc_mixer import cruciform
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import (
    CONFIGS,
    MockPeer,
    events,
    fly_session,
    rocket_copy,
    state,
    tlog_messages,
)

HIL_OUT = {"HIL_SENSOR", "HIL_GPS", "HIL_STATE_QUATERNION", "HIL_ACTUATOR_CONTROLS"}


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FakeGcs:
    """A pymavlink ground station on udpin (as QGC listens on 14550), in a thread: waits
    for the FC's HEARTBEAT, sends COMMAND_LONG arm, records everything it receives."""

    def __init__(self, port: int) -> None:
        self.mav = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.got: list = []
        self.stop = threading.Event()
        self.armed_sent_at: float | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            m = self.mav.recv_match(blocking=True, timeout=0.05)
            if m is None:
                continue
            self.got.append(m)
            if m.get_type() == "HEARTBEAT" and self.armed_sent_at is None:
                if m.get_srcComponent() == 1:  # the FC's own heartbeat, not the simulator's
                    self.mav.mav.command_long_send(
                        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
                    )
                    self.armed_sent_at = time.monotonic()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        self.mav.close()


def test_gcs_arms_fc_through_forwarder_and_sees_its_frames_byte_exact(tmp_path):
    rocket = load_rocket(CONFIGS / "canard-controlled.toml")
    opts = SessionOptions(
        clock="realtime", duration_s=3.0, launch_on="arm", log_dir=str(tmp_path), status=False
    )
    log = open_run_log(rocket, opts)
    gcs_port = _free_udp_port()
    gcs = FakeGcs(gcs_port)
    link = MavlinkLink(
        "tcpin:127.0.0.1:0",
        tlog_path=str(log.path("telemetry.tlog")),
        gcs_url=f"udpout:127.0.0.1:{gcs_port}",
    )
    peer = MockPeer(link.conn.local_port, MockFcConfig())  # never arms by itself
    try:
        assert link.wait_for_peer(5.0)
        summary = Session(rocket, link, opts, out=io.StringIO(), log=log).run()
    finally:
        peer.close()
        gcs.close()
    assert summary["ended"] == "completed"
    # the GCS's COMMAND_LONG reached the FC, which armed; the session launched on it
    assert peer.fc.counters.received.get("COMMAND_LONG") == 1
    assert peer.fc.armed
    ev = events(log.dir)
    launch = [e for e in ev if e["event"] == "launch"]
    assert len(launch) == 1 and launch[0]["trigger"] == "arm"
    # launched on that arm, so not before the GCS sent it: its send time on the state log's
    # clock (mono_s), to the tick (1 ms) an instant between two ticks belongs to; when it
    # is, is the machine's
    st = state(log.dir)
    sent_t = float(np.interp(gcs.armed_sent_at, st["mono_s"], st["t_s"]))
    assert summary["t_launch_s"] is not None and summary["t_launch_s"] >= sent_t - 1e-3
    # the GCS heard the FC: its HEARTBEAT (PX4 autopilot), the ACK and the STATUSTEXT
    types = [m.get_type() for m in gcs.got]
    fc_hb = [m for m in gcs.got if m.get_type() == "HEARTBEAT"]
    assert fc_hb and all(m.autopilot == mavlink.MAV_AUTOPILOT_PX4 for m in fc_hb)
    acks = [m for m in gcs.got if m.get_type() == "COMMAND_ACK"]
    assert [(a.command, a.result) for a in acks] == [
        (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_RESULT_ACCEPTED)
    ]
    assert any(m.get_type() == "STATUSTEXT" and m.text.startswith("armed") for m in gcs.got)
    # never the HIL traffic: neither ours nor the FC's actuator stream
    assert not HIL_OUT & set(types)
    # byte-exact: every frame the GCS got is one the simulator received from the FC
    fc_frames = {
        bytes(m.get_msgbuf())
        for m in tlog_messages(
            log.path("telemetry.tlog"), ["HEARTBEAT", "STATUSTEXT", "COMMAND_ACK"]
        )
    }
    assert all(bytes(m.get_msgbuf()) in fc_frames for m in gcs.got)
    # and the GCS's own frame went into the FC link's tlog unchanged
    sent = tlog_messages(log.path("telemetry.tlog"), ["COMMAND_LONG"])
    assert len(sent) == 1 and sent[0].get_srcSystem() == 255 and sent[0].get_srcComponent() == 190
    st = summary["link"]["gcs"]
    assert st["frames_from_gcs"] == 1
    assert st["frames_to_gcs"] >= len(gcs.got) >= 3
    # the FC's HIL_ACTUATOR_CONTROLS stream was all kept back
    assert st["fc_hil_frames_not_forwarded"] == summary["messages"]["hil_actuator_controls"]


def test_gcs_on_udpin_malformed_dropped_and_counted_good_frames_go_to_fc(tmp_path):
    # the simulator listens for the GCS (udpin, port 0). An FC frame before any GCS has
    # spoken is dropped and counted. Then a GCS sends one corrupted frame and one good
    # PARAM_REQUEST_LIST in a single datagram: only the good one reaches the FC, unchanged
    fc_side = MavlinkLink("tcpin:127.0.0.1:0")
    link = MavlinkLink(f"tcp:127.0.0.1:{fc_side.conn.local_port}", gcs_url="udpin:127.0.0.1:0")
    try:
        fc_side.heartbeat_tick(time.monotonic())
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and not link.peer_seen:
            link.poll(0.01)
        assert link.peer_seen
        assert link.stats()["gcs"]["dropped_no_gcs"] == 1
        enc = new_codec(255, 190)
        good = mavlink.MAVLink_param_request_list_message(1, 1).pack(enc)
        bad = bytearray(mavlink.MAVLink_param_request_list_message(1, 1).pack(enc))
        bad[10] ^= 0xFF  # a payload byte: its CRC fails
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(bytes(bad) + good, ("127.0.0.1", link.gcs.conn.local_port))
        while time.monotonic() < deadline and link.gcs.frames_from_gcs == 0:
            link.poll(0.01)
        raw = b""
        while time.monotonic() < deadline and good not in raw:
            raw += fc_side.conn.read()
            time.sleep(0.005)
        assert good in raw and bytes(bad) not in raw
        st = link.stats()["gcs"]
        assert st["frames_from_gcs"] == 1 and st["malformed_from_gcs"] >= 1
    finally:
        link.close()
        fc_side.close()


def test_another_dialects_frame_from_the_fc_reaches_the_gcs_and_frames_after_it_too():
    # AHRS (ardupilotmega, id 163) is unknown to the common dialect: counted as unknown,
    # forwarded to the ground station as it came (it may know the dialect), and the FC's
    # next frame is still decoded
    fc_side = MavlinkLink("tcpin:127.0.0.1:0")
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.05)
    link = MavlinkLink(
        f"tcp:127.0.0.1:{fc_side.conn.local_port}",
        gcs_url=f"udpout:127.0.0.1:{gcs.getsockname()[1]}",
    )
    try:
        ardu = mavutil.mavlink_connection(f"udpout:127.0.0.1:{_free_udp_port()}")
        ahrs = bytes(ardu.mav.ahrs_encode(0.1, 0, 0, 0, 0, 0, 0).pack(ardu.mav))
        ardu.close()
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and not fc_side.conn.connected:
            fc_side.poll(0.01)
            link.poll(0.01)
        enc = new_codec(1, 1)
        after = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(enc)
        assert fc_side.conn.write(ahrs + after)
        got = b""
        while time.monotonic() < deadline and not link.peer_seen:
            link.poll(0.01)
            try:
                got += gcs.recv(4096)
            except TimeoutError:
                pass
        while time.monotonic() < deadline and ahrs not in got:
            link.poll(0.01)
            try:
                got += gcs.recv(4096)
            except TimeoutError:
                pass
        assert link.peer_seen  # the frame after it was decoded
        assert ahrs in got
        assert link.stats()["unknown_msgids"] == {"163": 1}
    finally:
        link.close()
        fc_side.close()
        gcs.close()


def test_a_ground_station_cannot_feed_the_fc_sensors_or_the_tlog(tmp_path):
    # six forged HIL_SENSORs from the ground-station port in boost: a barometric altitude
    # 200 m above the pad, then 100 m under it. Forwarded, the loopback FC took that for
    # a climb and a fall and fired its drogue in boost. The simulator is the only source of
    # HIL messages: each is refused, counted, logged as refused, and never reaches the FC
    # or the tlog
    path = rocket_copy(tmp_path, "canard-controlled.toml")
    forger = new_codec(255, 190)
    sent = {}

    def hook(peer, session):
        deadline = time.monotonic() + 30.0  # a timeout only
        while session.ticks < 300 and time.monotonic() < deadline:
            time.sleep(0.002)
        fc = peer.fc
        ground = fc.apogee.ground_alt
        assert ground is not None and fc.last_time_usec is not None
        frames = [
            mavlink.MAVLink_hil_sensor_message(
                fc.last_time_usec + 1000 * (i + 1),
                *([0.0] * 9),
                1013.0,
                0.0,
                ground + (200.0 if i < 3 else -100.0),
                15.0,
                0x1A00,  # the baro group: abs pressure, pressure altitude, temperature
                0,
            ).pack(forger)
            for i in range(6)
        ]
        gcs_port = session.fc.gcs.conn.local_port
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for f in frames:  # one datagram a frame, as a ground station sends them
                s.sendto(f, ("127.0.0.1", gcs_port))
        sent["tick"] = session.ticks
        sent["fc"] = fc

    cfg = MockFcConfig(fins=cruciform((0, 1, 2, 3)), placement="canard", arm_after_s=0.0,
                       drogue_channel=8)  # fmt: skip
    summary, run = fly_session(
        path,
        tmp_path / "runs",
        cfg,
        peer_hook=hook,
        link_kw={"gcs_url": "udpin:127.0.0.1:0"},
        clock="lockstep",
        duration_s=1.5,
    )
    assert summary["ended"] == "completed" and sent["tick"] >= 300
    lk = summary["link"]
    assert lk["gcs_refused"] == 6
    assert lk["gcs"]["gcs_refused_by_type"] == {"HIL_SENSOR": 6}
    assert lk["gcs"]["frames_from_gcs"] == 0
    # the FC never saw them: no apogee, no drogue; the tlog holds only the run's own
    fc = sent["fc"]
    assert not fc.apogee.detected and not fc.drogue_fired and fc.time_backwards == 0
    assert "drogue" not in summary["fc_events"]
    assert "drogue" not in summary["chutes_fired_by"]
    tlog = tlog_messages(run / "telemetry.tlog", ["HIL_SENSOR"])
    assert len(tlog) == summary["messages"]["hil_sensor"] + lk["lockstep_resends"]
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in tlog} == {(1, 220)}
    ev = events(run)
    refused = [e for e in ev if e["event"] == "gcs_refused"]
    assert len(refused) == 6 and {e["msg_type"] for e in refused} == {"HIL_SENSOR"}
    assert all(e["source_system"] == 255 for e in refused)
    said = [e for e in ev if e["event"] == "message" and "(--gcs) sent HIL_SENSOR" in e["text"]]
    assert len(said) == 1

"""The HIL session against the mock FC over 127.0.0.1 TCP: FC-fired drogue, launch on
arm, roll control, malformed frames, a peer that goes away and comes back, and time_usec
across reconnects and runs.
"""

import io
import math
import time

import numpy as np

from hil.config import load_rocket
from hil.session.session import Session, SessionOptions, open_run_log
from links.mavlink.link import MavlinkLink
from links.mavlink.wire import mavlink, new_codec
from links.mocks.fc_mixer import cruciform
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import MockPeer, events, fly_session, rocket_copy, state, tlog_messages

CANARDS = cruciform((0, 1, 2, 3))


def canard_cfg(**kw):
    base = dict(fins=CANARDS, placement="canard", arm_after_s=1.0, drogue_channel=8)
    base.update(kw)
    return MockFcConfig(**base)


def test_fc_fires_drogue_at_its_baro_apogee_and_deployment_follows(tmp_path):
    # the simulator's own drogue timer pushed out to 60 s: only the FC can deploy it
    path = rocket_copy(
        tmp_path,
        "canard-controlled.toml",
        replace=(("cd_area = 0.15\ndelay = 0.5", "cd_area = 0.15\ndelay = 60.0"),),
    )
    # the FC announces its lockstep before its HEARTBEAT: the session waits for every
    # answer from the first HIL_SENSOR on (else it free-wheels until the FC thread first
    # answers, and everything after comes that much later)
    cfg = canard_cfg(announce_lockstep=True)
    summary, run = fly_session(
        path, tmp_path / "runs", cfg, clock="lockstep", duration_s=26.0, launch_on="arm"
    )
    assert summary["ended"] == "completed"
    ev = events(run)
    names = [e["event"] for e in ev]
    launch = ev[names.index("launch")]
    # armed 1 s into the FC's clock (the sensor time): the answer to tick 1002's HIL_SENSOR
    # (the first at tick 2) says so, and the session launches on the next tick
    assert launch["trigger"] == "arm" and abs(launch["t_s"] - 1.003) < 1e-9, launch
    # the arming itself is in the summary and the timeline, at or before the launch
    assert summary["fc_armed"] is True
    assert abs(summary["t_fc_armed_s"] - 1.003) < 1e-9
    assert summary["t_fc_armed_s"] <= summary["t_launch_s"]
    assert names.index("fc_armed") < names.index("launch")
    i_fc = next(i for i, e in enumerate(ev) if e["event"] == "fc_event" and e["what"] == "drogue")
    i_dep = names.index("drogue_deploy")
    assert i_dep > i_fc
    assert "flight computer" in ev[i_dep]["detail"]
    # the FC sees apogee once the baro altitude has dropped 5 m below its peak: about
    # sqrt(2 * 5 / g) = 1.0 s after the true apogee, plus baro noise and its 50 Hz rate
    dt = summary["fc_drogue_minus_apogee_s"]
    assert 0.5 < dt < 2.0
    assert summary["fc_events"]["drogue"] > summary["t_launch_s"] + summary["t_apogee_s"]
    # the FC's STATUSTEXT ("armed", "apogee detected") land in the event timeline
    texts = [e["text"] for e in ev if e["event"] == "statustext"]
    assert any("armed" in x for x in texts) and any("apogee" in x for x in texts), texts


def test_controlled_rocket_rolls_less_than_uncontrolled(tmp_path):
    # a canted tail spins the rocket up; the FC damps roll with the canards (kp > 0)
    path = rocket_copy(
        tmp_path,
        "canard-controlled.toml",
        replace=(
            (
                'roll_offset_deg = 45.0\ncontrol = "flap"',
                'roll_offset_deg = 45.0\ncant_deg = 1.5\ncontrol = "flap"',
            ),
        ),
    )
    peak = {}
    for kp in (0.0, 0.3):
        cfg = canard_cfg(kp=kp, kq=0.0, kr=0.0, arm_after_s=0.0, drogue_channel=None)
        summary, run = fly_session(path, tmp_path / "runs", cfg, clock="lockstep", duration_s=7.0)
        assert summary["ended"] == "completed"
        st = state(run)
        peak[kp] = float(np.max(np.abs(st["p"][st["t_flight_s"] > 0.5])))
    assert peak[0.0] > 1.0  # the cant does spin it (rad/s)
    assert peak[0.3] < 0.5 * peak[0.0]


def _corrupt(frame: bytes) -> bytes:
    bad = bytearray(frame)
    bad[12] ^= 0x55  # a payload byte: the CRC no longer matches
    return bytes(bad)


def test_malformed_frames_and_peer_restart_in_lockstep_survived_and_counted(tmp_path):
    path = rocket_copy(tmp_path, "canard-controlled.toml", "[hil]\nlockstep_timeout_s = 0.3\n")
    rocket = load_rocket(path)
    opts = SessionOptions(
        clock="lockstep", duration_s=5.0, log_dir=str(tmp_path / "runs"), status=False
    )
    log = open_run_log(rocket, opts)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    port = link.conn.local_port
    cfg = canard_cfg(arm_after_s=0.0)
    peers = [MockPeer(port, cfg)]
    assert link.wait_for_peer(5.0)
    session = Session(rocket, link, opts, out=io.StringIO(), log=log)
    codec = new_codec(1, 1)
    hb = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(codec)
    import threading

    def chaos():
        while session.ticks < 1500:
            time.sleep(0.005)
        peers[0].fc.inject(b"\xfd\x09garbage\x00\xff" * 3 + _corrupt(hb) + _corrupt(hb))
        while session.ticks < 2500:
            time.sleep(0.005)
        peers[0].close()  # the FC process dies...
        # ...and is started again once the run has said it is waiting for it (the link down
        # for lockstep_timeout_s): the outage lasts until the run noticed it, on any machine
        deadline = time.monotonic() + 30.0  # a timeout only
        while time.monotonic() < deadline and "has been down for" not in (
            log.dir / "events.jsonl"
        ).read_text(encoding="utf-8"):
            time.sleep(0.01)
        peers.append(MockPeer(port, cfg))

    th = threading.Thread(target=chaos, daemon=True)
    th.start()
    try:
        summary = session.run()
    finally:
        th.join(10)
        for p in peers:
            p.close()
    assert summary["ended"] == "completed" and summary["sim_time_s"] >= 5.0
    lk = summary["link"]
    assert lk["malformed"] >= 2 and lk["disconnects"] >= 1 and lk["reconnects"] >= 1
    run = log.dir
    ev = events(run)
    texts = [e.get("text", "") for e in ev if e["event"] == "message"]
    assert any("owns the clock, waiting" in t for t in texts)
    assert any("is back after" in t for t in texts)
    # the clock stood still while the peer was away: at most the frame that met the
    # dead socket is missing, time_usec never goes back, and it repeats only where an
    # unanswered HIL_SENSOR was sent again (the same frame: a lockstep resend)
    sens = tlog_messages(run / "telemetry.tlog", ["HIL_SENSOR"])
    steps = np.diff(np.array([m.time_usec for m in sens], dtype=np.int64))
    assert np.all(steps >= 0) and np.count_nonzero(steps == 0) <= lk["lockstep_resends"]
    assert np.count_nonzero((steps != 4000) & (steps != 0)) <= 2
    assert peers[1].fc.sensors_received > 100 and peers[1].fc.time_backwards == 0


def test_time_usec_increases_across_new_runs_against_the_same_peer(tmp_path):
    # a lockstep run gets ahead of the wall clock: the second run must still start
    # after where the first ended (the peer, like PX4, checks it)
    path = rocket_copy(tmp_path, "canard-controlled.toml")
    rocket = load_rocket(path)
    first = MavlinkLink("tcpin:127.0.0.1:0")
    port = first.conn.local_port
    peer = MockPeer(port, canard_cfg(arm_after_s=0.2, drogue_channel=None))
    try:
        lasts = []
        link = first
        for _ in range(2):
            assert link.wait_for_peer(5.0)
            opts = SessionOptions(
                clock="lockstep",
                duration_s=4.0,
                launch_on="arm",
                log_dir=str(tmp_path / "runs"),
                status=False,
            )
            summary = Session(rocket, link, opts, out=io.StringIO()).run()
            assert summary["ended"] == "completed" and summary["t_launch_s"] is not None
            lasts.append(peer.fc.last_time_usec)
            link = MavlinkLink(f"tcpin:127.0.0.1:{port}")
        link.close()
    finally:
        peer.close()
    assert peer.fc.time_backwards == 0
    assert lasts[1] > lasts[0]
    assert peer.fc.sensors_received >= 2 * 1000 - 5
    assert math.isfinite(lasts[1])

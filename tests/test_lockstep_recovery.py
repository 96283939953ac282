"""Lockstep never deadlocks: over TCP and UDP on 127.0.0.1 against a mock flight computer
whose wire flips a bit every N frames or puts a stray 0xFD before them, and against a UDP
flight computer that restarts on a new port mid-run. The run finishes, a lost answer costs
a resend (same bytes, same time_usec), and the resends are in the summary and the events.
"""

from __future__ import annotations

import io
import socket
import threading
import time

import numpy as np
import pytest

from hil.config import load_rocket
from hil.session.session import Session, SessionOptions, open_run_log
from links.mavlink.link import MavlinkLink
from links.mavlink.wire import mavlink, new_codec
from links.mocks.fc_mixer import cruciform
from links.mocks.mock_fc import MockFcConfig, MockFlightController
from tests.hil_helpers import events, rocket_copy, tlog_messages

CANARDS = cruciform((0, 1, 2, 3))
DURATION_S = 3.0
SENSOR_DT_US = 4000  # 250 Hz HIL_SENSOR


def _cfg(**kw) -> MockFcConfig:
    return MockFcConfig(fins=CANARDS, placement="canard", arm_after_s=0.0, **kw)


class Peer:
    """A mock FC serving in a thread on ``url``."""

    def __init__(self, url: str, cfg: MockFcConfig) -> None:
        self.fc = MockFlightController(url, cfg, connect_timeout_s=5)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.fc.run, args=(self.stop, 60.0), daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        self.fc.close()


def _run(tmp_path, kind: str, cfg: MockFcConfig, chaos=None):
    """A lockstep run against mock FCs (resending after 0.05 s: a short test); ``chaos(
    session, peers, url, cfg)`` runs in a thread."""
    hil = "[hil]\nlockstep_timeout_s = 1.0\nlockstep_resend_s = 0.05\n"
    path = rocket_copy(tmp_path, "canard-controlled.toml", hil)
    rocket = load_rocket(path)
    opts = SessionOptions(
        clock="lockstep", duration_s=DURATION_S, log_dir=str(tmp_path / "runs"), status=False
    )
    log = open_run_log(rocket, opts)
    link = MavlinkLink(f"{kind}in:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    url = f"{'tcp' if kind == 'tcp' else 'udpout'}:127.0.0.1:{link.conn.local_port}"
    peers = [Peer(url, cfg)]
    th = None
    try:
        assert link.wait_for_peer(5.0)
        session = Session(rocket, link, opts, out=io.StringIO(), log=log)
        if chaos is not None:
            th = threading.Thread(target=chaos, args=(session, peers, url, cfg), daemon=True)
            th.start()
        summary = session.run()
    finally:
        if th is not None:
            th.join(10)
        for p in peers:
            p.close()
    return summary, log.dir, peers


def _sensor_times(run) -> np.ndarray:
    sens = tlog_messages(run / "telemetry.tlog", ["HIL_SENSOR"])
    return np.array([m.time_usec for m in sens], dtype=np.int64)


@pytest.mark.parametrize("kind", ["tcp", "udp"])
def test_a_noisy_wire_costs_resends_never_a_deadlock(tmp_path, kind):
    # one bit flipped in every 40th frame the FC sends: some answers are lost, each costs
    # one resend of the same HIL_SENSOR; the run reaches its duration
    summary, run, peers = _run(tmp_path, kind, _cfg(corrupt_every=40))
    fc = peers[0].fc
    assert summary["ended"] == "completed" and summary["sim_time_s"] >= DURATION_S
    lk = summary["link"]
    assert fc.corrupted >= 10
    assert lk["malformed"] >= 1
    assert lk["lockstep_resends"] >= 1
    assert fc.repeats == lk["lockstep_resends"]  # every resend reached the FC as a repeat
    assert fc.time_backwards == 0
    resends = [e for e in events(run) if e["event"] == "lockstep_resend"]
    assert len(resends) == lk["lockstep_resends"]
    # a resend is the same HIL_SENSOR: its time_usec repeats the one before, and apart
    # from repeats time_usec steps by exactly one sensor period
    steps = np.diff(_sensor_times(run))
    assert np.count_nonzero(steps == 0) == lk["lockstep_resends"]
    assert np.all(steps[steps != 0] == SENSOR_DT_US)
    assert {e["time_usec"] for e in resends} <= set(_sensor_times(run).tolist())


@pytest.mark.parametrize("kind", ["tcp", "udp"])
def test_a_stray_byte_before_answers_loses_nothing(tmp_path, kind):
    # the freeze: a stray 0xFD before every 25th frame. The framer resynchronises
    # from the byte after it, so no answer is lost and nothing needs resending
    summary, run, peers = _run(tmp_path, kind, _cfg(stray_every=25))
    assert summary["ended"] == "completed" and summary["sim_time_s"] >= DURATION_S
    lk = summary["link"]
    answers = lk["received"]["HIL_ACTUATOR_CONTROLS"]
    assert lk["malformed"] >= answers // 25 - 1  # each stray byte seen and counted
    assert lk["lockstep_resends"] == 0
    assert answers == peers[0].fc.actuators_sent


def test_udp_flight_computer_restarted_on_a_new_port_gets_sensors_again(tmp_path):
    # the FC process dies mid-run and a new one starts on a new UDP port: the link takes
    # the new address over like a TCP reconnect, the new FC gets HIL_SENSORs and answers
    def notices(session) -> int:
        text = (session.log.dir / "events.jsonl").read_text(encoding="utf-8")
        return text.count("no HIL_ACTUATOR_CONTROLS for")

    def chaos(session, peers, url, cfg):
        while session.ticks < 1200:
            time.sleep(0.005)
        before = notices(session)
        peers[0].close()
        # the new FC starts once the run has said it waits for an answer (after
        # lockstep_timeout_s, 1 s): by then the old one has been quiet longer than
        # UDP_TAKEOVER_QUIET_S, so the new one's first frame takes over
        deadline = time.monotonic() + 30.0  # a timeout only
        while time.monotonic() < deadline and notices(session) == before:
            time.sleep(0.01)
        peers.append(Peer(url, cfg))

    summary, run, peers = _run(tmp_path, "udp", _cfg(), chaos)
    assert summary["ended"] == "completed" and summary["sim_time_s"] >= DURATION_S
    lk = summary["link"]
    assert lk["reconnects"] == 1
    new = peers[1].fc
    assert new.sensors_received > 100 and new.time_backwards == 0
    assert new.first_time_usec > peers[0].fc.last_time_usec
    ev = events(run)
    assert any("taken over" in e.get("text", "") for e in ev if e["event"] == "link")
    steps = np.diff(_sensor_times(run))
    assert np.all(steps >= 0)


def test_udp_a_second_sender_takes_over_only_once_the_peer_is_quiet():
    # a ground station sending to the FC port must not steal the link from a talking FC;
    # once the FC has been quiet (it died), the next address with a good frame takes over
    link = MavlinkLink("udpin:127.0.0.1:0")
    addr = ("127.0.0.1", link.conn.local_port)
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    a.bind(("127.0.0.1", 0))
    b.bind(("127.0.0.1", 0))
    hb = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(new_codec(1, 1))

    def heartbeats() -> int:
        return link.counters.received.get("HEARTBEAT", 0)

    try:
        # a talks, b sends right after each of its frames (read in the same poll): a
        # stays the peer, and every frame of b is counted as foreign
        deadline = time.monotonic() + 10.0  # a timeout only: every wait below is for a state
        for n in range(1, 6):
            a.sendto(hb, addr)
            b.sendto(hb, addr)
            while time.monotonic() < deadline and heartbeats() < 2 * n:
                link.poll(0.01)
            st = link.stats()
            assert link.conn.udp_peer == a.getsockname()
            assert st["udp_foreign_frames"] == n and st["reconnects"] == 0
        # a is quiet from now (the FC died): b keeps sending until the link takes it over,
        # which its rule allows once a has been quiet for UDP_TAKEOVER_QUIET_S
        while time.monotonic() < deadline and link.conn.udp_peer != b.getsockname():
            b.sendto(hb, addr)
            link.poll(0.01)
        assert link.conn.udp_peer == b.getsockname()
        st = link.stats()
        assert st["reconnects"] == 1
        # every frame of b before the one that took over was refused, counted; a sent 5
        assert st["udp_foreign_frames"] == heartbeats() - 5 - 1
    finally:
        link.close()
        a.close()
        b.close()

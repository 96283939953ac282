"""The stale-answer rule (links.mavlink.answer_rule): in lockstep an answer counts only when
its time_usec is the HIL_SENSOR's just sent; the rest are counted by kind, logged
(rate-limited) and dropped. Against a plain pymavlink peer, the loopback flight computer
and hostile ones (links.mocks.hostile_fc) over 127.0.0.1 TCP; and in real time, where the
newest answer still wins and the odd ones are counted."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest

from hil.config import load_rocket
from hil.runs.event_log import BURST, RATE
from hil.session.session import Session, SessionOptions, open_run_log
from links.mavlink.link import STALE_WARN_AFTER, MavlinkLink
from links.mavlink.wire import mavutil
from links.mocks.fc_mixer import cruciform
from links.mocks.hostile_fc import HostileFlightController
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import MockPeer, events, rocket_copy, state

CANARD = MockFcConfig(
    fins=cruciform((0, 1, 2, 3)), placement="canard", arm_after_s=0.0, announce_lockstep=True
)
RULE = "an answer counts only when its time_usec equals that of the HIL_SENSOR just sent"


def _raw_pair(mode: str):
    link = MavlinkLink("tcpin:127.0.0.1:0")
    link.set_clock_mode(mode)
    peer = mavutil.mavlink_connection(
        f"tcp:127.0.0.1:{link.conn.local_port}", retries=0, source_system=1
    )
    deadline = time.monotonic() + 2.0
    while not link.conn.connected and time.monotonic() < deadline:
        link.poll(0.01)
    assert link.conn.connected
    return link, peer


def _answer(peer, time_usec: int, value: float, flags: int = 1) -> None:
    peer.mav.hil_actuator_controls_send(time_usec, [value] + [0.0] * 15, 0x80, flags)


def _read(link, n: int) -> list:
    """What ``poll`` returns until ``n`` HIL_ACTUATOR_CONTROLS have been received."""
    got = []
    deadline = time.monotonic() + 3.0  # a timeout only
    while link.counters.received.get("HIL_ACTUATOR_CONTROLS", 0) < n:
        assert time.monotonic() < deadline, link.counters.received
        got += link.poll(0.02)
    return got + link.poll(0.0)


def test_lockstep_takes_only_the_answer_carrying_the_sensors_time_usec():
    link, peer = _raw_pair("lockstep")
    seen = []
    link.set_event_handler(seen.append)
    try:
        link.send_sensors(5_000_000, None, None, None, None, 0)
        # the answer, then one of each stale kind: the same time again, 0, an earlier
        # time, 2^63 (a time no HIL_SENSOR carried)
        for t, v in ((5_000_000, 0.1), (5_000_000, 0.2), (0, 0.3), (4_996_000, 0.4)):
            _answer(peer, t, v)
        _answer(peer, 1 << 63, 0.5)
        got = _read(link, 5)
        assert [(a.time_usec, a.controls[0]) for a in got] == [(5_000_000, pytest.approx(0.1))]
        st = link.stats()
        assert st["lockstep_stale_answers"] == {"older": 1, "newer": 1, "zero": 1, "duplicate": 1}
        assert st["lockstep_duplicate_answers"] == 1 and st["lockstep_answers_taken"] == 1
        kinds = [e.detail["stale"] for e in seen if e.kind == "lockstep_stale_answer"]
        assert kinds == ["duplicate", "zero", "older", "newer"]
        # the next HIL_SENSOR: the first answer's time is now a duplicate, its own counts
        link.send_sensors(5_004_000, None, None, None, None, 0)
        _answer(peer, 5_000_000, 0.6)
        _answer(peer, 5_004_000, 0.7)
        got = _read(link, 7)
        assert [a.time_usec for a in got] == [5_004_000]
        assert link.stats()["lockstep_stale_answers"]["duplicate"] == 2
    finally:
        peer.close()
        link.close()


def test_real_time_flies_the_newest_and_counts_answers_out_of_order():
    # a board stamps with its own clock: nothing is refused, the odd ones are counted
    # against the answer before them (links.mavlink.answer_rule)
    link, peer = _raw_pair("realtime")
    try:
        times = [1_000, 2_000, 1_500, 60_002_000, 0, 60_002_000, 60_003_000]
        for i, t in enumerate(times):
            _answer(peer, t, 0.1 * i, flags=0)
        got = _read(link, len(times))
        assert [a.time_usec for a in got] == times  # all delivered, in order: the last wins
        st = link.stats()
        # 1500 goes back from 2000; 60 s ahead of it after ms of wall time is from the
        # future; 0; the same 60_002_000 again (a zero does not move the reference)
        assert st["realtime_suspect_answers"] == {
            "older": 1,
            "newer": 1,
            "zero": 1,
            "duplicate": 1,
        }
        assert st["lockstep_stale_answers"] == dict.fromkeys(
            ("older", "newer", "zero", "duplicate"), 0
        )
    finally:
        peer.close()
        link.close()


def _fly(tmp_path, answers: str, duration_s: float = 1.0, cfg: MockFcConfig = CANARD):
    """A lockstep session (500 Hz) against a (hostile) flight computer thread, the session
    built before the wait for the peer as ``run`` does; (summary, run folder, the FC)."""
    path = rocket_copy(tmp_path, "canard-controlled.toml", "[hil]\nlockstep_resend_s = 0.01\n")
    rocket = load_rocket(path)
    opts = SessionOptions(
        clock="lockstep",
        rate_hz=500.0,
        duration_s=duration_s,
        log_dir=str(tmp_path / f"runs-{answers}"),
        status=False,
        seed=5,
    )
    log = open_run_log(rocket, opts)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    session = Session(rocket, link, opts, out=io.StringIO(), log=log)
    peer = MockPeer(
        link.conn.local_port,
        cfg,
        factory=lambda url, c, **kw: HostileFlightController(url, c, answers=answers, **kw),
    )
    try:
        assert link.wait_for_peer(5.0)
        summary = session.run()
    finally:
        peer.close()
    return summary, log.dir, peer.fc


def _columns(run) -> dict:
    return {k: v for k, v in state(run).items() if k != "mono_s"}  # mono_s: the machine's


def test_an_fc_answering_twice_flies_exactly_what_the_honest_one_flies(tmp_path):
    # the second answer, 2 ms later, lands while the next HIL_SENSOR waits: taken, it
    # flew the previous sensor's command on most steps. Dropped as a duplicate, the run
    # is the honest FC's, tick for tick
    honest, run_h, _fc = _fly(tmp_path, "echo", duration_s=0.6)
    twice, run_t, fc = _fly(tmp_path, "twice", duration_s=0.6)
    for s in (honest, twice):
        assert s["ended"] == "completed" and s["ticks"] == 300
    lh, lt = honest["link"], twice["link"]
    n = honest["messages"]["hil_sensor"]
    assert n == twice["messages"]["hil_sensor"] > 140  # every other tick from the IMU's first
    # the loopback FC: every HIL_SENSOR answered once, at its time_usec (the one before
    # the first HIL_SENSOR is its announcement); a resend's answer is a duplicate
    assert lh["lockstep_answers_taken"] == n and lh["lockstep_early_answers"] == 1
    assert {k: v for k, v in lh["lockstep_stale_answers"].items() if k != "duplicate"} == {
        "older": 0,
        "newer": 0,
        "zero": 0,
    }
    assert lh["lockstep_stale_answers"]["duplicate"] <= lh["lockstep_resends"]
    # twice: every answer doubled, each second one dropped (those of the last few
    # exchanges may still be on the wire when the run closes the link)
    assert lt["lockstep_answers_taken"] == n
    dup = lt["lockstep_stale_answers"]["duplicate"]
    assert n - 10 <= dup <= fc.actuators_sent - n
    assert lt["lockstep_duplicate_answers"] == dup
    a, b = _columns(run_h), _columns(run_t)
    assert a.keys() == b.keys()
    for c in a:
        assert np.array_equal(a[c], b[c]), c
    assert np.any(a["cmd_0"] != 0.0)  # the FC's commands were flown
    # logged, rate-limited: every stale answer is a line or counted as suppressed
    ev = events(run_t)
    lines = sum(1 for e in ev if e["event"] == "lockstep_stale_answer")
    sup = twice["events_log"]["suppressed_by_kind"].get("lockstep_stale_answer", 0)
    assert lines + sup == sum(lt["lockstep_stale_answers"].values())
    assert lines <= BURST + RATE * twice["sim_time_s"] + 1
    assert not [e for e in ev if e["event"] == "message" and RULE in e["text"]]


@pytest.mark.parametrize(
    ("answers", "kind"),
    [("previous", "older"), ("zero", "zero"), ("max", "newer"), ("decreasing", "older")],
)
def test_an_fc_whose_answers_never_match_flies_nothing_and_is_told_the_rule(
    tmp_path, answers, kind
):
    # every answer carries the previous sensor's time_usec, 0, 2^63 or a time going back:
    # none is flown (the commands stay neutral), each is counted by kind, one warning
    # names the rule, and the run goes on to its end without waiting on them
    summary, run, fc = _fly(tmp_path, answers, duration_s=0.5)
    assert summary["ended"] == "completed" and summary["ticks"] == 250
    lk = summary["link"]
    assert lk["lockstep_answers_taken"] == 0
    stale = lk["lockstep_stale_answers"]
    # counted by kind: at least the STALE_WARN_AFTER that gave the warning; once the
    # simulator no longer waits, the FC thread lags and its last answers may still be on
    # the wire when the run ends (at most all but its announcement)
    assert stale[kind] >= STALE_WARN_AFTER and stale[kind] == max(stale.values())
    assert sum(stale.values()) <= fc.actuators_sent - 1
    assert summary["messages"]["hil_actuator_controls"] == 0
    st = state(run)
    for i in range(4):
        assert np.all(st[f"cmd_{i}"] == 0.0)
    warned = [e["text"] for e in events(run) if e["event"] == "message" and RULE in e["text"]]
    assert len(warned) == 1 and "lockstep_stale_answers" in warned[0]

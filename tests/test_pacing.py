"""The real-time pacer with a fake clock: lateness, overruns, stalls, idle work; and the
collector held off and collected on demand."""

import gc

import pytest

from hil.session.pacing import Pacer, QuietGc, not_held_warning, realtime_held, set_timer_slack

PERIOD = 0.001
STEP = 1e-6  # the fake clock moves 1 µs per reading, as a real one does while spinning


class FakeClock:
    """Seconds that advance by STEP per reading, by ``work``, and by sleeps plus a fixed
    wake-up overshoot."""

    def __init__(self, overshoot: float = 0.0) -> None:
        self.now = 0.0
        self.overshoot = overshoot
        self.slept: list[float] = []

    def __call__(self) -> float:
        self.now += STEP
        return self.now

    def sleep(self, d: float) -> None:
        self.slept.append(d)
        self.now += d + self.overshoot

    def work(self, d: float) -> None:
        self.now += d


def _pacer(clock: FakeClock) -> Pacer:
    p = Pacer(PERIOD, clock=clock, sleep=clock.sleep)
    p.start()  # t0 = 1 µs
    return p


def test_on_time_ticks_sleep_then_spin_and_are_never_late_by_more_than_a_reading():
    clock = FakeClock()
    p = _pacer(clock)
    for k in range(1, 50):
        clock.work(0.0003)  # a 300 µs tick
        late = p.wait(k)
        # the spin exits on the first reading at or past the deadline: late < one STEP
        assert 0.0 <= late < STEP + 1e-12
    # each wait slept until SPIN_S before its deadline: 1 ms - 300 µs work - SPIN_S,
    # less the few 1 µs readings taken on the way
    assert all(abs(d - (PERIOD - 0.0003 - Pacer.SPIN_S)) < 5 * STEP for d in clock.slept[1:])
    assert p.overruns == 0 and p.stalls == 0
    assert p.stats()["lateness_us"]["max"] < 1.0 + 1e-6


def test_sleep_overshooting_the_spin_margin_shows_as_lateness():
    # a wake-up 300 µs late, 100 µs more than the spin margin: every tick ~100 µs late
    clock = FakeClock(overshoot=Pacer.SPIN_S + 0.0001)
    p = _pacer(clock)
    lates = []
    for k in range(1, 20):
        clock.work(0.0002)
        lates.append(p.wait(k))
    assert all(abs(x - 0.0001) < 5 * STEP for x in lates)
    assert p.overruns == 0


def test_a_3_5_ms_stall_is_two_overruns_in_one_stall_then_caught_up():
    clock = FakeClock()
    p = _pacer(clock)
    t0 = p.t0
    p.wait(1)
    # tick 1 starts at t0 + 1 ms and stalls 3.5 ms: tick 2 (deadline t0 + 2 ms) starts
    # 2.5 ms late, tick 3 about 1.5 ms late (both overruns: > one period); tick 4 about
    # 0.5 ms late (late, not an overrun); tick 5 on time again
    clock.work(0.0035)
    lates = [p.wait(k) for k in (2, 3, 4, 5)]
    assert lates[0] == pytest.approx(0.0025, abs=1e-5)
    assert lates[1] == pytest.approx(0.0015, abs=1e-5)
    assert lates[2] == pytest.approx(0.0005, abs=1e-5)
    assert 0.0 <= lates[3] < STEP + 1e-12
    assert clock.now >= t0 + 0.005  # tick 5 waited for its own deadline
    # and a second, shorter stall later: 2.2 ms -> one more stall, tick 11 1.2 ms late
    for k in range(6, 11):
        p.wait(k)
    clock.work(0.0022)
    assert p.wait(11) == pytest.approx(0.0012, abs=1e-5)
    p.wait(12)
    s = p.stats()
    assert s["ticks"] == 12
    assert s["overruns"] == 3 and s["stalls"] == 2 and s["longest_stall_ticks"] == 2
    assert s["overrun_pct"] == pytest.approx(100.0 * 3 / 12)
    # percentiles over the 12 latenesses, 3 of them above 1 ms: max is the 2.5 ms one
    assert s["lateness_us"]["max"] == pytest.approx(2500.0, abs=10.0)
    assert s["lateness_us"]["p50"] < 1.0


def test_idle_work_gets_the_slack_only_when_there_is_some():
    clock = FakeClock()
    p = _pacer(clock)
    calls = []

    def idle(deadline):
        calls.append(deadline)
        clock.work(0.0001)  # a 100 µs chore

    clock.work(0.0002)
    p.wait(1, idle)  # 800 µs ahead: the chore runs, and the tick is still on time
    assert calls == [pytest.approx(p.t0 + PERIOD)]
    assert p.lateness[-1] < STEP + 1e-12
    clock.work(PERIOD - Pacer.IDLE_MIN_S + 0.0001)  # only 300 µs left before tick 2
    p.wait(2, idle)
    assert len(calls) == 1


def test_quiet_gc_disables_freezes_collects_when_due_and_restores():
    assert gc.isenabled()
    q = QuietGc(gen0_threshold=100)
    q.start()
    try:
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        # a fresh collection leaves the gen-0 count near 0: not due
        gc.collect(0)
        assert not q.collect_if_due()
        junk = [[i] for i in range(500)]  # 500 new container objects: due
        assert gc.get_count()[0] >= 100
        assert q.collect_if_due() and q.collections == 1
        assert gc.get_count()[0] < 100
        del junk
    finally:
        q.stop()
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_timer_slack_round_trip():
    old = set_timer_slack(1000)
    if old is None:
        pytest.skip("no prctl timer slack on this platform")
    assert set_timer_slack(old) == 1000  # the value set is what it reports back


# -- was real time held? -----------------------------------------------------------------------


def _paced(period: float, n: int, overshoot: float = 0.0, stall_every: int = 0, stall=0.0):
    clock = FakeClock(overshoot)
    p = Pacer(period, clock=clock, sleep=clock.sleep)
    p.start()
    for k in range(1, n + 1):
        p.wait(k)
        if stall_every and k % stall_every == 1:
            clock.work(stall)
    return p.stats()


def test_on_time_ticks_hold_real_time():
    s = _paced(PERIOD, 1000)
    assert s["held"] is True and realtime_held(s) is True
    assert s["thresholds"] == {"overrun_pct_max": 1.0, "p99_lateness_us_max": 1000.0}


def test_two_percent_overruns_do_not_hold_real_time():
    # a 2.5 ms stall after ticks 1, 51, 101... at 1 kHz: the next tick starts 1.5 ms late (an
    # overrun), the one after 0.5 ms late; 20 overruns in 1000 ticks = 2 % > 1 %, and 40
    # of 1000 ticks late by 0.5 ms or more, so p99 is the 1.5 ms of the overruns (> 1 ms)
    s = _paced(PERIOD, 1000, stall_every=50, stall=0.0025)
    assert s["overruns"] == 20 and s["overrun_pct"] == pytest.approx(2.0, abs=0.01)
    assert s["lateness_us"]["p99"] == pytest.approx(1500.0, abs=10.0)
    assert s["held"] is False


def test_late_ticks_without_overruns_do_not_hold_real_time_either():
    # at 500 Hz (2 ms period) every wake-up 1.5 ms late: no tick is a whole period late
    # (no overrun), but p99 lateness is 1.5 ms > 1 ms
    s = _paced(0.002, 300, overshoot=Pacer.SPIN_S + 0.0015)
    assert s["overruns"] == 0
    assert s["lateness_us"]["p99"] == pytest.approx(1500.0, abs=10.0)
    assert s["held"] is False


def test_overruns_alone_do_not_hold_real_time():
    # at 2 kHz (0.5 ms period) a 1.2 ms stall after ticks 1, 41, 81...: the next tick 0.7 ms
    # late (an overrun: > 0.5 ms), the one after 0.2 ms; 2.5 % overruns, p99 0.7 ms < 1 ms
    s = _paced(0.0005, 2000, stall_every=40, stall=0.0012)
    assert s["overrun_pct"] == pytest.approx(2.5, abs=0.01)
    assert s["lateness_us"]["p99"] < 1000.0
    assert s["held"] is False


def test_no_paced_tick_is_no_verdict():
    p = Pacer(PERIOD)
    assert p.stats()["held"] is None


def test_the_warning_gives_the_figures_and_the_advice():
    s = _paced(PERIOD, 1000, stall_every=50, stall=0.0025)
    text = not_held_warning(s)
    assert text.startswith("WARNING: real time was NOT held")
    assert "2.0 % of 1000 ticks overran (limit 1 %)" in text
    assert "p99 1.50 ms (limit 1 ms)" in text
    assert "chrt -f 50" in text and "quiet machine" in text and "background jobs" in text


_RT_PROBE = """
import json, os, sys
from hil.session.pacing import acquire_realtime
before = (os.sched_getscheduler(0), sorted(os.sched_getaffinity(0)))
g = acquire_realtime(priority=int(sys.argv[1]))
during = (os.sched_getscheduler(0), sorted(os.sched_getaffinity(0)))
g.release()
after = (os.sched_getscheduler(0), sorted(os.sched_getaffinity(0)))
print(json.dumps({"grant": g.as_dict(), "line": g.describe(), "before": before,
                  "during": during, "after": after}))
"""


def _rt_probe(priority: int) -> dict:
    import json
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-c", _RT_PROBE, str(priority)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return json.loads(proc.stdout)


def test_realtime_grant_is_what_the_thread_got_and_release_restores_it():
    import os

    r = _rt_probe(20)
    g = r["grant"]
    if g["sched_fifo_priority"] == 20:  # permitted here: the thread really is SCHED_FIFO
        assert r["during"][0] == os.SCHED_FIFO and "SCHED_FIFO priority 20" in r["line"]
    else:
        assert r["during"][0] == r["before"][0]
        assert any(x.startswith("SCHED_FIFO") for x in g["refused"])
    if g["cpu"] is not None:
        assert r["during"][1] == [g["cpu"]] and f"pinned to CPU {g['cpu']}" in r["line"]
    assert r["after"] == r["before"]


def test_a_refused_request_is_noted_not_raised():
    # priority 100 is outside SCHED_FIFO's 1..99: refused on every machine, and said so
    r = _rt_probe(100)
    assert r["grant"]["sched_fifo_priority"] is None
    assert any(x.startswith("SCHED_FIFO: ") for x in r["grant"]["refused"])
    assert "not permitted: SCHED_FIFO" in r["line"] and "\n" not in r["line"]
    assert r["after"] == r["before"]


def test_worst_stalls_name_the_first_tick_the_length_and_the_lateness_of_each():
    # two stalls on the fake clock: 3.5 ms in tick 9, 2.5 ms in tick 29. A tick's
    # lateness is the stall plus its 100 µs of work less the 1 ms period, caught up by
    # 0.9 ms a tick: tick 10 is 2.6 ms late, 11 1.7, 12 0.8 (no longer an overrun): 2
    # ticks; tick 30 is 1.6 ms late, 31 0.7: 1 tick.
    clock = FakeClock()
    p = _pacer(clock)
    for k in range(1, 40):
        clock.work(0.0001)
        if k == 10:
            clock.work(0.0035)
        if k == 30:
            clock.work(0.0025)
        p.wait(k)
    worst = p.stats()["worst_stalls"]
    assert [(w["tick"], w["ticks"]) for w in worst] == [(10, 2), (30, 1)]
    assert worst[0]["late_us"] == pytest.approx(3500.0 + 100.0 - 1000.0, abs=5.0)
    assert worst[1]["late_us"] == pytest.approx(2500.0 + 100.0 - 1000.0, abs=5.0)
    assert p.stalls == 2 and p.overruns == 3


def test_rebase_moves_the_schedule_not_the_counts():
    # a first tick of 5 ms: without a rebase tick 1 would be 4 ms late (an overrun and a
    # stall of 5 ticks); rebased at tick 0 its deadline is one period after tick 0 ended
    clock = FakeClock()
    p = _pacer(clock)
    p.wait(0)
    clock.work(0.005)
    p.rebase(0)
    for k in range(1, 20):
        clock.work(0.0002)
        assert p.wait(k) < 2 * STEP
    assert p.overruns == 0 and p.stats()["ticks"] == 20


def test_machine_time_reads_linux_counters_or_says_it_cannot():
    from hil.session.pacing import MachineTime

    m = MachineTime()
    assert m.as_dict()["steal_ms"] is None  # nothing read yet
    m.start(cpu=None)
    sum(range(100000))
    m.stop()
    got = m.as_dict()
    keys = ("run_delay_ms", "steal_ms", "involuntary_switches", "major_faults")
    assert set(got) >= set(keys)
    for key in keys:
        assert got[key] is None or got[key] >= 0


def test_the_warning_says_what_the_machine_took_when_it_took_something():
    s = _paced(PERIOD, 1000, stall_every=50, stall=0.0025)
    assert "steal time" not in not_held_warning(s)  # nothing known: nothing said
    s["machine"] = {"steal_ms": 40.0, "run_delay_ms": 2.4, "involuntary_switches": 3}
    text = not_held_warning(s)
    assert "40 ms of steal time" in text and "2 ms of run delay" in text


def test_a_realtime_session_that_fails_at_its_start_gives_the_thread_back(tmp_path):
    # The real-time grant (SCHED_FIFO, locked memory, one pinned core) is taken at the start
    # of the loop; a failure right after it (here: the console stream is already closed, so
    # announcing the grant raises) must still give the calling thread its scheduling and
    # affinity back, or everything the process runs afterwards is pinned to one core.
    import io
    import os

    from hil.config import load_rocket
    from hil.session.session import Session, SessionOptions, open_run_log
    from links.mavlink.link import MavlinkLink
    from links.mocks.mock_fc import MockFcConfig
    from tests.hil_helpers import CONFIGS, MockPeer

    before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
    rocket = load_rocket(CONFIGS / "model-subsonic.toml")
    opts = SessionOptions(log_dir=str(tmp_path), status=False, clock="realtime", duration_s=0.5)
    log = open_run_log(rocket, opts)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    peer = MockPeer(link.conn.local_port, MockFcConfig(arm_after_s=0.0))
    closed = io.StringIO()
    closed.close()
    try:
        assert link.wait_for_peer(5.0)
        session = Session(rocket, link, opts, out=closed, log=log)
        with pytest.raises(ValueError, match="closed file"):
            session.run()
    finally:
        peer.close()
        link.close()
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before


def _stopped(max_catch_up_s, stall_s: float):
    """A 1 kHz pacer on the fake clock whose tick 10 is stopped ``stall_s`` (SIGSTOP, then
    SIGCONT), then 100 more ticks of 300 µs work; (pacer, when each later tick started,
    the re-bases told)."""
    clock = FakeClock()
    told = []
    p = Pacer(
        PERIOD,
        clock=clock,
        sleep=clock.sleep,
        max_catch_up_s=max_catch_up_s,
        on_rebase=lambda k, gap: told.append((k, gap)),
    )
    p.start()
    for k in range(1, 11):
        clock.work(0.0003)
        p.wait(k)
    clock.work(stall_s)
    starts = []
    for k in range(11, 112):
        p.wait(k)
        starts.append(clock.now)
        clock.work(0.0003)
    return p, starts, told


def test_a_stall_past_max_catch_up_rebases_the_clock_instead_of_a_burst():
    # stopped 5 s in tick 10 (which began at its deadline, t0 + 10 ms): tick 11 starts
    # 5 s - 1 ms late (and a few 1 µs readings). Catching up, the old pacer ran the next
    # 5,000 ticks back to back, 300 µs apart: a burst of 5 s of sensor data. Re-based, tick
    # 11's deadline is now and every later tick keeps the 1 ms period from it
    p, starts, told = _stopped(0.005, 5.0)
    gap = 5.0 - PERIOD
    assert told == [(11, pytest.approx(gap, abs=1e-5))]
    steps = [b - a for a, b in zip(starts, starts[1:], strict=False)]
    assert all(s == pytest.approx(PERIOD, abs=5 * STEP) for s in steps)
    s = p.stats()
    assert s["clock_rebased"] == 1 and s["max_catch_up_s"] == 0.005
    assert s["rebased_s"] == pytest.approx(gap, abs=1e-5) == s["longest_rebase_s"]
    # the 4,999 deadlines the stall swallowed count as missed: real time was not held
    assert s["missed_deadlines"] == int(gap / PERIOD) == 4999
    assert s["overruns"] == 1 and s["stalls"] == 1
    assert s["overrun_pct"] == pytest.approx(100.0 * (1 + 4999) / (111 + 4999))
    assert s["held"] is False
    assert "re-based 1 times" in not_held_warning(s) and "max_catch_up_s (0.005 s" in (
        not_held_warning(s)
    )


def test_a_stall_within_max_catch_up_is_caught_up_as_before():
    # 3 ms stopped, under the 5 ms bound: tick 11 starts 2 ms late, ticks 12 and 13 follow
    # 300 µs apart (1.3 and 0.6 ms late: catching up), tick 14 waits for its deadline
    p, starts, told = _stopped(0.005, 0.003)
    assert told == [] and p.stats()["clock_rebased"] == 0
    assert starts[1] - starts[0] == pytest.approx(0.0003, abs=5 * STEP)
    assert starts[2] - starts[1] == pytest.approx(0.0003, abs=5 * STEP)
    assert starts[4] - starts[3] == pytest.approx(PERIOD, abs=5 * STEP)
    assert p.overruns == 2 and p.missed_deadlines == 0


def test_a_realtime_session_logs_and_counts_a_rebased_clock(tmp_path):
    # the session's pacer on the fake clock (its default [hil] max_catch_up_s, 5 ms), the
    # loopback FC over TCP; at tick 300 the fake clock jumps 5 s, as a SIGSTOP would make it
    import io

    from hil.config import load_rocket
    from hil.session.session import Session, SessionOptions, open_run_log
    from links.mavlink.link import MavlinkLink
    from links.mocks.mock_fc import MockFcConfig
    from tests.hil_helpers import CONFIGS, MockPeer, events

    rocket = load_rocket(CONFIGS / "model-subsonic.toml")
    assert rocket.hil.options.max_catch_up_s == 0.005
    opts = SessionOptions(
        log_dir=str(tmp_path), status=False, clock="realtime", duration_s=0.6, rt_priority=False
    )
    log = open_run_log(rocket, opts)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    peer = MockPeer(link.conn.local_port, MockFcConfig(arm_after_s=0.0))
    clock = FakeClock()

    class Stop5s:
        name = "stopped"

        def run(self, tick):
            if tick.index == 300:
                clock.work(5.0)

    out = io.StringIO()
    try:
        assert link.wait_for_peer(5.0)
        session = Session(rocket, link, opts, out=out, log=log)
        pacer = session.pacer
        session.pacer = Pacer(
            session.dt,
            clock=clock,
            sleep=clock.sleep,
            max_catch_up_s=pacer.max_catch_up_s,
            on_rebase=pacer.on_rebase,
        )
        session.stages.append(Stop5s())
        summary = session.run()
    finally:
        peer.close()
    assert summary["ended"] == "completed" and summary["ticks"] == 600
    rt = summary["realtime"]
    assert summary["clock_rebased"] == rt["clock_rebased"] == 1
    assert rt["rebased_s"] == pytest.approx(5.0, abs=0.002) and rt["overruns"] == 1
    assert summary["realtime_held"] is False
    (ev,) = [e for e in events(log.dir) if e["event"] == "clock_rebased"]
    assert ev["tick"] == 301 and ev["gap_s"] == pytest.approx(5.0, abs=0.002)
    assert ev["max_catch_up_s"] == 0.005 and ev["missed_ticks"] == int(ev["gap_s"] / 0.001)
    assert "re-based 1 times" in out.getvalue()


def _work(stage_us: dict, ticks: int, slow_every: int = 0, slow_us: dict | None = None) -> dict:
    """A tick_work split (hil.session.tick_times) of ``ticks`` ticks of ``stage_us`` each, every
    ``slow_every``-th tick taking ``slow_us`` instead."""
    from hil.session.tick_times import TickTimes

    class S:
        def __init__(self, name):
            self.name = name

    stages = [S(n) for n in stage_us]
    times = TickTimes(slow_s=PERIOD)
    rows = times.layout(stages)
    for k in range(ticks):
        us = slow_us if slow_every and k % slow_every == 0 else stage_us
        times.add(rows, [us[n] * 1e-6 for n in stage_us])
    return times.as_dict()


def test_the_warning_blames_the_loops_own_work_and_names_its_stages_when_the_machine_took_nothing():
    # 20 overruns of 1000 ticks (2.5 ms stalls every 50 ticks) with ticks of 400 us own
    # work: they need about 20 * (1000 - 400) us = 12 ms of stall; the machine took 0.07
    # ms, so the stalls were the loop's: the stage that took 2.4 ms on its slow ticks
    s = _paced(PERIOD, 1000, stall_every=50, stall=0.0025)
    s["machine"] = {"steal_ms": 0.0, "run_delay_ms": 0.07}
    quiet = {"CAN in": 50.0, "physics": 300.0, "log": 50.0}
    work = _work(quiet, 1000, 50, {"CAN in": 2400.0, "physics": 300.0, "log": 50.0})
    text = not_held_warning(s, work)
    assert "The loop's own work is too slow, not the machine" in text
    assert "CAN in 2400 us, physics 300 us, log 50 us" in text  # of the slow ticks
    assert "quiet machine" not in text and "20 ticks took a whole period" in text


def test_the_warning_still_points_at_the_machine_when_its_steal_accounts_for_the_stalls():
    s = _paced(PERIOD, 1000, stall_every=50, stall=0.0025)
    # 50 ms of steal against the some 12 ms of stall the 20 overruns need
    s["machine"] = {"steal_ms": 50.0, "run_delay_ms": 1.0}
    work = _work({"physics": 300.0, "log": 100.0}, 1000)
    text = not_held_warning(s, work)
    assert "too slow" not in text and "quiet machine" in text and "50 ms of steal" in text

"""A flight computer that sends hostile values, over a real 127.0.0.1 TCP socket with
pymavlink encoding on both ends: NaN/inf in COMMAND_LONG, STATUSTEXT with control
characters and bytes that are not UTF-8, a flood of both; and a corrupt time floor file."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from hil.runs.event_log import BURST, RATE, REPORT_S
from hil.session.session import MAX_FLOOR_US, TIME_FLOOR_FILE, time_base
from links.mavlink.wire import mavlink, new_codec
from links.mocks.hostile_fc import HostileFlightController
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import fly_session, rocket_copy, state

NAN = float("nan")
INF = float("inf")
SERVO_DROGUE = (
    ("[events.drogue]\nchannel = 8\nthreshold = 0.5", '[events.drogue]\ncommand = "servo:9"'),
)
FC = MockFcConfig(arm_after_s=0.0, drogue_channel=None)


def strict_lines(run_dir: Path) -> list[dict]:
    """events.jsonl read by a strict JSON parser: NaN, Infinity and -Infinity refused."""

    def refuse(token):
        raise ValueError(f"not JSON: {token}")

    text = (run_dir / "events.jsonl").read_bytes().decode("utf-8")  # valid UTF-8, or raise
    return [json.loads(line, parse_constant=refuse) for line in text.splitlines()]


def command_long(codec, command: int, *params: float) -> bytes:
    p = list(params) + [0.0] * (7 - len(params))
    return mavlink.MAVLink_command_long_message(1, 1, command, 0, *p).pack(codec)


def statustext(codec, severity: int, text: bytes) -> bytes:
    return mavlink.MAVLink_statustext_message(severity, text, 0, 0).pack(codec)


def when_tick(session, k: int, limit_s: float = 30.0) -> None:
    deadline = time.monotonic() + limit_s
    while session.ticks < k and time.monotonic() < deadline:
        time.sleep(0.002)


def test_nan_do_set_servo_is_refused_counted_and_a_good_one_still_fires(tmp_path):
    # before: int(params[0]) in EventWatch.command raised ValueError on NaN and the run
    # ended with a traceback
    path = rocket_copy(tmp_path, "canard-controlled.toml", replace=SERVO_DROGUE)
    codec = new_codec(1, 1)
    sent = {}

    def hook(peer, session):
        when_tick(session, 300)
        bad = [(NAN, 1900.0), (INF, 1900.0), (-INF, 1900.0), (9.0, NAN), (9.0, INF), (9.5, 1900.0)]
        peer.fc.inject(b"".join(command_long(codec, 183, *p) for p in bad))
        when_tick(session, 800)
        sent["t_good"] = session.session_time()
        peer.fc.inject(command_long(codec, 183, 9.0, 1900.0))

    summary, run = fly_session(
        path, tmp_path / "runs", FC, peer_hook=hook, clock="lockstep", duration_s=1.5
    )
    assert summary["ended"] == "completed"
    rej = summary["fc_rejected"]
    assert rej["command_long.param1.nonfinite"] == 3
    assert rej["command_long.param2.nonfinite"] == 2
    assert rej["command_long.event_params.nonfinite"] == 5
    # 9.5 is not servo 9 (the old int() truncation took it as 9): only the good one fires
    assert "drogue" in summary["fc_events"]
    assert summary["fc_events"]["drogue"] >= sent["t_good"]
    ev = strict_lines(run)
    cmds = [e for e in ev if e["event"] == "fc_command"]
    assert len(cmds) == 7
    first = cmds[0]
    assert first["params"][0] is None and first["nonfinite"] == ["params.0"]
    assert first["params"][1] == 1900.0
    assert cmds[3]["nonfinite"] == ["params.1"]
    assert [e for e in ev if e["event"] == "fc_event"][0]["what"] == "drogue"


def test_statustext_control_chars_and_non_utf8_are_escaped_and_counted(tmp_path):
    path = rocket_copy(tmp_path, "canard-controlled.toml")
    codec = new_codec(1, 1)

    def hook(peer, session):
        when_tick(session, 200)
        peer.fc.inject(
            statustext(codec, 3, b"\x1b[2J\x1b]0;owned\x07cleared")
            + statustext(codec, 99, b"\xff\xfe bad bytes")
            + statustext(codec, 6, b"plain")
        )

    summary, run = fly_session(
        path, tmp_path / "runs", FC, peer_hook=hook, clock="lockstep", duration_s=0.8
    )
    assert summary["ended"] == "completed"
    texts = [e for e in strict_lines(run) if e["event"] == "statustext"]
    mine = {e["text"]: e["severity"] for e in texts}
    assert mine["\\x1b[2J\\x1b]0;owned\\x07cleared"] == 3
    assert mine["\ufffd\ufffd bad bytes"] == 7  # 99 is no MAV_SEVERITY: shown as DEBUG
    assert mine["plain"] == 6
    assert not any(ord(c) < 0x20 for e in texts for c in e["text"])
    rej = summary["fc_rejected"]
    assert rej["statustext.text.control"] == 1
    assert rej["statustext.text.undecodable"] == 1
    assert rej["statustext.severity.range"] == 1


def hostile_burst(codec, n: int, seed: int) -> bytes:
    """``n`` frames: COMMAND_LONG with NaN/inf/huge params, STATUSTEXT with escapes."""
    vals = (NAN, INF, -INF, 3.4e38, -3.4e38, 9.0, 1900.0)
    out = []
    for i in range(n):
        j = seed + i
        if j % 2:
            params = [vals[(j + k) % len(vals)] for k in range(7)]
            out.append(command_long(codec, (183, 208, 400, 0xFFFF)[j % 4], *params))
        else:
            out.append(statustext(codec, j % 256, b"\x1b[31m\xff flood %d\x07" % j))
    return b"".join(out)


FLOOD_BURSTS = 60  # bursts of 200 hostile frames, one every 40 ticks from tick 100


def test_flood_of_hostile_commands_leaves_events_jsonl_strict_and_bounded(tmp_path):
    path = rocket_copy(tmp_path, "canard-controlled.toml")
    codec = new_codec(1, 1)
    seen = {}

    def hook(peer, session):
        # 12,000 frames over 2,360 ticks of a 3,000-tick lockstep run: placed on the run's
        # ticks, not on wall time, so the flood is the same however fast the machine is
        seen["fc"] = peer.fc
        for i in range(FLOOD_BURSTS):
            when_tick(session, 100 + 40 * i)
            peer.fc.inject(hostile_burst(codec, 200, 200 * i))

    summary, run = fly_session(
        path, tmp_path / "runs", FC, peer_hook=hook, clock="lockstep", duration_s=3.0
    )
    assert summary["ended"] == "completed"
    ev = strict_lines(run)  # every line strict JSON
    received = summary["link"]["received"]
    n_cmd = received.get("COMMAND_LONG", 0)
    n_txt = received.get("STATUSTEXT", 0)
    # the link decodes a flood only up to its frame budget and counts the rest unread
    # (links.mavlink.link): every frame on the wire is one or the other. All injected
    # frames went out before the run's last answers, which came after them on the
    # stream; of the FC's own frames, the last few may still be in flight at the end
    injected = 200 * FLOOD_BURSTS
    own = sum(seen["fc"].counters.as_dict()["sent"].values())
    accounted = sum(received.values()) + summary["link"]["flood_dropped_frames"]
    assert injected <= accounted <= injected + own, (accounted, injected, own)
    # what it decodes is still far beyond the log's limit: between two bursts the 10
    # HIL_SENSORs credit 4 frames each (FRAMES_PER_SENSOR) and their answers take 10,
    # so each burst gets at least 30 decoded whatever the wall clock adds: >= 1,800
    assert n_cmd + n_txt >= 30 * FLOOD_BURSTS > 10 * (BURST + RATE * summary["sim_time_s"])
    log = summary["events_log"]
    # every frame is accounted for: written as an event, or counted as suppressed
    lines = {k: sum(1 for e in ev if e["event"] == k) for k in ("fc_command", "statustext")}
    sup = log["suppressed_by_kind"]
    assert lines["fc_command"] + sup["fc_command"] == n_cmd
    assert lines["statustext"] + sup["statustext"] == n_txt
    reported = {}
    for e in ev:
        if e["event"] == "suppressed":
            for k, v in e["counts"].items():
                reported[k] = reported.get(k, 0) + v
    assert reported == sup  # the periodic records add up to the summary's totals
    # bounded: per kind the burst plus RATE a second of run time; a suppressed record at
    # most once a second (plus the last one at close)
    sim = summary["sim_time_s"]
    for k in ("fc_command", "statustext"):
        assert lines[k] <= BURST + RATE * sim + 1
    n_sup = sum(1 for e in ev if e["event"] == "suppressed")
    assert n_sup <= sim / REPORT_S + 2
    assert (run / "events.jsonl").stat().st_size < 100_000
    # the NaN/inf param1 refused: at least those among the commands logged in full
    # (the log's first BURST), at most every command decoded
    cmds = [e for e in ev if e["event"] == "fc_command"]
    logged = sum(1 for e in cmds if "params.0" in e.get("nonfinite", []))
    assert 0 < logged <= summary["fc_rejected"]["command_long.param1.nonfinite"] <= n_cmd


@pytest.mark.parametrize(
    "content",
    [
        f"{2**64 - 5}\n",  # near 2^64: every later run crashed encoding time_usec
        f"{MAX_FLOOR_US + 1}\n",
        "-5\n",
        "12ab\n",
        "\xff\xfe garbage",
        "",
        "9" * 5000,
    ],
)
def test_corrupt_time_floor_is_reported_and_replaced(tmp_path, content):
    floor = tmp_path / TIME_FLOOR_FILE
    floor.write_bytes(content.encode("latin-1"))
    before = int(time.monotonic() * 1e3) * 1000
    base, problem = time_base(floor, 4000)
    after = int(time.monotonic() * 1e3) * 1000
    assert problem is not None and str(floor) in problem
    # ignored: the base is the monotonic clock at the call, in whole ms, as with no floor
    assert before <= base <= after


def test_floor_a_year_ahead_of_the_clock_is_corrupt_one_hour_ahead_is_kept(tmp_path):
    floor = tmp_path / TIME_FLOOR_FILE
    now_us = int(time.monotonic() * 1e6)
    floor.write_text(f"{now_us + 400 * 86400 * 10**6}\n")
    assert time_base(floor, 4000)[1] is not None
    ahead = now_us + 3600 * 10**6  # a lockstep run ahead of the wall clock: legitimate
    floor.write_text(f"{ahead}\n")
    assert time_base(floor, 4000) == (ahead + 4000, None)


def test_run_in_a_folder_with_a_floor_near_2_64_completes_and_rewrites_it(tmp_path):
    path = rocket_copy(tmp_path, "canard-controlled.toml")
    runs = tmp_path / "runs"
    runs.mkdir()
    floor = runs / TIME_FLOOR_FILE
    floor.write_text(f"{2**64 - 1000}\n")
    said = []
    for _ in range(2):  # the second run starts from what the first one left
        summary, run = fly_session(path, runs, FC, clock="lockstep", duration_s=0.3)
        assert summary["ended"] == "completed"
        value = int(floor.read_text())
        assert 0 < value < MAX_FLOOR_US
        ev = strict_lines(run)
        said.append([e["text"] for e in ev if e["event"] == "message" and "floor" in e["text"]])
        assert ev[0]["time_base_us"] < value  # the floor kept ahead of what this run sent
    assert len(said[0]) == 1 and "out of range" in said[0][0]
    assert said[1] == []  # replaced by a sane floor: the next run takes it silently


def test_nan_inf_and_huge_actuator_controls_never_reach_the_physics(tmp_path):
    path = rocket_copy(tmp_path, "canard-controlled.toml")
    codec = new_codec(1, 1)
    hostile = [INF, -INF, NAN, 3.4e38] + [0.0] * 12

    before = {}

    def hook(peer, session):
        when_tick(session, 200)
        # five answers of its own carry them, each at its HIL_SENSOR's time_usec (flown,
        # so the actuator map must refuse them); five more frames stamped with the wall
        # clock answer no HIL_SENSOR (lockstep drops them as stale, links.mavlink.
        # answer_rule). Stale before them: an answer late at the start, if any
        stale = session.fc.answers.stale
        before["n"] = stale["older"] + stale["newer"]
        peer.fc.poison(5, hostile)
        frames = [
            mavlink.MAVLink_hil_actuator_controls_message(
                int(time.monotonic() * 1e6), hostile, 0x80, 1
            ).pack(codec)
            for _ in range(5)
        ]
        peer.fc.inject(b"".join(frames))

    summary, run = fly_session(
        path,
        tmp_path / "runs",
        FC,
        peer_hook=hook,
        fc_factory=HostileFlightController,
        clock="lockstep",
        duration_s=1.0,
    )
    assert summary["ended"] == "completed"
    stale = summary["link"]["lockstep_stale_answers"]
    assert stale["older"] + stale["newer"] - before["n"] == 5 and stale["zero"] == 0
    amap = summary["actuator_map"]
    # each hostile message seen at least once (a message in force counts each tick it maps)
    assert amap["nan"] >= 1 and amap["inf"] >= 2 and amap["clamped"] >= 1
    assert set(amap["nonfinite_by_channel"]) == {"0", "1", "2"}
    st = state(run)
    full = math.radians(10.0)  # the canards' max_deflection_deg: the largest command
    stop = math.radians(15.0)  # the [servo] travel: what an overshoot can reach
    for i in range(8):
        assert np.all(np.isfinite(st[f"cmd_{i}"])) and np.all(np.abs(st[f"cmd_{i}"]) <= full)
        assert np.all(np.isfinite(st[f"defl_{i}"])) and np.all(np.abs(st[f"defl_{i}"]) <= stop)
    for col in ("p", "q", "r", "u", "v", "w"):
        assert np.all(np.isfinite(st[col]))

"""What-ifs and other sources: a heavier rocket on recorded commands (open and closed
loop), two runs side by side with a plot, and a .tlog replayed on its rocket file.
"""

import json
import math

import pytest

from hil.cli import main
from hil.replays.replay import load_run
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import rocket_copy
from tests.test_replay import run_cli

TAIL = MockFcConfig(arm_after_s=0.0)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    """A model-rocket run to past apogee (5.5 s) and the same rocket 20 g heavier."""
    tmp = tmp_path_factory.mktemp("model")
    path = rocket_copy(tmp, "model-subsonic.toml")
    (tmp / "heavy").mkdir()
    heavy = rocket_copy(
        tmp / "heavy",
        "model-subsonic.toml",
        replace=(("dry_mass = 0.055", "dry_mass = 0.075"),),
    )
    run = run_cli(tmp, path, "--clock", "fast", "--duration", "7", "--seed", "3", cfg=TAIL)
    return tmp, path, heavy, run


def out_json(capsys, *args: str) -> dict:
    capsys.readouterr()
    assert main(list(args)) == 0
    return json.loads(capsys.readouterr().out)


def test_heavier_rocket_open_loop_flies_lower(model, capsys):
    tmp, _, heavy, run = model
    out = out_json(capsys, "replay", str(run), "--against", str(heavy), "--json")
    assert out["closed_loop"] is False and "needs the flight computer" in out["note"]
    rec = out["recorded"]["apogee_m"]
    # same impulse on 36 % more dry mass (0.055 -> 0.075 kg, ~0.08 kg total at
    # burnout): a clearly lower apogee, and the flights part by at least that much
    assert out["changed"]["apogee_m"] < rec - 10.0
    assert out["difference"]["apogee_m"] == pytest.approx(out["changed"]["apogee_m"] - rec)
    assert out["difference"]["max_position_difference_m"] >= -out["difference"]["apogee_m"] - 1.0
    capsys.readouterr()
    assert main(["replay", str(run), "--against", str(heavy)]) == 0
    text = capsys.readouterr().out
    assert "closed-loop what-if" in text and "--with-mock-fc" in text and "apogee" in text


def test_heavier_rocket_closed_loop_with_the_mock_fc(model, capsys, tmp_path):
    _, _, heavy, run = model
    out = out_json(
        capsys, "replay", str(run), "--against", str(heavy), "--with-mock-fc", "--json",
        "--log", str(tmp_path / "refly"),
    )  # fmt: skip
    assert out["closed_loop"] is True
    new = load_run(out["runs"][1])
    # the refly used the record's seed, launch trigger and duration, in fast clock
    old = load_run(run)
    for key in ("seed", "launch_on", "duration_s", "rate_hz"):
        assert new.meta[key] == old.meta[key]
    assert new.meta["clock"] == "fast"
    assert out["difference"]["apogee_m"] < -10.0
    assert out["difference"]["max_position_difference_m"] > 10.0


def test_compare_two_runs_with_a_plot(model, capsys, tmp_path):
    tmp, path, heavy, run = model
    other = run_cli(tmp, heavy, "--clock", "fast", "--duration", "7", "--seed", "3", cfg=TAIL)
    png = tmp_path / "two.png"
    out = out_json(
        capsys, "replay", str(run), "--compare", str(other), "--plot", str(png), "--json"
    )
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    a, b = out["figures"]["a"], out["figures"]["b"]
    assert out["difference"]["apogee_m"] == pytest.approx(b["apogee_m"] - a["apogee_m"])
    assert b["apogee_m"] < a["apogee_m"]
    # a run against itself: no difference at all
    same = out_json(capsys, "replay", str(run), "--compare", str(run), "--json")
    assert same["difference"]["max_position_difference_m"] == 0.0
    assert same["difference"]["apogee_m"] == 0.0


def test_tlog_replay_is_close_to_the_recorded_flight(tmp_path, capsys):
    from tests.test_replay import CANARD

    path = rocket_copy(tmp_path, "canard-controlled.toml")
    run = run_cli(
        tmp_path, path, "--clock", "lockstep", "--duration", "3", "--seed", "6",
        "--launch-on", "arm", cfg=CANARD,
    )  # fmt: skip
    # the session launched at the tick it took up the first armed answer; in lockstep
    # that is one step after it, unless the session was still free-wheeling (before the
    # FC's first answer it does not wait). Launch the tlog flight at that same instant:
    # (launch tick's time_usec - first HIL_ACTUATOR_CONTROLS time_usec).
    import json

    from pymavlink import mavutil

    events = [json.loads(x) for x in (run / "events.jsonl").read_text().splitlines()]
    base = next(e for e in events if e["event"] == "time_base")
    launch = next(e for e in events if e["event"] == "launch")
    mlog = mavutil.mavlink_connection(str(run / "telemetry.tlog"))
    first = mlog.recv_match(type="HIL_ACTUATOR_CONTROLS").time_usec
    mlog.close()
    launch_at = (base["time_base_us"] + launch["tick"] * base["dt_us"] - first) / 1e6
    out = out_json(
        capsys, "replay", str(run / "telemetry.tlog"), "--config", str(path), "--seed", "6",
        "--launch-at", f"{launch_at:.6f}", "--json",
    )  # fmt: skip
    assert out["time_source"] == "time_usec"
    assert out["messages"] > 600  # one answer per 250 Hz HIL_SENSOR over ~3 s
    rec = load_run(run)
    i_l, i_t, i_n = rec.col("launched"), rec.col("t_flight_s"), rec.col("n")
    flown = [r for r in rec.rows if r[i_l] == 1.0]
    t_end = out["flight_time_s"]
    row = min(flown, key=lambda r: abs(r[i_t] - t_end))
    assert abs(row[i_t] - t_end) < 0.0015
    gap = math.dist(out["final_position_ned_m"], row[i_n : i_n + 3])
    # not bit-identical in general: the tlog says when the FC sent each output (its
    # time_usec), not at which tick the simulator took it up; holding each message from
    # its own time matches the session only when every answer came back before the
    # next tick. A looser bound than that: after ~3 s of a boost to ~300 m/s, a metre
    assert gap < 1.0
    s = out["summary"]
    assert s["rail_exit_speed_mps"] == pytest.approx(rec.summary["rail_exit_speed_mps"], rel=1e-3)
    assert s["max_speed_mps"] == pytest.approx(rec.summary["max_speed_mps"], rel=0.01)

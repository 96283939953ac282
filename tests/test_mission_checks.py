"""Missions are checked before they fly (expectation keys, servo names, commands, the
clock against the servos), the summary's keys are the ones a mission may expect on, and
an interrupted mission or run says so and exits 130 (SIGTERM: 143)."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

from hil.cli import main
from hil.missions.mission_file import SCORECARD_KEYS, SUMMARY_KEYS
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import CONFIGS, cli, free_port, wait_for_state_rows
from tests.test_mission_run import write_mission
from tests.test_replay import FcThread

FLY = '[[expect]]\nkey = "fc_armed"\nequals = true\n'


def _refused(tmp_path: Path, capsys, body: str, **kw) -> str:
    path = write_mission(tmp_path, body, **kw)
    capsys.readouterr()
    out = tmp_path / "runs"
    rc = main(["mission", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert path.name in err
    assert not out.exists() or not list(out.iterdir())  # no run folder: nothing flew
    return err


@pytest.mark.parametrize(
    ("key", "nearest"),
    [
        ("apogee_mm", "apogee_m"),
        ("max_mach_number", "max_mach"),
        ("realtime.overun_pct", "overrun_pct"),
        ("servo_health_counts.node-ofline", "node-offline"),
        ("sensor_dropped.magnet", "mag"),
    ],
)
def test_an_unknown_expectation_key_is_refused_with_the_nearest_one(tmp_path, capsys, key, nearest):
    err = _refused(tmp_path, capsys, f'[[expect]]\nkey = "{key}"\nmin = 1.0\n')
    assert key in err and f"did you mean {nearest!r}" in err


def test_the_refusal_lists_the_valid_keys(tmp_path, capsys):
    err = _refused(tmp_path, capsys, '[[expect]]\nkey = "apogee_mm"\nmin = 1.0\n')
    for k in ("apogee_m", "max_alpha_deg", "realtime_held", "link_loss_s"):
        assert k in err


def test_a_continuous_key_typo_names_the_nearest_quantity(tmp_path, capsys):
    body = '[[expect]]\nkey = "alpa_deg"\nmax = 1.0\ncontinuous = true\n'
    assert "did you mean 'alpha_deg'" in _refused(tmp_path, capsys, body)


def test_realtime_held_is_a_key_missions_can_expect_on(tmp_path):
    from hil.missions.mission_file import load_mission

    path = write_mission(tmp_path, '[[expect]]\nkey = "realtime_held"\nequals = true\n')
    (e,) = load_mission(path).expectations
    assert e.key == "realtime_held" and e.equals is True


def test_a_bad_servo_name_is_refused_before_the_flight(tmp_path, capsys):
    body = '[[event]]\nwhen = "t = 3"\ndo = "servo-stuck"\nservo = "canards[7]"\n' + FLY
    err = _refused(tmp_path, capsys, body)
    assert "event[0]" in err and "canards[7]" in err and "canard-controlled.toml" in err
    assert "canards[0], canards[1], canards[2], canards[3]" in err


def test_a_servo_fault_the_servo_model_cannot_take_needs_loopback_servos(tmp_path, capsys):
    # without CAN the simulated servo model takes servo-stuck and servo-clear only
    body = '[[event]]\nwhen = "t = 3"\ndo = "servo-slow"\nservo = "canards[0]"\n' + FLY
    err = _refused(tmp_path, capsys, body, can=False)
    assert "loopback servos" in err and "mock_servos" in err
    assert "servo-stuck and servo-clear only" in err


def test_a_stuck_model_servo_names_a_movable_fin(tmp_path, capsys):
    body = '[[event]]\nwhen = "t = 3"\ndo = "servo-stuck"\nservo = "tail[4]"\n' + FLY
    err = _refused(tmp_path, capsys, body, can=False)
    assert "'tail[4]' is not a movable fin" in err and "canards[0]" in err


def test_an_unknown_command_is_refused_with_the_nearest_name(tmp_path, capsys):
    body = '[[event]]\nwhen = "t = 1"\ndo = "command"\ncommand = "MAV_CMD_DO_PARACHUTES"\n'
    err = _refused(tmp_path, capsys, body + FLY)
    assert "did you mean 'MAV_CMD_DO_PARACHUTE'" in err


def test_a_bias_of_the_wrong_shape_is_refused(tmp_path, capsys):
    body = '[[event]]\nwhen = "t = 1"\ndo = "sensor-bias"\nsensor = "mag"\nvalue = [1.0, 2.0]\n'
    assert "a list of 3 numbers" in _refused(tmp_path, capsys, body + FLY)


def test_lockstep_with_multicast_servos_is_refused_before_connecting(tmp_path, capsys):
    path = write_mission(tmp_path, FLY)
    text = path.read_text().replace("[mission]\n", '[mission]\nclock = "lockstep"\n')
    text = text.replace('url = "virtual:', 'mock_servos = false\nurl = "udp_multicast:239.74.163.')
    path.write_text(text)
    capsys.readouterr()
    assert main(["mission", str(path), "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert 'clock = "lockstep"' in err and "udp_multicast" in err and "real time only" in err
    assert not (tmp_path / "runs").exists()


def test_the_summary_holds_exactly_the_keys_a_mission_may_expect_on(tmp_path, capsys):
    body = '[[expect]]\nkey = "ticks"\nmin = 1\n'
    path = write_mission(tmp_path, body, rocket="model-subsonic.toml", can=False)
    path.write_text(path.read_text().replace("[mission]\n", "[mission]\nduration = 1.0\n"))
    capsys.readouterr()
    rc = main(["mission", str(path), "--out", str(tmp_path / "runs"), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0, out
    keys = set(out["summary"]) - {"passed", "expectations"}
    assert keys - set(SUMMARY_KEYS) == set()  # every summary key can be expected on
    # and each exists (can: with CAN servos; the scorecard's when an expectation names one)
    assert set(SUMMARY_KEYS) - keys == {"can", "scorecard_error", *SCORECARD_KEYS}
    assert out["summary"]["realtime_held"] is None  # a fast run holds no real time


# -- interrupted -----------------------------------------------------------------------------


@pytest.mark.parametrize(("sig", "rc", "said"), [(signal.SIGINT, 130, "interrupted"),
                                                 (signal.SIGTERM, 143, "terminated")])  # fmt: skip
def test_an_interrupted_mission_exits_130_and_says_so(tmp_path, sig, rc, said):
    # on the pad (the FC never arms) for a long while: interrupted mid-session
    body = '[fc]\narm_after = "never"\n' + FLY
    path = write_mission(tmp_path, body, rocket="model-subsonic.toml", can=False)
    path.write_text(path.read_text().replace("[mission]\n", "[mission]\nduration = 900.0\n"))
    log = tmp_path / "runs"
    p = cli("mission", str(path), "--out", str(log))
    try:
        wait_for_state_rows(log, p)
        p.send_signal(sig)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == rc, err
    assert "Traceback" not in err and said in err
    assert "FAIL" not in out and "not judged" in out
    assert out.rstrip().endswith("interrupted")
    (run,) = [d for d in log.iterdir() if d.is_dir()]
    assert json.loads((run / "summary.json").read_text())["ended"] == said


def test_an_interrupted_run_prints_a_summary_that_says_so(tmp_path):
    port = free_port()
    log = tmp_path / "runs"
    p = cli(
        "run", str(CONFIGS / "model-subsonic.toml"), "--fc", f"tcpin:127.0.0.1:{port}",
        "--clock", "fast", "--launch-on", "arm", "--duration", "900", "--log", str(log),
        "--quiet", "--wait-peer", "30",
    )  # fmt: skip
    fc = FcThread(port, MockFcConfig(arm_after_s=None))  # never arms: the run stays on the pad
    try:
        wait_for_state_rows(log, p)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        fc.close()
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    first = out.splitlines()[0]
    assert first.startswith("INTERRUPTED (Ctrl-C) at ") and "never launched" in first

"""Campaigns with the flight computer in the loop: every flight a lockstep session against
the loopback FC (or a program), faults drawn per flight, expectations over the
distribution of the outcomes, worst flights each with a mission file that re-flies it."""

import csv
import json
import os
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from hil.cli import main

CONFIGS = Path(__file__).resolve().parent.parent / "configs"

# every mock option the flights depend on set here, not left to mock-fc's defaults
MOCK = """
[campaign.fc]
kind = "mock"
rate_hz = 250.0
placement = "canard"
fins = "0:0,1:90,2:180,3:270"
kp = 0.02
kq = 0.0
kr = 0.0
arm_after = 0.0
drogue_channel = 8
telemetry_hz = 0.0
"""


def _inputs(out: Path) -> list[dict]:
    with (out / "inputs.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def _baro_bias_campaign(tmp_path: Path, flights: int) -> Path:
    # The model rocket for 1 s of flight; a barometer bias (+50 m worth: 600 Pa low)
    # drawn in about half the flights (probability 0.5) from 0.3..0.5 s on. Every
    # biased HIL_SENSOR is counted (sensor_biased.baro: about 250 Hz x 0.6 s, none in a
    # flight without the fault), so "sensor_biased.baro max 0" is broken by exactly the
    # flights that drew the bias.
    path = tmp_path / "c.toml"
    path.write_text(
        f'[campaign]\nrocket = "{CONFIGS / "model-subsonic.toml"}"\nflights = {flights}\n'
        "seed = 3\nuntil = 1.0\n"
        + MOCK.replace('placement = "canard"\n', "").replace('fins = "0:0,1:90,2:180,3:270"\n', "")
        + '[campaign.faults."sensor.baro"]\nkind = "bias"\nprobability = 0.5\n'
        "at_s = {uniform = [0.3, 0.5]}\nvalue = -600.0\n"
        '[campaign.expect]\n"sensor_biased.baro" = {max = 0}\n'
        '"fc_armed" = {equals = true, share_min = 1.0}\n'
        '[vary."mass.dry_mass"]\nsigma = 0.002\n'
    )
    return path


def test_baro_biases_break_the_expectation_on_exactly_those_flights_and_a_repro_refiles(
    tmp_path, capsys
):
    out, junit = tmp_path / "out", tmp_path / "c.xml"
    rc = main(
        ["campaign", str(_baro_bias_campaign(tmp_path, 4)), "--workers", "2", "--json"]
        + ["--out", str(out), "--junit", str(junit)]
    )
    s = json.loads(capsys.readouterr().out)
    drawn = {int(r["flight"]) for r in _inputs(out) if r["fault.sensor.baro.bias"] != ""}
    assert 0 < len(drawn) < 4  # seed 3 draws the fault in some flights only
    assert rc == 1  # a failed expectation
    e = s["expectations"]["sensor_biased.baro max 0"]
    assert e["verdict"] == "FAIL" and e["breaking"] == len(drawn) and e["flights"] == 4
    assert s["expectations"]["fc_armed == True share >= 1"]["verdict"] == "PASS"
    worst = s["worst_flights"]
    assert {w["flight"] for w in worst} == drawn
    assert all(w["value"] > 0 for w in worst)
    # run folders kept for the failing flights only; every flight keeps its mission file
    for i in range(4):
        folder = out / "flights" / f"flight-{i:05d}"
        runs = [p for p in folder.iterdir() if p.is_dir()]
        assert (folder / "mission.toml").is_file()
        assert len(runs) == (1 if i in drawn else 0)
    assert sorted(s["kept_runs"]) == sorted(drawn)
    # JUnit: a case per expectation and per failing flight
    cases = ET.parse(junit).getroot().findall("testcase")
    names = sorted(c.get("name") for c in cases)
    assert len(cases) == 2 + len(drawn)
    assert sum(1 for c in cases if c.find("failure") is not None) == 1 + len(drawn)
    assert "fc_armed == True share >= 1" in names
    # the repro re-flies its flight alone, bit for bit in every outcome
    from hil.campaign.fc_flight import outcomes_of
    from hil.campaign.spec import load_campaign

    w = worst[0]
    with (out / "outputs.csv").open(newline="") as fh:
        row = next(r for r in csv.DictReader(fh) if int(r["flight"]) == w["flight"])
    again_dir = tmp_path / "again"
    assert main(["mission", w["mission_file"], "--json", "--out", str(again_dir)]) == 1
    again = json.loads(capsys.readouterr().out)
    expect = load_campaign(tmp_path / "c.toml").expect
    assert outcomes_of(again["summary"], expect) == json.loads(row["outcomes"])


def test_until_apogee_and_the_outcomes_table(tmp_path, capsys):
    # to apogee + 1 s: the flight ends on the first tick at or after that; the model
    # rocket's file gives the flight computer no deployment channel ([events] has none),
    # so its drogue is fired by the simulator at apogee, above the pad
    path = tmp_path / "c.toml"
    path.write_text(
        f'[campaign]\nrocket = "{CONFIGS / "model-subsonic.toml"}"\nflights = 1\n'
        'until = "apogee + 1"\n' + MOCK
    )
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--workers", "1", "--json", "--out", str(out)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["failed"] == [] and s["fc"]["fates"] == {"ok": 1}
    with (out / "outcomes.csv").open(newline="") as fh:
        row = next(csv.DictReader(fh))
    t_end, t_apogee = float(row["t_end_s"]), float(row["t_apogee_s"])
    assert 1.0 <= t_end - t_apogee <= 1.0 + 0.02  # the end event's tick after apogee + 1
    assert row["chutes_fired_by.drogue"] == "simulator"
    assert float(row["deployment_altitude_m.drogue"]) > 0.0


def test_until_main_ends_its_seconds_after_the_main_chute(tmp_path, capsys):
    # the model rocket with a main chute 1 s after burnout (C6: 1.9 s), flown to main +
    # 0.5: the flight ends on the first tick at or after the main's deployment + 0.5 s
    text = (CONFIGS / "model-subsonic.toml").read_text()
    text = text.replace('"motors/rh-c6.eng"', f'"{CONFIGS / "motors" / "rh-c6.eng"}"')
    rocket = tmp_path / "r.toml"
    rocket.write_text(text + '\n[recovery.main]\ncd_area = 0.3\ntrigger = "burnout"\ndelay = 1.0\n')
    path = tmp_path / "c.toml"
    path.write_text(f'[campaign]\nrocket = "{rocket}"\nflights = 1\nuntil = "main + 0.5"\n' + MOCK)
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--workers", "1", "--json", "--out", str(out)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["failed"] == [] and s["fc"]["fates"] == {"ok": 1}
    with (out / "outcomes.csv").open(newline="") as fh:
        row = next(csv.DictReader(fh))
    t_end, t_main = float(row["t_end_s"]), float(row["chutes_deployed_s.main"])
    assert 0.5 <= t_end - t_main <= 0.5 + 0.02  # 250 Hz ticks: within 4 ms, 20 allowed
    mission = (out / "flights" / "flight-00000" / "mission.toml").read_text()
    assert 'when = "after main + 0.5"' in mission


def test_refused_configurations(tmp_path, capsys):
    rocket = CONFIGS / "model-subsonic.toml"
    path = tmp_path / "c.toml"
    path.write_text(
        f'[campaign]\nrocket = "{rocket}"\n[campaign.expect]\n"apogee_m" = {{p99_max = 1}}\n'
    )
    assert main(["campaign", str(path)]) == 2
    assert "need the flight computer in the loop" in capsys.readouterr().err
    path.write_text(
        f'[campaign]\nrocket = "{rocket}"\n[campaign.expect]\n"apogee_mm" = {{p99_max = 1}}\n'
    )
    assert main(["campaign", str(path), "--fc", "mock"]) == 2
    assert "did you mean 'apogee_m'" in capsys.readouterr().err
    path.write_text(
        f'[campaign]\nrocket = "{rocket}"\n[campaign.faults."servo.x"]\nkind = "stuk"\n'
    )
    assert main(["campaign", str(path), "--fc", "mock"]) == 2
    assert "stuck" in capsys.readouterr().err
    # a flight computer kept between flights: refused, with why
    path.write_text(f'[campaign]\nrocket = "{rocket}"\n[campaign.fc]\nreuse = true\n')
    assert main(["campaign", str(path), "--fc", "mock"]) == 2
    err = capsys.readouterr().err
    assert "reuse" in err and "not supported" in err and "reuse = false" in err
    assert len(err.strip().splitlines()) == 1
    # Dask workers with a flight computer: refused in one line before anything flies
    path.write_text(f'[campaign]\nrocket = "{rocket}"\nflights = 2\n')
    args = ["campaign", str(path), "--fc", "mock", "--scheduler", "tcp://127.0.0.1:1"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--scheduler with a flight computer" in err and "not supported yet" in err


# -- flight computers that are programs --------------------------------------------------

# A stand-in flight computer: the loopback FC in a process of its own, which ends itself
# (crash: exit status 3) or stops dead (hang: SIGSTOP) after 0.5 s of sensor time, so
# the fault falls mid-flight whatever the machine's speed.
STAND_IN = """
import os, signal, sys, threading
from links.mocks.mock_fc import MockFcConfig, MockFlightController

port, fate = int(sys.argv[1]), sys.argv[2]
fc = MockFlightController(f"tcp:127.0.0.1:{port}", MockFcConfig(arm_after_s=0.0, lockstep=True))
stop = threading.Event()
threading.Thread(target=fc.run, kwargs={"stop": stop}, daemon=True).start()
while not stop.wait(0.005):
    if fc.sim_time_s >= 0.5:
        print("stand-in: giving up at", fc.sim_time_s, file=sys.stderr, flush=True)
        if fate == "crash":
            os._exit(3)
        os.kill(os.getpid(), signal.SIGSTOP)
"""


def _command_campaign(tmp_path: Path, command: str, flights: int = 1) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(
        f'[campaign]\nrocket = "{CONFIGS / "model-subsonic.toml"}"\nflights = {flights}\n'
        "until = 3.0\n[campaign.fc]\n"
        f"command = {json.dumps(command)}\nrate_hz = 250.0\n"
        "startup_timeout_s = 20.0\nanswer_timeout_s = 1.0\n"
        '[campaign.expect]\n"fc_fate" = {equals = "ok"}\n'
    )
    return path


@pytest.mark.parametrize(
    ("fate", "command"),
    [
        ("crashed", "{py} {script} {{port}} crash"),
        ("hung", "{py} {script} {{port}} hang"),
        ("refused", "/nonexistent/flight-computer --port {{port}}"),
    ],
)
def test_a_flight_computer_that_fails_is_the_flights_outcome(tmp_path, capsys, fate, command):
    script = tmp_path / "stand_in.py"
    script.write_text(STAND_IN)
    cmd = command.format(py=sys.executable, script=script)
    out = tmp_path / "out"
    env_path = str(Path(__file__).resolve().parent.parent)
    os.environ["PYTHONPATH"] = env_path + os.pathsep + os.environ.get("PYTHONPATH", "")
    try:
        rc = main(
            ["campaign", str(_command_campaign(tmp_path, cmd)), "--workers", "1", "--json"]
            + ["--out", str(out)]
        )
    finally:
        os.environ["PYTHONPATH"] = os.environ["PYTHONPATH"].split(os.pathsep, 1)[1]
    s = json.loads(capsys.readouterr().out)
    assert rc == 1, s
    assert s["fc"]["fates"] == {fate: 1}
    assert s["expectations"]["fc_fate == 'ok' share >= 1"]["verdict"] == "FAIL"
    with (out / "outputs.csv").open(newline="") as fh:
        row = next(csv.DictReader(fh))
    o = json.loads(row["outcomes"])
    assert o[f"fc_{fate}"] is True and o["fc_fate"] == fate
    assert row["status"] == "failed"
    if fate == "crashed":
        assert o["fc_exit_code"] == 3 and "giving up" in o["fc_stderr_tail"]
    if fate == "refused":
        assert o["fc_exit_code"] == 127 and "not found" in o["fc_stderr_tail"]


@pytest.mark.soak
def test_twenty_flights_stuck_canard_two_slots_and_one_slot_fly_the_same(tmp_path, capsys):
    # The canard rocket for 2.5 s of flight with a canard stuck at +5 deg drawn in some
    # flights (probability 0.3) at 0.5..1 s. The rocket is aerodynamically roll-neutral
    # and the FC damps roll, so an unfaulted flight rolls at ~1e-13 deg/s (round-off); a
    # stuck canard at 5 deg near Mach 0.9 spins it past 300 deg/s within the 1.5 s left
    # (measured 337), so "max_roll_rate_dps max 50" is broken by exactly the faulted ones.
    path = tmp_path / "c.toml"
    path.write_text(
        f'[campaign]\nrocket = "{CONFIGS / "canard-controlled.toml"}"\nflights = 20\n'
        "seed = 11\nuntil = 2.5\n"
        + MOCK
        + '[campaign.faults."servo.canards[1]"]\nkind = "stuck"\nprobability = 0.3\n'
        "at_s = {uniform = [0.5, 1.0]}\nposition_deg = 5.0\n"
        '[campaign.expect]\n"max_roll_rate_dps" = {max = 50.0}\n'
        '[vary."mass.dry_mass"]\nsigma = 0.01\n'
    )
    two = tmp_path / "two"
    assert main(["campaign", str(path), "--workers", "2", "--json", "--out", str(two)]) == 1
    s = json.loads(capsys.readouterr().out)
    stuck = {int(r["flight"]) for r in _inputs(two) if r["fault.servo.canards[1].stuck"]}
    assert 0 < len(stuck) < 20
    assert {w["flight"] for w in s["worst_flights"]} == stuck
    one = tmp_path / "one"
    shutil.rmtree(one, ignore_errors=True)
    assert main(["campaign", str(path), "--workers", "1", "--out", str(one)]) == 1
    capsys.readouterr()
    assert (one / "inputs.csv").read_bytes() == (two / "inputs.csv").read_bytes()
    assert (one / "outcomes.csv").read_bytes() == (two / "outcomes.csv").read_bytes()

"""A flight computer stages the rocket in HIL sessions: its commands, the own triggers as
fallbacks, the staging faults, the loopback FC's staging, the exact replay.

The expected times come from the shipped configs/two-stage.toml by hand: the booster's
three RH-E30 motors light at 0 and burn 1.30 s (the curve's last point), its
``separation_delay_s`` is 0.3 s, so the simulator's own separation trigger is at 1.60 s;
the sustainer's ``ignition_delay_s`` is 1.0 s after the separation; both [events] have
``fallback_delay_s = 2.0``. The physics steps at 1 kHz (dt = 1 ms), so an event checked
after a step fires on the first tick at or past its due time.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from hil.cli import main
from hil.config import load_rocket
from hil.config.flight_setup import build_simulation, stage_holds
from hil.errors import UserError
from links.mocks.fc_staging import StagingConfig, StagingLogic

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
TWO_STAGE = CONFIGS / "two-stage.toml"
DT = 1e-3
T_OWN_SEPARATION = 1.30 + 0.3  # booster burnout + separation_delay_s
HOLD = 2.0  # [events.*] fallback_delay_s in two-stage.toml
# the sustainer alone: its structure (dry_mass 0.50 kg) and one full RH-F40 (the RASP
# header's total mass, 0.090 kg)
SUSTAINER_FULL_KG = 0.50 + 0.090


def staged_sim(holds: dict[str, float]):
    return build_simulation(load_rocket(TWO_STAGE), stage_hold=holds)


def fly_ticks(sim, n: int, commands: dict[int, str] | None = None) -> dict[int, str | None]:
    """Step ``n`` ticks, firing ``commands`` (tick -> event) before their tick's step, as
    a session does; what each command answered."""
    answers = {}
    for k in range(n):
        if commands and k in commands:
            answers[k] = sim.staging.command(sim, commands[k])
        sim.step(DT)
    return answers


def test_the_rocket_file_maps_both_stage_events_with_their_fallbacks():
    assert stage_holds(load_rocket(TWO_STAGE)) == {"separation": HOLD, "ignition": HOLD}


def test_the_flight_computers_separation_takes_precedence_over_the_own_trigger():
    sim = staged_sim({"separation": HOLD, "ignition": HOLD})
    # at 1.9 s the own trigger (1.6 s) has passed, the fallback (3.6 s) not yet: nothing
    fly_ticks(sim, 1900)
    assert sim.staging.attached == 2 and sim.staging.events == []
    # the flight computer's command at tick 1900 (t = 1.9 s) separates then and there
    answers = fly_ticks(sim, 100, {0: "separation"})
    assert answers == {0: None}
    sep = sim.staging.events[0]
    assert sep["event"] == "separation" and sep["by"] == "flight computer"
    assert sep["t_s"] == pytest.approx(1.9, abs=1e-9)
    assert sim.staging.attached == 1 and len(sim.staging.dropped) == 1
    assert sim.n_fins == 3  # the booster's four fins left with it


def test_the_fallback_fires_each_event_when_the_flight_computer_is_silent():
    sim = staged_sim({"separation": HOLD, "ignition": HOLD})
    fly_ticks(sim, 6700)
    sep, ign = sim.staging.events
    t_sep = T_OWN_SEPARATION + HOLD  # 3.6 s
    assert sep["by"] == "fallback" and t_sep <= sep["t_s"] < t_sep + DT + 1e-9
    t_ign = sep["t_s"] + 1.0 + HOLD  # the sustainer's ignition_delay_s, then the hold
    assert ign["by"] == "fallback" and t_ign - 1e-9 <= ign["t_s"] < t_ign + DT + 1e-9
    assert ign["stage"] == "sustainer" and ign["lit"] is True


def test_without_flight_computer_events_the_simulator_stages_on_its_own_trigger():
    sim = staged_sim({})
    fly_ticks(sim, 2700)
    sep, ign = sim.staging.events
    assert sep["by"] == ign["by"] == "simulator"
    assert T_OWN_SEPARATION <= sep["t_s"] < T_OWN_SEPARATION + DT + 1e-9
    assert sep["t_s"] + 1.0 - 1e-9 <= ign["t_s"] < sep["t_s"] + 1.0 + DT + 1e-9


def test_an_ignition_before_the_separation_does_nothing_and_says_why():
    sim = staged_sim({"separation": HOLD, "ignition": HOLD})
    answers = fly_ticks(sim, 1000, {500: "ignition"})
    assert "still attached" in answers[500]
    assert sim.staging.events == [] and sim.staging.attached == 2


def test_an_air_start_that_fails_keeps_its_propellant_and_gives_no_thrust():
    lit = staged_sim({"separation": HOLD, "ignition": HOLD})
    failed = staged_sim({"separation": HOLD, "ignition": HOLD})
    failed.staging.ignition_fails = True
    for sim in (lit, failed):
        fly_ticks(sim, 2500, {1600: "separation", 2000: "ignition"})
    assert failed.staging.events[1]["lit"] is False and lit.staging.events[1]["lit"] is True
    # 0.5 s into the F40's burn: the failed one has all its propellant and no thrust
    assert failed.model.mass.mass(2.5) == pytest.approx(SUSTAINER_FULL_KG, rel=1e-12)
    assert failed.model.motor.thrust(2.5) == 0.0
    assert lit.model.mass.mass(2.5) < SUSTAINER_FULL_KG - 0.005
    assert lit.model.motor.thrust(2.5) > 30.0  # the curve holds 38..42 N from 0.3 to 0.8 s


def test_a_late_separation_happens_that_much_after_it_fired():
    sim = staged_sim({"separation": HOLD, "ignition": HOLD})
    sim.staging.separation_late = 0.4
    fly_ticks(sim, 2100, {1600: "separation"})
    sep = sim.staging.events[0]
    assert sep["fired_t_s"] == pytest.approx(1.6, abs=1e-9)
    assert 2.0 - 1e-9 <= sep["t_s"] < 2.0 + DT + 1e-9


def test_separation_on_a_one_stage_rocket_is_refused_in_one_line(tmp_path):
    text = (CONFIGS / "model-subsonic.toml").read_text()
    path = tmp_path / "one.toml"
    motor = text.split('thrust_curve = "', 1)[1].split('"', 1)[0]
    text = text.replace(f'"{motor}"', json.dumps(str(CONFIGS / motor)))
    path.write_text(text + "\n[events.separation]\nchannel = 10\n")
    with pytest.raises(UserError) as exc:
        load_rocket(path)
    assert "events.separation" in str(exc.value) and "\n" not in str(exc.value)


# -- the loopback flight computer's staging (no link: its decisions on given samples) ---


def feed(logic: StagingLogic, tilt_deg: float, armed: bool = True) -> list[tuple[float, str]]:
    """250 Hz samples: 0.4 s on the pad (+g), boost (50 m/s^2) to 1.7 s, then coast (a
    drag deceleration); the messages with their times."""
    out = []
    for k in range(1000):
        t = k / 250.0
        ax = 9.81 if t < 0.4 else (50.0 if t < 1.7 else -3.0)
        out += [(t, text) for text, _ in logic.update(t, ax, tilt_deg, armed)]
    return out


def test_the_loopback_fc_inhibits_the_ignition_past_its_tilt_limit():
    logic = StagingLogic(StagingConfig(separation_channel=10, ignition_channel=11))
    said = feed(logic, tilt_deg=30.0)
    # burnout: the third sample under 5 m/s^2 after boost (1.700, 1.704, 1.708 s)
    assert logic.t_burnout == pytest.approx(1.708)
    assert logic.separation_out and logic.t_separation == pytest.approx(2.008, abs=0.0041)
    assert not logic.ignition_out and logic.state == "inhibited"
    texts = [t for _, t in said]
    assert "ignition INHIBITED: tilt 30.0 deg > 20" in texts
    assert all(len(t) <= 50 for t in texts)  # a STATUSTEXT's 50 characters
    controls = [0.0] * 16
    logic.drive(controls)
    assert controls[10] == 1.0 and controls[11] == 0.0


def test_the_loopback_fc_lights_within_its_limit_and_sees_no_thrust():
    logic = StagingLogic(StagingConfig(separation_channel=10, ignition_channel=11))
    said = feed(logic, tilt_deg=8.0)  # the coast never shows the sustainer's thrust
    assert logic.ignition_out and logic.t_ignition == pytest.approx(3.008, abs=0.0041)
    assert logic.lit is False
    (t_no,) = [t for t, text in said if text.startswith("sustainer did not light")]
    assert t_no == pytest.approx(logic.t_ignition + 0.5, abs=0.0041)


def test_the_loopback_fc_inhibits_the_ignition_when_disarmed():
    logic = StagingLogic(StagingConfig(separation_channel=10, ignition_channel=11))
    assert "ignition INHIBITED: not armed" in [t for _, t in feed(logic, 5.0, armed=False)]
    assert not logic.ignition_out


# -- sessions: the loopback FC stages it in lockstep -----------------------------------


def mission(tmp: Path, fc: str, events: str) -> Path:
    path = tmp / "m.toml"
    path.write_text(
        f'[mission]\nrocket = "{TWO_STAGE}"\nclock = "lockstep"\nseed = 5\n'
        f'[fc]\nurl = "mock"\narm_after = 0.0\nannounce_lockstep = true\n{fc}\n{events}'
        '[[expect]]\nkey = "flew"\nequals = true\n'
    )
    return path


def run_mission(capsys, path: Path, tmp: Path) -> dict:
    capsys.readouterr()
    rc = main(["mission", str(path), "--out", str(tmp / "runs"), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0, out
    return out["summary"]


END_AT_4 = '[[event]]\nwhen = "t = 4.0"\ndo = "end"\n'


def test_a_tilted_rocket_gets_no_ignition_and_the_fc_says_why(tmp_path, capsys):
    # the true tilt at the ignition check is about 8 deg (the 87 deg rail, the weathercock
    # into the wind); a 5 deg limit inhibits it. The fallback would light the sustainer
    # at 1.58 + 1.0 + 2.0 s, after the mission's end at 4 s: no ignition at all
    s = run_mission(capsys, mission(tmp_path, "max_tilt_deg = 5.0", END_AT_4), tmp_path)
    assert s["stage_fired_by"] == {"separation": "flight computer"}
    assert s["sustainer_lit"] is None and "ignition" not in s["fc_events"]
    assert any(t.startswith("ignition INHIBITED: tilt") for t in s["fc_statustexts"])


def test_a_silent_flight_computer_leaves_the_separation_to_the_fallback(tmp_path, capsys):
    s = run_mission(capsys, mission(tmp_path, "stage = false", END_AT_4), tmp_path)
    sep = s["stage_events"][0]
    assert sep["by"] == "fallback" and s["fc_events"] == {}
    t_sep = T_OWN_SEPARATION + HOLD
    assert t_sep - 1e-9 <= sep["t_s"] < t_sep + DT + 1e-9
    assert sep["tilt_deg"] < 20.0 and sep["altitude_m"] > 100.0


def test_a_staged_mission_replays_bit_for_bit_and_needs_its_stage_records(tmp_path, capsys):
    s = run_mission(capsys, CONFIGS / "missions" / "two-stage-no-light.toml", tmp_path)
    run = Path(s["run_dir"])
    capsys.readouterr()
    assert main(["replay", str(run), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["identical"] is True and rep["rows_replayed"] == s["ticks"]
    assert rep["stage_commands"] == 2
    # without the staging faults or the FC's stage commands the replay flies another
    # flight: the records are what makes it exact
    for drop in ("stage_fault", "stage_command"):
        other = tmp_path / drop
        shutil.copytree(run, other)
        lines = (other / "events.jsonl").read_text().splitlines()
        kept = [ln for ln in lines if json.loads(ln).get("event") != drop]
        assert len(kept) < len(lines)
        (other / "events.jsonl").write_text("\n".join(kept) + "\n")
        assert main(["replay", str(other), "--json"]) == 1  # not identical
        assert json.loads(capsys.readouterr().out)["identical"] is False, drop


# -- mock-fc's options: staging from --config, the flags over it -----------------------


def mock_fc_staging(*argv: str):
    import argparse

    from hil.commands import mock_fc as cmd

    p = argparse.ArgumentParser()
    cmd.add_arguments(p)
    return cmd._mapping(p.parse_args(["tcp:127.0.0.1:4560", *argv]))["staging"]


def test_mock_fc_stages_a_staged_config_on_its_channels_and_delays():
    # two-stage.toml: [events.separation] channel 10, [events.ignition] channel 11, the
    # booster's separation_delay_s 0.3, the sustainer's ignition_delay_s 1.0
    want = StagingConfig(10, 11, separation_delay_s=0.3, ignition_delay_s=1.0)
    assert mock_fc_staging("--config", str(TWO_STAGE)) == want
    tilted = mock_fc_staging("--config", str(TWO_STAGE), "--max-tilt", "5")
    assert tilted.max_tilt_deg == 5.0 and tilted.separation_channel == 10
    assert mock_fc_staging("--config", str(TWO_STAGE), "--no-stage") is None


def test_mock_fc_stages_nothing_by_default_and_refuses_bad_values():
    assert mock_fc_staging() is None
    assert mock_fc_staging("--config", str(CONFIGS / "canard-controlled.toml")) is None
    forced = mock_fc_staging("--stage")
    assert (forced.separation_channel, forced.ignition_channel) == (10, 11)
    with pytest.raises(UserError, match="--max-tilt"):
        mock_fc_staging("--stage", "--max-tilt", "500")
    with pytest.raises(UserError, match="--ignition-channel"):
        mock_fc_staging("--stage", "--ignition-channel", "16")


def test_a_staging_fault_on_a_one_stage_rocket_is_refused_before_flying(tmp_path, capsys):
    path = tmp_path / "m.toml"
    rocket = CONFIGS / "model-subsonic.toml"
    path.write_text(
        f'[mission]\nrocket = "{rocket}"\n[[event]]\nwhen = "t = 1"\ndo = "ignition-fails"\n'
        '[[expect]]\nkey = "flew"\nequals = true\n'
    )
    capsys.readouterr()
    assert main(["mission", str(path), "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert "ignition-fails" in err and "[[stages]]" in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())

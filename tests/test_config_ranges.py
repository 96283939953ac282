"""Hostile rocket files: every bad number or file is one line naming the file and the key.

One test per failure class found by mutating the shipped files: unreadable encodings,
deep nesting, numbers outside a physical range (also in lists and tables), motors that
cannot fly, files that are not motor files, typos; and the warnings a user must not miss
(negative static margin, no fins).
"""

import json
import math
import shutil
import subprocess
import sys

import pytest

from dynamics import state as sv
from dynamics.atmosphere import H_MAX, Atmosphere
from dynamics.offline import FlightDiverged, fly
from dynamics.summary import FlightStats, summarize
from hil.config import load_rocket
from hil.config.configs_path import configs_dir
from hil.config.flight_setup import build_simulation
from hil.errors import ConfigError
from tests.hil_helpers import fly_session, free_port, rocket_copy
from tests.rocket_text import VALID, replace

THRUST = "thrust = [[0.0, 0.0], [0.1, 500.0], [2.0, 450.0], [2.2, 0.0]]"


def write(tmp_path, text, name="r.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def refused(tmp_path, text, key, *fragments, name="r.toml"):
    """The file is refused with a ConfigError on ``key``: one line, naming the file."""
    p = write(tmp_path, text, name)
    with pytest.raises(ConfigError) as info:
        load_rocket(p)
    err = info.value
    msg = str(err)
    assert err.key == key, msg
    assert str(p) in msg and "\n" not in msg, msg
    for frag in fragments:
        assert frag in msg, msg
    return msg


def shipped(tmp_path, name):
    """A shipped rocket file's text, with its motors beside it in tmp_path."""
    shutil.copytree(configs_dir() / "motors", tmp_path / "motors", dirs_exist_ok=True)
    return (configs_dir() / name).read_text()


def cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "hil", *map(str, args)], capture_output=True, text=True, timeout=120
    )


# -- files -------------------------------------------------------------------------------


def test_utf16_and_non_utf8_files_are_refused(tmp_path):
    p = tmp_path / "r.toml"
    p.write_bytes(VALID.encode("utf-16"))
    with pytest.raises(ConfigError, match="UTF-16 text, not UTF-8"):
        load_rocket(p)
    p.write_bytes(VALID.replace('"T"', '"T\xe9"').encode("latin-1"))
    with pytest.raises(ConfigError, match=r"not UTF-8 text \(byte 0xe9"):
        load_rocket(p)


def test_deep_nesting_is_refused(tmp_path):
    text = VALID + "\nx = " + "[" * 5000 + "]" * 5000 + "\n"
    refused(tmp_path, text, "(file)", "nested too deeply")


def test_motor_path_to_a_device_is_refused_at_once(tmp_path):
    # /dev/zero used to be read until the memory ran out
    msg = refused(
        tmp_path, replace(VALID, THRUST, 'thrust_curve = "/dev/zero"'), "motor.thrust_curve"
    )
    assert "not a regular file" in msg and "'/dev/zero'" in msg


def test_motor_path_to_another_file_does_not_echo_it(tmp_path):
    secret = "root:x:0:0:root:/root:/bin/bash\n"
    (tmp_path / "passwd").write_text(secret)
    msg = refused(tmp_path, replace(VALID, THRUST, 'thrust_curve = "passwd"'), "motor.thrust_curve")
    assert "not a RASP .eng motor file" in msg and "passwd" in msg
    assert "root:x" not in msg and "/bin/bash" not in msg


def test_missing_motor_file_names_the_rocket_file_and_key(tmp_path):
    msg = refused(
        tmp_path,
        replace(VALID, THRUST, 'thrust_curve = "motors/none.eng"'),
        "motor.thrust_curve",
        "cannot read the motor file",
        "no such file",
        "'motors/none.eng'",
    )
    assert msg.startswith(str(tmp_path / "r.toml") + ": motor.thrust_curve:")


def test_oversized_motor_file_is_refused(tmp_path):
    with (tmp_path / "big.eng").open("wb") as fh:
        fh.truncate(10_000_001)  # sparse: no 10 MB written
    refused(
        tmp_path,
        replace(VALID, THRUST, 'thrust_curve = "big.eng"'),
        "motor.thrust_curve",
        "too large",
    )


# -- typos ---------------------------------------------------------------------------


def test_typo_in_a_required_key_names_the_unknown_key(tmp_path):
    refused(
        tmp_path,
        replace(VALID, "diameter = 0.1", "diamter = 0.1"),
        "rocket.diameter",
        "missing required key",
        "'rocket.diamter'",
        "did you mean 'diameter'",
    )


def test_typo_in_a_required_table_names_the_unknown_table(tmp_path):
    refused(
        tmp_path,
        replace(VALID, "[mass]", "[mas]"),
        "mass",
        "missing required key",
        "'mas'",
        "did you mean 'mass'",
    )


def test_unknown_optional_key_suggests_the_nearest_name(tmp_path):
    refused(
        tmp_path,
        replace(VALID, "thickness = 0.004", "thickness = 0.004\nthicknes = 0.004"),
        "fins[0].thicknes",
        "did you mean 'thickness'",
    )


# -- numbers outside a physical range -------------------------------------------------


@pytest.mark.parametrize(
    "old, new, key, expected",
    [
        ("diameter = 0.1", "diameter = 1e308", "rocket.diameter", "diameter <= 2"),
        ("diameter = 0.1", "diameter = 1e-300", "rocket.diameter", "0.005 <= diameter"),
        ("dry_mass = 5.0", "dry_mass = 1e30", "mass.dry_mass", "dry_mass <= 100000"),
        ("propellant_mass = 0.5", "propellant_mass = 1e6", "motor.propellant_mass", "<= 100000"),
        (
            "propellant_mass = 0.5",
            "propellant_mass = 0.0",
            "motor.propellant_mass",
            "must be positive",
        ),
        (
            "nozzle_position = 1.7",
            "nozzle_position = 1.7\nignition_delay = 1e12",
            "motor.ignition_delay",
            "ignition_delay <= 60",
        ),
        ("length = 1.2", "length = 1e300", "body[1].length", "length <= 20"),
        ("span = 0.1", "span = inf", "fins[0].span", "must be finite"),
        ("dry_mass = 5.0", "dry_mass = 123456789012345678901234567890", "mass.dry_mass", ""),
    ],
)
def test_scalar_out_of_range(tmp_path, old, new, key, expected):
    refused(tmp_path, replace(VALID, old, new), key, expected)


def test_nan_in_inertia(tmp_path):
    refused(
        tmp_path,
        replace(VALID, "[0.01, 1.5, 1.5]", "[nan, 1.5, 1.5]"),
        "mass.dry_inertia[0]",
        "must be finite",
    )


def test_nan_in_cd_table(tmp_path):
    text = replace(VALID, "[mass]", "[aero]\ncd_table = [[0.0, 0.5], [1.0, nan]]\n\n[mass]")
    refused(tmp_path, text, "aero.cd_table[1]", "cd", "must be finite")


def test_nan_and_huge_speed_in_wind_table(tmp_path):
    wind = '\n[wind]\nprofile = "table"\ntable = [[0.0, 2.0, 270.0], [500.0, {}, 270.0]]\n'
    refused(tmp_path, VALID + wind.format("nan"), "wind.table[1]", "speed", "must be finite")
    refused(tmp_path, VALID + wind.format("1e6"), "wind.table[1]", "speed", "<= 200")


def test_huge_wind_speed(tmp_path):
    refused(tmp_path, VALID + "\n[wind]\nspeed = 1e6\n", "wind.speed", "speed <= 200")


def test_zero_thrust_motor_is_refused(tmp_path):
    zero = "thrust = [[0.0, 0.0], [1.0, 0.0]]"
    refused(tmp_path, replace(VALID, THRUST, zero), "motor.thrust", "no impulse")
    proc = cli("analyze", write(tmp_path, replace(VALID, THRUST, zero)))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "no impulse" in proc.stderr


def test_motor_file_without_propellant_is_refused(tmp_path):
    (tmp_path / "m.eng").write_text("X1 54 500 0 0.0 1.1 test\n0.0 0.0\n0.1 500\n2.0 0.0\n")
    text = replace(VALID, THRUST, 'thrust_curve = "m.eng"')
    text = replace(text, "propellant_mass = 0.5\n", "")
    refused(tmp_path, text, "motor.propellant_mass", "motor file's value is out of range")


def test_rocket_that_cannot_leave_the_rail(tmp_path):
    # 500 N peak thrust against 101 kg on the default 85 deg rail: 101 g sin 85 = 988 N
    text = replace(VALID, "dry_mass = 5.0", "dry_mass = 100.0")
    refused(tmp_path, text, "motor", "cannot leave the rail", "below its weight")


def test_chutes_that_would_hold_the_rocket_aloft(tmp_path):
    # 5.6 kg after burnout (5.0 structure + 0.6 casing) under 3000 m^2: more than the 500
    # m^2 per kg whose cloth (>= 4 g/m^2) the landing mass could hold, 5.6 * 500 = 2800 m^2;
    # terminal speed sqrt(2 * 5.6 * 9.80665 / (1.225 * 3000)) = 0.17 m/s
    chute = "\n[recovery.drogue]\ncd_area = 1000.0\n[recovery.main]\ncd_area = 2000.0\n"
    msg = refused(
        tmp_path,
        VALID + chute + "altitude = 300.0\n",
        "recovery.main.cd_area",
        "hold the rocket aloft (terminal speed 0.17 m/s",
        "<= 2800 m^2",
    )
    assert "cloth" in msg


# -- bounds from physics, not from what is typical (issue 21) ------------------------

NO_CASING = ("dry_mass = 0.6", "dry_mass = 0.0")  # the motor's: the casing counted in [mass]


def test_a_motor_without_casing_mass_flies_to_the_ground(tmp_path):
    rocket = load_rocket(write(tmp_path, replace(VALID, *NO_CASING)))
    assert rocket.motor.dry_mass == 0.0
    sim = build_simulation(rocket)
    rows = fly(sim, until="ground")
    # at lift-off the rocket is its structure and its propellant: 5.0 + 0.5 kg
    assert rows[0].mass == 5.0 + 0.5
    # after burnout nothing is left of the motor: mass, CG and inertia are the structure's
    # own ([mass]: 5 kg at 0.9 m, [0.01, 1.5, 1.5]), with no parallel-axis shift
    assert sim.model.mass.state(2.2)[:5] == (5.0, 0.9, 0.01, 1.5, 1.5)
    assert all(r.mass == 5.0 for r in rows if r.t >= 2.2)
    assert [e.name for e in sim.events][-1] == "landing"
    assert sim.record.t_landing is not None and sim.record.apogee_m > 100.0
    assert all(math.isfinite(x) for x in sim.s)


def test_a_motor_file_whose_total_mass_is_its_propellant_gives_a_casing_of_zero(tmp_path):
    # RASP header: 0.5 kg of propellant, 0.5 kg in all: total - propellant = 0
    (tmp_path / "m.eng").write_text("X1 54 500 0 0.5 0.5 test\n0.0 0.0\n0.1 500\n2.0 0.0\n")
    text = replace(VALID, THRUST, 'thrust_curve = "m.eng"')
    text = replace(text, "propellant_mass = 0.5\ndry_mass = 0.6\n", "")
    rocket = load_rocket(write(tmp_path, text))
    assert rocket.motor.dry_mass == 0.0 and rocket.motor.propellant_mass == 0.5


@pytest.mark.parametrize(
    "old, new, attr, value",
    [
        # each used to be refused by a guess of what is typical
        ("dry_mass = 5.0", "dry_mass = 0.0005", ("structure", "mass"), 0.0005),  # was >= 1 g
        ("propellant_mass = 0.5", "propellant_mass = 5e-5", ("motor", "propellant_mass"), 5e-5),
        ("[mass]", "[recovery.drogue]\ncd_area = 5e-5\n\n[mass]", ("recovery", "drogue"), 5e-5),
        ("[mass]", "[recovery.drogue]\ncd_area = 2000.0\n\n[mass]", ("recovery", "drogue"), 2000.0),
        ("[mass]", "[servo]\nmin_deg = -80.0\nmax_deg = 80.0\n\n[mass]", ("servo", "max_deg"), 80),
        ("[mass]", "[servo]\nbacklash_deg = 10.0\n\n[mass]", ("servo", "backlash_deg"), 10.0),
        ("[mass]", "[servo]\nstall_torque_nm = 5e3\n\n[mass]", ("servo", "stall_torque_nm"), 5e3),
        ("[mass]", "[launch]\naltitude = -430.0\n\n[mass]", ("launch", "altitude"), -430.0),
        ("[mass]", "[launch]\naltitude = 8500.0\n\n[mass]", ("launch", "altitude"), 8500.0),
        ("[mass]", "[wind]\nspeed = 150.0\n\n[mass]", ("wind", "speed"), 150.0),
    ],
)
def test_a_real_value_past_an_old_guess_loads(tmp_path, old, new, attr, value):
    got = load_rocket(write(tmp_path, replace(VALID, old, new)))
    for name in attr:
        got = getattr(got, name)
    if attr == ("recovery", "drogue"):
        got = got.cd_area
    assert got == value


def test_chutes_up_to_their_own_mass_limit_load(tmp_path):
    # 500 m^2 under the 5.6 kg landing mass: 89 m^2/kg, a terminal speed of 0.42 m/s (a
    # parachute-duration model's); the old 20 m^2/kg refused it
    chute = "\n[recovery.drogue]\ncd_area = 100.0\n[recovery.main]\ncd_area = 400.0\n"
    rocket = load_rocket(write(tmp_path, VALID + chute + "altitude = 300.0\n"))
    assert sum(c.cd_area for c in rocket.recovery.chutes()) == 500.0


def test_an_imu_far_from_the_cg_loads(tmp_path):
    # a 17 m sounding rocket carries its IMU metres from the CG: the old bound was 10 m
    text = VALID + "\n[sensors.imu]\nlever_arm_m = [-20.0, 0.0, 0.0]\n"
    assert load_rocket(write(tmp_path, text)).hil.sensors.imu.lever_arm_m == (-20.0, 0.0, 0.0)
    text = VALID + "\n[sensors.imu]\nlever_arm_m = [-200.0, 0.0, 0.0]\n"
    refused(tmp_path, text, "sensors.imu.lever_arm_m[0]", "out of range", "each <= 100")


@pytest.mark.parametrize(
    "old, new, key, expected",
    [
        # the impossible (a negative mass, no propellant, no chute, no rail, a servo with no
        # travel) and what is past a sanity bound stay refused, one line naming the key
        ("dry_mass = 0.6", "dry_mass = -0.1", "motor.dry_mass", "must not be negative"),
        ("dry_mass = 5.0", "dry_mass = 0.0", "mass.dry_mass", "must be positive"),
        ("dry_mass = 5.0", "dry_mass = 5e-5", "mass.dry_mass", "0.0001 <= dry_mass"),
        ("propellant_mass = 0.5", "propellant_mass = -1e-9", "motor.propellant_mass", "positive"),
        ("dry_mass = 0.6", "dry_mass = 1e6", "motor.dry_mass", "0 <= dry_mass <= 100000"),
        ("[mass]", "[recovery.main]\ncd_area = 0.0\n\n[mass]", "recovery.main.cd_area", "positive"),
        ("[mass]", "[recovery.main]\ncd_area = 2e4\n\n[mass]", "recovery.main.cd_area", "10000"),
        ("[mass]", "[launch]\nrail_length = 0.0\n\n[mass]", "launch.rail_length", "positive"),
        ("[mass]", "[launch]\naltitude = -600.0\n\n[mass]", "launch.altitude", "-500 <="),
        ("[mass]", "[servo]\nmin_deg = -100.0\n\n[mass]", "servo.min_deg", "-90 <= min_deg"),
        ("[mass]", "[servo]\nbacklash_deg = 40.0\n\n[mass]", "servo.backlash_deg", "<= 30"),
        ("[mass]", "[servo]\nmin_deg = 0.0\nmax_deg = 0.0\n\n[mass]", "servo.max_deg", "no travel"),
    ],
)
def test_an_impossible_or_insane_value_is_still_refused(tmp_path, old, new, key, expected):
    refused(tmp_path, replace(VALID, old, new), key, expected)


def test_nan_trim_is_refused(tmp_path):
    text = shipped(tmp_path, "canard-controlled.toml")
    text = replace(text, "trims_deg = [0.0, 0.0, 0.0, 0.0]", "trims_deg = [nan, 0.0, 0.0, 0.0]")
    refused(tmp_path, text, "actuators.surface[0].trims_deg[0]", "must be finite")
    text = replace(text, "[nan, 0.0", "[30.0, 0.0")  # beyond the canards' 12 deg
    refused(tmp_path, text, "actuators.surface[0].trims_deg[0]", "out of range", "<= 12")


def test_sensor_and_hil_ranges(tmp_path):
    refused(
        tmp_path,
        VALID + "\n[sensors.imu]\nlever_arm_m = [nan, 0.0, 0.0]\n",
        "sensors.imu.lever_arm_m[0]",
        "must be finite",
    )
    refused(
        tmp_path,
        VALID + "\n[sensors.imu]\naccel_range_g = 1e9\n",
        "sensors.imu.accel_range_g",
        "accel_range_g <= 1000",
    )
    refused(tmp_path, VALID + "\n[hil]\nrate_hz = 0\n", "hil.rate_hz", "10 <= rate_hz <= 5000")


def test_analyze_altitude_outside_the_atmosphere_is_a_usage_error(tmp_path):
    proc = cli("analyze", write(tmp_path, VALID), "--altitude", "1e6")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "--altitude" in proc.stderr and "standard atmosphere" in proc.stderr


def test_flight_above_the_atmosphere_meets_its_top():
    # the physics holds the air at 86 km above the model's top instead of raising
    assert Atmosphere().at_clamped(1e6) == Atmosphere().at(H_MAX)
    assert Atmosphere().at_clamped(-1e5) == Atmosphere().at(-5000.0)


def test_shipped_files_load_inside_every_range():
    for path in sorted(configs_dir().glob("*.toml")):
        assert load_rocket(path).airframe.name


# -- bounded flights -------------------------------------------------------------------


def test_kept_rows_are_thinned_but_figures_come_from_every_step(tmp_path):
    rocket = load_rocket(write(tmp_path, VALID))
    full_sim = build_simulation(rocket)
    # fixed steps (2 ms on the rail, 20 ms after): enough rows to thin
    fixed = {"rail_dt": 0.002, "free_dt": None}
    full = fly(full_sim, until="apogee", **fixed)
    sim = build_simulation(rocket)
    stats = FlightStats(sim)
    kept = fly(sim, until="apogee", on_step=stats.update, max_rows=100, **fixed)
    assert len(full) > 800  # so that the thinning had to happen three times
    assert len(kept) <= 101
    assert kept[-1].t == full[-1].t  # the last step is always kept
    times = {r.t for r in full}
    assert all(r.t in times for r in kept)  # thinning keeps steps, never invents rows
    # the figures of a thinned flight are those of the full one (from every step)
    a, b = summarize(full_sim, full), stats.result()
    for key in ("apogee_m", "max_speed_mps", "max_accel_mps2", "min_static_margin_cal"):
        assert b[key] == a[key], key


def test_rocket_held_by_rail_friction_ends_the_flight(tmp_path):
    # thrust 500 N beats the weight along a 10 deg rail (6.1 kg * 9.81 * sin 10 = 10 N)
    # but not the friction (mu 1 * 6.1 * 9.81 * cos 10 = 59 N) ... only while thrust is
    # below 69 N, so use a weak motor: 40 N.
    weak = "thrust = [[0.0, 0.0], [0.1, 40.0], [2.0, 40.0], [2.2, 0.0]]"
    text = replace(VALID, THRUST, weak) + "\n[launch]\nelevation_deg = 10.0\nrail_friction = 1.0\n"
    sim = build_simulation(load_rocket(write(tmp_path, text)))
    fly(sim)
    names = [e.name for e in sim.events]
    assert "rail_stuck" in names and "liftoff" not in names
    assert sim.t < 3.0  # ended just after burnout (2.2 s), not at the 1800 s limit


# -- warnings a user must not miss ---------------------------------------------------


def test_negative_static_margin_warns_in_analyze_and_fly(tmp_path):
    # the CG at 1.6 m, aft of the CP (about 1.3 m for these tail fins on a 1.7 m body)
    p = write(tmp_path, replace(VALID, "dry_cg = 0.9", "dry_cg = 1.6"))
    proc = cli("analyze", p, "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["static_margin_cal"] < 0 and out["static_margin_negative"] is True
    assert any("negative static margin" in w for w in out["warnings"])
    assert "WARNING: negative static margin" in proc.stderr
    proc = cli("fly", p, "--json", "--until", "apogee")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["static_margin_negative"] is True and out["static_margin_preflight_cal"] < 0
    assert any("negative static margin" in w for w in out["warnings"])
    assert "WARNING: negative static margin" in proc.stderr


@pytest.mark.parametrize("dry_cg", [0.47, 0.50, 0.535])
def test_an_unstable_model_rocket_tumbles_to_the_ground_at_the_default_step(tmp_path, dry_cg):
    # the shipped model rocket with its CG moved aft of the CP (0.460 m at Mach 0.3):
    # margins of about -0.8, -1.6 and -2.8 cal. It tumbles (chaotic: no apogee to compare)
    # but the flight must stay a flight at fly's own step, never "diverged". What a tumble
    # is, against the shipped (stable, +4.7 cal) rocket flown at the same step: the stable
    # one keeps the air within 10 deg of its axis; the unstable one turns through
    # broadside, the air more than 90 deg off its nose at some time. Side on it drags
    # about 1.2 L d / S = 33 times its dynamic pressure and area against its axial C_D0
    # of ~0.6, and its thrust leaves its path: its apogee is under half the stable one's
    # (measured 39 to 49 m against 232 m).
    def flight(cg):
        path = rocket_copy(tmp_path, "model-subsonic.toml")
        path.write_text(path.read_text().replace("dry_cg = 0.27", f"dry_cg = {cg}"))
        sim = build_simulation(load_rocket(path))
        rows = fly(sim, until="ground")
        off_axis = max(
            math.degrees(math.acos(math.cos(r.alpha) * math.cos(r.beta)))
            for r in rows
            if r.phase == "free" and r.airspeed > 1.0
        )
        return sim, summarize(sim, rows), off_axis

    _, stable, stable_off = flight(0.27)
    sim, summary, off = flight(dry_cg)
    assert summary["t_landing_s"] is not None
    assert all(math.isfinite(x) for x in sim.s)
    assert stable_off < 10.0 < 90.0 < off  # the stable rocket flies nose first, this one tumbles
    assert 0.0 < summary["apogee_m"] < 0.5 * stable["apogee_m"]


def test_stable_rocket_has_no_stability_warning(tmp_path):
    proc = cli("fly", write(tmp_path, VALID), "--json", "--until", "apogee")
    out = json.loads(proc.stdout)
    assert out["static_margin_negative"] is False and out["warnings"] == []
    assert "WARNING" not in proc.stderr


def test_rocket_without_fins_warns(tmp_path):
    start = VALID.index("[[fins]]")
    text = VALID[:start] + VALID[VALID.index("[mass]") :]
    proc = cli("analyze", write(tmp_path, text), "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert any("no fins" in w for w in out["warnings"])
    assert "WARNING: the rocket has no fins" in proc.stderr


def test_negative_static_margin_warns_in_run(tmp_path):
    # `run` says so before it waits for the flight computer ...
    unstable = (("dry_cg = 0.78", "dry_cg = 1.5"),)
    path = rocket_copy(tmp_path, "canard-controlled.toml", replace=unstable)
    proc = cli("run", path, "--fc", f"tcpin:127.0.0.1:{free_port()}", "--wait-peer", "0.3",
               "--log", tmp_path / "runs")  # fmt: skip
    assert proc.returncode == 2 and "no HEARTBEAT" in proc.stderr
    warning = proc.stderr.index("WARNING: negative static margin")
    assert warning < proc.stderr.index("waiting for the flight controller")
    # ... and the summary of a flown run carries the flag and the warning
    summary, _ = fly_session(path, tmp_path / "runs", clock="lockstep", duration_s=0.5)
    assert summary["static_margin_negative"] is True
    assert summary["static_margin_preflight_cal"] < 0
    assert any("negative static margin" in w for w in summary["warnings"])


def test_point_mass_inertia_is_refused(tmp_path):
    # 5 kg on a 1.7 m body: Iyy >= 1 % of m L^2 / 12 = 0.012 kg m^2
    refused(
        tmp_path,
        replace(VALID, "[0.01, 1.5, 1.5]", "[0.001, 0.001, 0.001]"),
        "mass.dry_inertia",
        "Iyy is too small",
        "Iyy >= 0.012",
    )


def test_a_lost_integration_is_an_error_not_a_traceback(tmp_path):
    rocket = load_rocket(write(tmp_path, VALID))
    for bad in (1e6, math.nan):  # beyond 30 km/s; not a number
        sim = build_simulation(rocket)
        sim.s[sv.U] = bad
        with pytest.raises(FlightDiverged, match=r"the flight diverged at t = 0\.\d+ s"):
            fly(sim)

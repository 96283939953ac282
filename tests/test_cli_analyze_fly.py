"""`analyze` and `fly` on every shipped config, through the real command line."""

import csv
import json

import pytest

from hil.cli import main
from hil.config.configs_path import configs_dir

CONFIGS = sorted(p.name for p in configs_dir().glob("*.toml"))
ANALYZE_KEYS = {
    "components",
    "cn_alpha",
    "x_cp_m",
    "x_cg_m",
    "static_margin_cal",
    "mass_kg",
    "cd0",
    "cd0_parts",
    "derivatives",
    "warnings",
}
DERIVATIVES = {
    "CZ_alpha",
    "CY_beta",
    "Cm_alpha",
    "Cn_beta",
    "Cl_beta",
    "CZ_q",
    "CY_r",
    "Cm_q",
    "Cn_r",
    "Cl_p",
}
CONTROL = {"CN_delta_e", "Cm_delta_e", "CY_delta_r", "Cn_delta_r", "Cl_delta_a"}
FLY_KEYS = {
    "apogee_m",
    "t_apogee_s",
    "max_speed_mps",
    "max_mach",
    "max_accel_mps2",
    "rail_exit_speed_mps",
    "t_rail_exit_s",
    "burnout_time_s",
    "t_landing_s",
    "landing_north_m",
    "landing_east_m",
    "max_alpha_deg",
    "min_static_margin_cal",
}
CSV_COLUMNS = {
    "t_s",
    "north_m",
    "east_m",
    "altitude_m",
    "speed_mps",
    "mach",
    "alpha_deg",
    "beta_deg",
    "p_dps",
    "q_dps",
    "r_dps",
    "mass_kg",
    "x_cg_m",
    "static_margin_cal",
}


def run_json(capsys, *argv):
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_three_rockets_ship():
    assert {"model-subsonic.toml", "highpower-transonic.toml", "canard-controlled.toml"} <= set(
        CONFIGS
    )


@pytest.mark.parametrize("name", CONFIGS)
def test_analyze_json(capsys, name):
    out = run_json(capsys, "analyze", str(configs_dir() / name), "--json", "--mach", "0.5")
    assert ANALYZE_KEYS <= set(out)
    assert DERIVATIVES <= set(out["derivatives"])
    assert {"friction", "pressure", "base"} <= set(out["cd0_parts"])
    parts = out["cd0_parts"]
    assert out["cd0"] == pytest.approx(sum(parts.values()))
    for c in out["components"]:
        assert {"name", "kind", "cn_alpha", "x_cp_m"} <= set(c)
    # the total is the sum of the components (eq 53) and the margin follows from (57)
    assert out["cn_alpha"] == pytest.approx(sum(c["cn_alpha"] for c in out["components"]))
    diameters = {"highpower": 0.102, "model": 0.025, "two": 0.054}  # the files' own
    d = diameters.get(name.split("-")[0], 0.080)
    assert out["static_margin_cal"] == pytest.approx((out["x_cp_m"] - out["x_cg_m"]) / d)
    assert out["static_margin_cal"] > 1.0  # every shipped rocket is stable
    if "canard" in name:
        assert CONTROL <= set(out["derivatives"])


def test_analyze_time_moves_the_cg(capsys):
    path = str(configs_dir() / "highpower-transonic.toml")
    before = run_json(capsys, "analyze", path, "--json")
    after = run_json(capsys, "analyze", path, "--json", "--time", "10")
    # burning propellant aft of the CG: the CG moves forward and the mass drops by 3.5 kg
    assert after["x_cg_m"] < before["x_cg_m"]
    assert before["mass_kg"] - after["mass_kg"] == pytest.approx(3.5, rel=1e-9)


def test_mach_sweep_json_and_plot(capsys, tmp_path):
    png = tmp_path / "sweep.png"
    out = run_json(
        capsys,
        "analyze",
        str(configs_dir() / "model-subsonic.toml"),
        "--mach",
        "0.1:0.5:0.2",
        "--json",
        "--plot",
        str(png),
    )
    assert [r["mach"] for r in out["sweep"]] == [0.1, 0.3, 0.5]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_mach_range_is_usage_error(capsys):
    assert main(["analyze", str(configs_dir() / "model-subsonic.toml"), "--mach", "1:0:1"]) == 2
    assert "START:STOP:STEP" in capsys.readouterr().err


@pytest.mark.parametrize("name", CONFIGS)
def test_fly_json_csv_plot(capsys, tmp_path, name):
    csv_path, png = tmp_path / "t.csv", tmp_path / "f.png"
    out = run_json(
        capsys,
        "fly",
        str(configs_dir() / name),
        "--json",
        "--csv",
        str(csv_path),
        "--plot",
        str(png),
    )
    assert FLY_KEYS <= set(out)
    assert out["t_landing_s"] > out["t_apogee_s"]
    with open(csv_path) as fh:
        rows = list(csv.DictReader(fh))
    assert CSV_COLUMNS <= set(rows[0])
    assert any(k.startswith("delta_") for k in rows[0])
    if "canard" in name:  # fins numbered from 0, as canards[0] in the rocket file
        assert [k for k in rows[0] if k.startswith("delta_canards_")] == [
            f"delta_canards_{k}_deg" for k in range(4)
        ]
    # alpha is undefined at zero airspeed: the pad row leaves it empty, not -90 deg of wind
    assert rows[0]["alpha_deg"] == "" and rows[0]["beta_deg"] == ""
    fast = [r for r in rows if float(r["speed_mps"]) > 50.0]
    assert fast and all(r["alpha_deg"] != "" for r in fast)
    # the CSV's highest altitude is within one step of the located apogee
    assert max(float(r["altitude_m"]) for r in rows) == pytest.approx(out["apogee_m"], rel=2e-3)
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("name", CONFIGS)
def test_fly_apogee_agrees_with_a_fixed_fine_step(capsys, name):
    # `fly` at its own step against the same flight at a fixed 1 ms step, where RK4 has
    # converged (0.5 ms moves these apogees by under 3e-6), with the file's controller in
    # both. Turbulence off in both: a Dryden gust series depends on the step, so only the
    # mean wind is the same flight. The apogee and its time within 0.05 % (fly's step
    # control is documented at 0.003 %, tests/test_step_convergence.py).
    from dataclasses import replace

    from dynamics.offline import fly
    from hil.config import load_rocket
    from hil.config.flight_setup import build_controller, build_simulation

    path = configs_dir() / name
    own = run_json(capsys, "fly", str(path), "--json", "--until", "apogee", "--turbulence", "none")
    rocket = load_rocket(path)
    sim = build_simulation(rocket, wind=replace(rocket.wind, turbulence_w20=0.0), staged=True)
    controller = build_controller(rocket)
    fly(sim, "apogee", 0.001, free_dt=None, descent_dt=None, controller=controller, record=False)
    assert own["apogee_m"] == pytest.approx(sim.record.apogee_m, rel=5e-4)
    assert own["t_apogee_s"] == pytest.approx(sim.record.t_apogee, rel=5e-4)
    assert sim.record.apogee_m > 200.0


def test_fly_until_apogee_and_wind_override(capsys):
    path = str(configs_dir() / "highpower-transonic.toml")
    calm = run_json(
        capsys, "fly", path, "--json", "--until", "apogee", "--wind", "0", "--turbulence", "none"
    )
    windy = run_json(
        capsys,
        "fly",
        path,
        "--json",
        "--until",
        "apogee",
        "--wind",
        "10@90",
        "--turbulence",
        "none",
    )
    assert calm["t_landing_s"] is None
    # wind from the east: the rocket weathercocks east (upwind)
    assert windy["apogee_m"] < calm["apogee_m"]


def test_fly_control_refused_without_movable_fins(capsys):
    code = main(["fly", str(configs_dir() / "model-subsonic.toml"), "--control", "roll-damping"])
    assert code == 2 and "no movable fins" in capsys.readouterr().err


def test_analyze_air_is_the_site_air_above_the_pad(capsys):
    # highpower-transonic.toml: pad at 1400 m MSL, temperature_offset = 5 K. --altitude is
    # above the pad, so at --altitude 600 the air is that of 2000 m MSL on a day 5 K warm.
    # By hand (troposphere, lapse 6.5 K/km; the 2000 m geometric / geopotential difference
    # is 0.6 m, 4 mK): T_std = 288.15 - 6.5e-3 * 2000 = 275.15 K, T = 280.15 K;
    # p = 101325 (275.15 / 288.15)^5.25588 (the offset keeps the standard pressure);
    # rho = p / (287.053 T); a = sqrt(1.4 * 287.053 T); Sutherland's
    # mu = 1.458e-6 T^1.5 / (T + 110.4); Re per metre = rho M a / mu at M = 0.5.
    import math

    t_std = 288.15 - 6.5e-3 * 2000.0
    t = t_std + 5.0
    p = 101325.0 * (t_std / 288.15) ** 5.25588
    rho = p / (287.053 * t)
    a = math.sqrt(1.4 * 287.053 * t)
    mu = 1.458e-6 * t**1.5 / (t + 110.4)
    rc = main(
        [
            "analyze",
            str(configs_dir() / "highpower-transonic.toml"),
            "--mach",
            "0.5",
            "--altitude",
            "600",
            "--json",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    row = out[0] if isinstance(out, list) else out
    assert rc == 0
    assert row["altitude_msl_m"] == 2000.0
    assert row["reynolds_per_m"] == pytest.approx(rho * 0.5 * a / mu, rel=2e-4)


def test_fly_fixed_step_samples_free_flight_at_dt(tmp_path, capsys):
    # by default the free-flight step grows (up to 0.5 s near apogee); --fixed-step holds
    # it to --dt, so the CSV's free-flight rows are at most 0.02 s apart
    config = str(configs_dir() / "highpower-transonic.toml")
    gaps = {}
    for label, extra in (("grown", ()), ("fixed", ("--fixed-step",))):
        path = tmp_path / f"{label}.csv"
        run_json(capsys, "fly", config, "--until", "apogee", "--json", "--csv", str(path), *extra)
        with open(path) as f:
            rows = [r for r in csv.DictReader(f) if r["phase"] == "free"]
        times = [float(r["t_s"]) for r in rows]
        gaps[label] = max(b - a for a, b in zip(times, times[1:], strict=False))
    assert gaps["fixed"] <= 0.02 + 1e-9
    assert gaps["grown"] > 0.2


def test_a_chute_opened_in_a_fast_climb_is_warned_of(capsys):
    import re

    model = run_json(capsys, "fly", str(configs_dir() / "model-subsonic.toml"), "--json")
    hits = [w for w in model["warnings"] if w.startswith("the drogue opened")]
    assert len(hits) == 1, model["warnings"]
    climb = float(re.search(r"climbed at ([\d.]+) m/s", hits[0]).group(1))
    # coasting up, gravity and drag both slow the climb: dt before apogee it is at least g dt
    ahead = model["t_apogee_s"] - model["chutes_deployed_s"]["drogue"]
    assert climb >= 9.80665 * ahead > 0.0
    # a drogue 1 s after apogee opens falling: no warning
    hp = run_json(capsys, "fly", str(configs_dir() / "highpower-transonic.toml"), "--json")
    assert not any("opened at" in w for w in hp["warnings"])


def test_fly_json_warnings_hold_every_warning_the_text_shows(capsys):
    path = str(configs_dir() / "highpower-transonic.toml")
    out = run_json(capsys, "fly", path, "--json", "--until", "apogee")
    assert main(["fly", path, "--until", "apogee"]) == 0
    text = capsys.readouterr().out
    shown = [ln.split("WARNING: ", 1)[1] for ln in text.splitlines() if "WARNING: " in ln]
    # the transonic rocket passes M 0.9 on the way up: one validity warning, in both
    assert out["validity_warnings"] and shown == out["warnings"]
    assert any("transonic blend" in w and "s flight time" in w for w in out["warnings"])


def test_a_mach_sweep_warns_of_the_transonic_blend_once(capsys, tmp_path):
    path = str(configs_dir() / "highpower-transonic.toml")
    png = tmp_path / "sweep.png"
    argv = ["analyze", path, "--mach", "0.5:2.0:0.1", "--plot", str(png)]
    assert main(argv) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if "transonic blend" in ln]
    # Mach 1.0 .. 1.4 lie inside the open blend 0.9..1.5: five points, one line
    assert len(err) == 1 and "so are 4 more points of the sweep, to Mach 1.40" in err[0], err
    assert png.read_bytes()[:4] == b"\x89PNG"

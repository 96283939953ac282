"""Site conditions: the measured ground temperature and pressure of [environment] give the
air at the pad exactly, and the standard profile shifted above it (closed forms)."""

from __future__ import annotations

import math

import pytest

from dynamics.atmosphere import Atmosphere, site_offsets
from hil.config import load_rocket
from hil.config.flight_setup import build_model
from hil.errors import ConfigError
from tests.rocket_text import VALID

G0, R_AIR = 9.80665, 8.31432 / 28.9644e-3


def _tropo(h: float) -> tuple[float, float]:
    """The standard troposphere in closed form: T = 288.15 - 0.0065 H, p = 101325
    (T / 288.15)^(g0 / (R 0.0065)), H the geopotential altitude of geometric h."""
    big_h = 6356766.0 * h / (6356766.0 + h)
    t = 288.15 - 0.0065 * big_h
    return t, 101325.0 * (t / 288.15) ** (G0 / (R_AIR * 0.0065))


def test_the_pad_has_the_measured_air_and_the_profile_above_is_shifted():
    # a hot, low-pressure day at a 500 m pad: 303.15 K (30 degC), 94,000 Pa
    t_std, p_std = _tropo(500.0)  # 284.900 K, 95,461 Pa
    d_t, k = site_offsets(500.0, 303.15, 94000.0)
    assert d_t == pytest.approx(303.15 - t_std, abs=1e-9)
    assert k == pytest.approx(94000.0 / p_std, rel=1e-9)
    atm = Atmosphere(d_t, k)
    t, p, rho, a, _ = atm.at(500.0)
    assert (t, p) == (pytest.approx(303.15, abs=1e-9), pytest.approx(94000.0, rel=1e-9))
    assert rho == pytest.approx(94000.0 / (R_AIR * 303.15), rel=1e-9)
    assert a == pytest.approx(math.sqrt(1.4 * R_AIR * 303.15), rel=1e-9)
    # 3 km up: the standard temperature plus the same offset, the standard pressure times
    # the same factor, the density of that air
    t3, p3 = _tropo(3000.0)
    t, p, rho, _, _ = atm.at(3000.0)
    assert t == pytest.approx(t3 + (303.15 - t_std), abs=1e-9)
    assert p == pytest.approx(p3 * 94000.0 / p_std, rel=1e-9)
    assert rho == pytest.approx(p / (R_AIR * t), rel=1e-12)


def test_a_pressure_factor_keeps_the_hydrostatic_balance():
    # dT = 0, p scaled by 0.95: dp/dH = -rho g0 still holds (the balance is linear in p),
    # checked by a central difference in geopotential altitude at 2 km and 15 km
    atm = Atmosphere(0.0, 0.95)
    for h in (2000.0, 15000.0):
        dh = 1.0
        big = [6356766.0 * z / (6356766.0 + z) for z in (h - dh, h + dh)]
        dp_dh = (atm.at(h + dh)[1] - atm.at(h - dh)[1]) / (big[1] - big[0])
        assert dp_dh == pytest.approx(-atm.at(h)[2] * G0, rel=1e-6)


def _rocket(tmp_path, env: str, altitude: float = 500.0):
    p = tmp_path / "r.toml"
    p.write_text(VALID + f"\n[launch]\naltitude = {altitude}\n\n[environment]\n{env}\n")
    return p


def test_the_rocket_file_keys_fly_that_air(tmp_path):
    r = load_rocket(_rocket(tmp_path, "ground_temperature = 303.15\nground_pressure = 94000.0"))
    t_std, p_std = _tropo(500.0)
    assert r.environment.temperature_offset == pytest.approx(303.15 - t_std, abs=1e-9)
    assert r.environment.pressure_scale == pytest.approx(94000.0 / p_std, rel=1e-9)
    t, p, _, _, _ = build_model(r).atmosphere.at(500.0)
    assert (t, p) == (pytest.approx(303.15, abs=1e-9), pytest.approx(94000.0, rel=1e-9))
    # the temperature alone leaves the standard pressure; neither is the standard day
    only_t = load_rocket(_rocket(tmp_path, "ground_temperature = 280.0"))
    assert only_t.environment.pressure_scale == 1.0
    plain = load_rocket(_rocket(tmp_path, "seed = 2"))
    assert plain.environment.temperature_offset == 0.0 and plain.environment.pressure_scale == 1


@pytest.mark.parametrize(
    "env, altitude, key, fragment",
    [
        (
            "temperature_offset = 5.0\nground_temperature = 290.0",
            500.0,
            "ground_temperature",
            "not both",
        ),
        ("ground_temperature = 25.0", 500.0, "ground_temperature", "kelvin"),
        ("ground_temperature = 339.0", 6000.0, "ground_temperature", "standard +-60 K"),
        # a sea-level QNH given for a 1400 m pad (85,600 Pa there): refused with the hint
        ("ground_pressure = 101325.0", 1400.0, "ground_pressure", "QNH"),
        ("ground_pressure = 50000.0", 0.0, "ground_pressure", "0.85..1.1 of the standard"),
        ("ground_pressure = -1.0", 0.0, "ground_pressure", "must be positive"),
    ],
)
def test_impossible_site_air_is_refused(tmp_path, env, altitude, key, fragment):
    with pytest.raises(ConfigError) as info:
        load_rocket(_rocket(tmp_path, env, altitude))
    assert info.value.key == f"environment.{key}", str(info.value)
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_a_missions_air_replaces_the_rockets(tmp_path):
    # the high-power rocket sets temperature_offset = 5; a mission's measured ground
    # temperature and pressure replace it (and a mission's offset would replace those)
    from hil.config.configs_path import configs_dir
    from hil.missions.mission_file import load_mission
    from hil.missions.mission_run import effective_rocket

    path = tmp_path / "m.toml"
    path.write_text(
        f'[mission]\nrocket = "{configs_dir() / "highpower-transonic.toml"}"\nclock = "fast"\n'
        '[fc]\nurl = "mock"\n'
        "[environment]\nground_temperature = 300.0\nground_pressure = 86000.0\n"
    )
    rocket = load_rocket(effective_rocket(load_mission(path), tmp_path / "staging"))
    altitude = rocket.launch.altitude
    t, p, _, _, _ = build_model(rocket).atmosphere.at(altitude)
    assert (t, p) == (pytest.approx(300.0, abs=1e-9), pytest.approx(86000.0, rel=1e-9))

"""`export` then `import` gives back every shipped rocket's aerodynamics, mass and launch."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from dynamics.aero.drag import zero_lift_drag
from hil.cli import main
from hil.openrocket.archive import read_ork
from hil.openrocket.rocket_source import load_rocket
from hil.reports.analysis_report import analysis

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
# every shipped one-stage rocket (export does not write [[stages]] yet: test_staging.py)
SHIPPED = sorted(p.name for p in CONFIGS.glob("*.toml") if "[[stages]]" not in p.read_text())


def _same_drag(a, b) -> None:
    # at the roughness written (the nearest OpenRocket finish, warned about on export)
    af = replace(a.airframe, aero=replace(a.airframe.aero, roughness=b.airframe.aero.roughness))
    for mach in (0.1, 0.9, 1.5):
        re = 1e7 * max(mach, 0.1)
        want = zero_lift_drag(af, mach, re)
        got = zero_lift_drag(b.airframe, mach, re)
        assert got.cd0 == pytest.approx(want.cd0, rel=1e-8), mach
        assert got.protuberance == pytest.approx(want.protuberance, rel=1e-8, abs=1e-15)


@pytest.mark.parametrize("name", SHIPPED)
def test_import_of_export_keeps_the_aerodynamics(tmp_path, name):
    _round_trip(tmp_path, CONFIGS / name)


def test_lugs_and_rail_buttons_round_trip(tmp_path):
    """Lugs and buttons with their drag come back as written, and the site's measured air;
    the buttons a rocket file gives only rail stations come back with no drag (written
    with a CD override of 0; the shipped rockets)."""
    text = (CONFIGS / "highpower-transonic.toml").read_text()
    text = text.replace('"motors/', f'"{CONFIGS}/motors/')
    text = text.replace(
        "temperature_offset = 5.0", "ground_temperature = 290.0\nground_pressure = 84000.0"
    )
    src = tmp_path / "lugged.toml"
    src.write_text(
        text
        + """
[[launch_lug]]
name = "forward lug"
length = 0.1
outer_diameter = 0.0127
inner_diameter = 0.0107
position = 1.0
count = 2

[rail_buttons]
stations = [0.95, 1.4, 1.80]
outer_diameter = 0.0111
inner_diameter = 0.0058
height = 0.0076
inner_height = 0.0038
"""
    )
    hand = _round_trip(tmp_path, src)
    assert hand.airframe.lugs and hand.airframe.rail_buttons is not None
    assert hand.environment.pressure_scale != 1.0


def _round_trip(tmp_path, src: Path):
    hand = load_rocket(src)
    ork = tmp_path / "design.ork"
    assert main(["export", str(src), "-o", str(ork)]) == 0
    doc = read_ork(ork)
    assert (doc.version, doc.packaging) == ("1.8", "zip")
    eng = src.parent / hand.raw["motor"]["thrust_curve"]
    out = tmp_path / "back.toml"
    assert main(["import", str(ork), "-o", str(out), "--motor", str(eng)]) == 0
    back = load_rocket(out)
    for mach in (0.3, 0.9, 1.5):
        a, b = analysis(hand, mach, 0.0, 0.0, 0.0), analysis(back, mach, 0.0, 0.0, 0.0)
        for key in ("cn_alpha", "x_cp_m", "static_margin_cal"):
            assert b[key] == pytest.approx(a[key], rel=1e-8), (mach, key)
    assert back.structure.mass == pytest.approx(hand.structure.mass, rel=1e-8)
    assert back.structure.cg == pytest.approx(hand.structure.cg, rel=1e-8)
    assert back.motor.position == pytest.approx(hand.motor.position, rel=1e-8)
    assert back.launch.rail_length == hand.launch.rail_length
    assert back.launch.elevation_deg == pytest.approx(hand.launch.elevation_deg)
    assert back.launch.rail_buttons == (
        pytest.approx(hand.launch.rail_buttons) if hand.launch.rail_buttons else None
    )
    for mine, theirs in (
        (back.recovery.drogue, hand.recovery.drogue),
        (back.recovery.main, hand.recovery.main),
    ):
        assert (mine is None) == (theirs is None)
        if mine is not None:
            assert mine.cd_area == pytest.approx(theirs.cd_area, rel=1e-8)
            assert (mine.trigger, mine.delay) == (theirs.trigger, pytest.approx(theirs.delay))
    _same_drag(hand, back)
    # the air: a temperature offset goes out as OpenRocket's site temperature and comes
    # back as the same air at the pad
    env, env_back = hand.environment, back.environment
    assert env_back.temperature_offset == pytest.approx(env.temperature_offset, abs=1e-6)
    assert env_back.pressure_scale == pytest.approx(env.pressure_scale, rel=1e-8)
    assert back.airframe.lugs == hand.airframe.lugs
    assert back.airframe.rail_buttons == hand.airframe.rail_buttons
    return hand

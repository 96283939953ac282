"""`export` then `import` gives back every shipped rocket's aerodynamics, mass and launch."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.analysis_report import analysis
from hil.cli import main
from hil.config import load_rocket
from hil.openrocket.archive import read_ork

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SHIPPED = sorted(p.name for p in CONFIGS.glob("*.toml"))


@pytest.mark.parametrize("name", SHIPPED)
def test_import_of_export_keeps_the_aerodynamics(tmp_path, name):
    src = CONFIGS / name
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

"""[[launch_lug]] and [rail_buttons] in the rocket file: read, checked (one line naming
the key), and flown (their drag lowers the apogee)."""

from __future__ import annotations

import pytest

from dynamics.offline import fly
from dynamics.summary import summarize
from hil.config import load_rocket
from hil.config.flight_setup import build_simulation
from hil.errors import ConfigError
from tests.rocket_text import VALID

LUG = """
[[launch_lug]]
length = 0.05
outer_diameter = 0.01
inner_diameter = 0.008
position = 0.8
"""

BUTTONS = """
[launch]
rail_buttons = [0.7, 1.5]

[rail_buttons]
"""


def _load(tmp_path, extra: str):
    p = tmp_path / "r.toml"
    p.write_text(VALID + extra)
    return load_rocket(p)


def test_the_tables_and_their_defaults(tmp_path):
    r = _load(tmp_path, LUG + BUTTONS)
    (lug,) = r.airframe.lugs
    assert (lug.name, lug.length, lug.outer_diameter, lug.inner_diameter) == (
        "launch lug 1",
        0.05,
        0.01,
        0.008,
    )
    assert (lug.position, lug.count) == (0.8, 1)
    rb = r.airframe.rail_buttons
    # stations from launch.rail_buttons; OpenRocket's default button size
    assert rb.stations == (0.7, 1.5)
    assert (rb.outer_diameter, rb.inner_diameter, rb.height, rb.inner_height) == (
        0.0097,
        0.008,
        0.0097,
        0.0057,
    )
    # side profile 9.7 x 9.7 less the notch 1.7 x 5.7 mm
    assert rb.frontal_area == pytest.approx(84.4e-6, rel=1e-12)
    # the buttons' own stations win
    r = _load(tmp_path, BUTTONS + "stations = [0.5, 1.0, 1.55]\n")
    assert r.airframe.rail_buttons.stations == (0.5, 1.0, 1.55)
    assert r.launch.rail_buttons == (0.7, 1.5)


@pytest.mark.parametrize(
    "extra, key, fragment",
    [
        (LUG.replace("0.008", "0.01"), "launch_lug[0].inner_diameter", "bore is not inside"),
        (LUG.replace("0.008", "-0.001"), "launch_lug[0].inner_diameter", "must not be negative"),
        (LUG.replace("= 0.01\n", "= 0.2\n"), "launch_lug[0].outer_diameter", "out of range"),
        (LUG.replace("0.8", "1.69"), "launch_lug[0].position", "off the body"),
        (LUG.replace("0.8", "-0.1"), "launch_lug[0].position", "off the body"),
        (LUG.replace("0.8", "0.0"), "launch_lug[0].position", "nose tip"),
        (LUG + "count = 0\n", "launch_lug[0].count", "out of range"),
        (LUG + "colour = 1\n", "launch_lug[0].colour", "unknown"),
        ("\n[rail_buttons]\n", "rail_buttons.stations", "missing"),
        (BUTTONS + "stations = [0.5, 2.5]\n", "rail_buttons.stations", "on the body"),
        (BUTTONS + "stations = []\n", "rail_buttons.stations", "1 to 16"),
        (BUTTONS + "inner_diameter = 0.02\n", "rail_buttons.inner_diameter", "wider"),
        (BUTTONS + "inner_height = 0.02\n", "rail_buttons.inner_height", "taller"),
        (BUTTONS + "height = 0.5\n", "rail_buttons.height", "out of range"),
    ],
)
def test_impossible_protuberances_are_refused(tmp_path, extra, key, fragment):
    with pytest.raises(ConfigError) as info:
        _load(tmp_path, extra)
    msg = str(info.value)
    assert info.value.key == key, msg
    assert fragment in msg and "\n" not in msg, msg


def test_their_drag_lowers_the_apogee(tmp_path):
    # the same rocket with and without a lug and two buttons: more drag, a lower apogee
    apogees = []
    for extra in ("", LUG.replace("= 0.01\n", "= 0.02\n").replace("0.008", "0.017") + BUTTONS):
        sim = build_simulation(_load(tmp_path, extra))
        apogees.append(summarize(sim, fly(sim, until="apogee"))["apogee_m"])
    assert apogees[1] < apogees[0]

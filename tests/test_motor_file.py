"""RASP .eng parsing, thrust tables, and the shipped motor files."""

from __future__ import annotations

from pathlib import Path

import pytest

from dynamics.motor import Motor
from dynamics.rocket import MotorSpec
from hil.config.motor_file import load_eng, parse_eng, thrust_table
from hil.errors import ConfigError

MOTORS = Path(__file__).resolve().parent.parent / "configs" / "motors"

TWO = """; two motors
; second comment
A1 13 45 0-3 0.002 0.008 Acme
0.1 3.0   ; peak
0.5 1.0
0.6 0
B2 24 70 P 0.01 0.03 Acme Rocket Works
0.05 10
0.8 0.0
"""


def test_parse_two_motors():
    a, b = parse_eng(TWO, "two.eng")
    assert a.name == "A1" and b.name == "B2"
    assert a.diameter_m == pytest.approx(0.013) and a.length_m == pytest.approx(0.045)
    assert a.propellant_kg == 0.002 and a.total_kg == 0.008
    assert a.dry_kg == pytest.approx(0.006)
    assert a.delays == "0-3" and a.manufacturer == "Acme"
    assert a.points == ((0.1, 3.0), (0.5, 1.0), (0.6, 0.0))
    assert b.manufacturer == "Acme Rocket Works"
    assert b.points == ((0.05, 10.0), (0.8, 0.0))


def test_select_by_name_default_first(tmp_path):
    p = tmp_path / "two.eng"
    p.write_text(TWO)
    assert load_eng(p).name == "A1"
    assert load_eng(p, "B2").name == "B2"
    with pytest.raises(ConfigError, match="no motor named 'C3'.*A1, B2"):
        load_eng(p, "C3")


def _err(text: str) -> str:
    with pytest.raises(ConfigError) as info:
        parse_eng(text, "bad.eng")
    return str(info.value)


HEAD = "X1 18 70 0 0.01 0.02 Acme\n"


def test_error_non_numeric_value():
    msg = _err(HEAD + "0.1 5\n0.2 five\n0.3 0\n")
    assert "bad.eng: line 3: non-numeric value" in msg and "'0.2 five'" in msg


def test_error_wrong_field_count():
    msg = _err(HEAD + "0.1 5 7\n0.3 0\n")
    assert "line 2" in msg and "wrong field count" in msg and "'time thrust'" in msg
    msg = _err("X1 18 70 0 0.01\n0.1 5\n0.3 0\n")
    assert "line 1" in msg and "wrong field count in motor header" in msg


def test_error_time_not_increasing():
    msg = _err(HEAD + "0.1 5\n0.4 6\n0.4 3\n0.5 0\n")
    assert "line 4: time not increasing" in msg and "greater than 0.4" in msg


def test_error_negative_thrust():
    msg = _err(HEAD + "0.1 5\n0.2 -1\n0.3 0\n")
    assert "line 3: negative thrust" in msg


def test_error_missing_final_zero():
    msg = _err(HEAD + "0.1 5\n0.2 3\n")
    assert "line 3: missing final zero" in msg
    # also when another motor follows
    msg = _err(HEAD + "0.1 5\n0.2 3\n" + "Y2 18 70 0 0.01 0.02 Acme\n0.1 1\n0.2 0\n")
    assert "line 3: missing final zero for motor 'X1'" in msg


def test_error_empty_curve_and_bad_header_number():
    msg = _err(HEAD)
    assert "line 1: empty curve for motor 'X1'" in msg
    # the first header's text is not echoed: until a header parses, the file may be
    # anything (a path mistyped to /etc/passwd); the problem names the field instead
    msg = _err("X1 18mm 70 0 0.01 0.02 Acme\n0.1 1\n0.2 0\n")
    assert "line 1: not a RASP .eng motor file: non-numeric diameter mm" in msg
    assert "18mm" not in msg
    msg = _err("; nothing\n")
    assert "no motor in the file" in msg


def test_unreadable_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_eng(tmp_path / "missing.eng")


def test_thrust_table_ok_and_errors():
    pts = thrust_table([[0, 0], [0.1, 50], [1.0, 0]], "r.toml", "motor.thrust")
    assert pts == ((0.0, 0.0), (0.1, 50.0), (1.0, 0.0))
    cases = [
        ([[0.1, 5], [0.2, "x"], [0.3, 0]], "motor.thrust[1]: non-numeric value"),
        ([[0.1, 5, 1], [0.3, 0]], "motor.thrust[0]: wrong field count"),
        ([[0.1, 5], [0.1, 3], [0.3, 0]], "motor.thrust[1]: time not increasing"),
        ([[0.1, 5], [0.2, -3], [0.3, 0]], "motor.thrust[1]: negative thrust"),
        ([[0.1, 5], [0.2, 3]], "motor.thrust[1]: missing final zero"),
        ([], "motor.thrust: empty or missing thrust curve"),
    ]
    for points, text in cases:
        with pytest.raises(ConfigError, match=r"r\.toml: " + text.replace("[", r"\[")):
            thrust_table(points, "r.toml", "motor.thrust")


# name, diameter m, length m, propellant kg, total kg, impulse N s (target), burn s
SHIPPED = [
    ("rh-c6.eng", "RH-C6", 0.018, 0.070, 0.0125, 0.024, 9.0, 1.8),
    ("rh-k600.eng", "RH-K600", 0.054, 0.480, 1.0, 1.9, 2000.0, 3.2),
    ("rh-m1800.eng", "RH-M1800", 0.075, 0.900, 3.5, 6.0, 7000.0, 3.8),
]


@pytest.mark.parametrize("fname, name, d, length, prop, total, impulse, burn", SHIPPED)
def test_shipped_motors(fname, name, d, length, prop, total, impulse, burn):
    m = load_eng(MOTORS / fname)
    assert m.name == name and m.manufacturer == "rocket-hil"
    assert (m.diameter_m, m.length_m) == pytest.approx((d, length))
    assert (m.propellant_kg, m.total_kg) == (prop, total)
    assert m.points[-1][1] == 0.0 and m.points[-1][0] == pytest.approx(burn)
    # trapezoid integral from an implicit (0, 0), done here independently of Motor
    pts = ((0.0, 0.0),) + m.points
    trap = sum(
        0.5 * (f0 + f1) * (t1 - t0) for (t0, f0), (t1, f1) in zip(pts, pts[1:], strict=False)
    )
    assert trap == pytest.approx(impulse, rel=0.01)
    motor = Motor(
        MotorSpec(
            name=m.name,
            thrust=m.points,
            propellant_mass=m.propellant_kg,
            dry_mass=m.dry_kg,
            position=1.0,
            length=m.length_m,
            diameter=m.diameter_m,
            nozzle_position=1.0 + m.length_m / 2,
        )
    )
    assert motor.total_impulse == pytest.approx(trap, rel=1e-12)
    # a solid-motor shape: the peak comes early, in the first fifth of the burn
    t_peak = max(m.points, key=lambda p: p[1])[0]
    assert t_peak < 0.2 * burn

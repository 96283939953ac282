"""What `linearize` prints: clean numbers, labelled condition, margins of the loops a
designer closes at stated gains."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from dynamics.linear.margins import feedback_sign
from dynamics.linear.transfer import TransferFunction
from hil.cli import main
from tests.linear_cases import CONFIGS

CANARD = str(CONFIGS / "canard-controlled.toml")
MACH = ["--mach", "0.7", "--altitude", "1000"]  # vertical, coasting


def _text(capsys, *args):
    assert main(["linearize", CANARD, *args]) == 0
    return capsys.readouterr().out


def _json(capsys, *args):
    return json.loads(_text(capsys, *args, "--json"))


def test_text_has_clean_numbers(capsys):
    out = _text(capsys, *MACH)
    assert not re.search(r"(?<![\w.])-0(?![.\d])", out), "a negative zero is printed"
    figures = out[out.index("  modes") :]  # (the coupling measures above may be 1e-16)
    assert not re.search(r"e-(1[5-9]|[2-9]\d)", figures), "a round-off figure is printed"
    assert "approx wn 0.000" not in out
    # rudder to roll of an axisymmetric rocket: no path, said so (not "K 0")
    assert re.search(r"p/dr\s+0 \(no path", out)
    assert "K 0 " not in out


def test_user_condition_says_whose_time_it_prints(capsys):
    out = _text(capsys, *MACH)
    assert "mass, CG and thrust of t 3.200 s" in out
    assert "at t 3.200 s:" not in out
    rep = _json(capsys, *MACH)
    assert rep["condition"]["source"] == "user"
    assert _json(capsys, "--t", "8")["condition"]["source"] == "trajectory"


def test_default_margins_are_the_rate_and_attitude_loops_at_stated_gains(capsys):
    rep = _json(capsys, "--t", "8", "--plant-only")  # the bare plant: no servo, delay, hold
    tfs = rep["transfer_functions"]
    with_margins = {k for k, tf in tfs.items() if "margins" in tf}
    assert with_margins == {"q/de", "r/dr", "p/da", "theta/de", "psi/dr", "phi/da"}
    for k in with_margins:
        assert "crossover" in tfs[k]["margins"]["loop_gain_rule"]
    # roll-rate loop, by hand: p/da = L_da / (s - L_p) (a first-order channel on the
    # lateral subsystem). Crossover at w_c = 2 |L_p| needs k L_da / |j w_c - L_p| = 1,
    # k = sqrt(w_c^2 + L_p^2) / L_da = sqrt(5) |L_p| / L_da; phase there -atan(w_c/|L_p|),
    # so PM = 180 - atan(2) deg = 116.57 deg; the closed-loop pole L_p - k L_da < 0.
    a, b = np.array(rep["A"]), np.array(rep["B"])
    l_p, l_da = a[3, 3], b[3, rep["input_names"].index("da")]
    m = tfs["p/da"]["margins"]
    assert m["loop_gain"] == pytest.approx(math.sqrt(5.0) * abs(l_p) / l_da, rel=1e-3)
    assert m["phase_margin_deg"] == pytest.approx(180.0 - math.degrees(math.atan(2.0)), abs=0.1)
    assert m["gain_crossover_rad_s"] == pytest.approx(2.0 * abs(l_p), rel=1e-3)
    assert m["closed_loop_stable"] and m["gain_margin_db"] is None
    out = _text(capsys, "--t", "8")
    assert "each at the gain k that puts its gain crossover at the stated frequency" in out


def test_loop_gain_flag_marks_every_margin_as_at_that_gain(capsys):
    rep = _json(capsys, "--t", "8", "--loop-gain", "1")
    margins = [tf["margins"] for tf in rep["transfer_functions"].values() if "margins" in tf]
    assert len(margins) > 6
    assert all(m["loop_gain"] == 1.0 and m["loop_gain_rule"] == "--loop-gain" for m in margins)
    out = _text(capsys, "--t", "8", "--loop-gain", "1")
    assert "margins of every channel at k = 1 (--loop-gain)" in out


def test_feedback_sign_follows_the_band_where_the_loop_closes():
    # G = -(s - 300) / (s^2 + 2 s + 100): K = -1 but the right-half-plane zero far above
    # the poles flips it back; at and below the poles G ~ 300/100 > 0, so positive k is
    # negative feedback. Without the far zero, G = -1/(s^2 + 2 s + 100): negative k.
    poles = np.roots([1.0, 2.0, 100.0])
    nmp = TransferFunction(
        "y", "u", np.array([300.0 + 0j]), poles, -1.0, np.array([0.0]), np.array([1.0])
    )
    plain = TransferFunction("y", "u", np.array([]), poles, -1.0, np.array([0.0]), np.array([1.0]))
    assert feedback_sign(nmp) == 1.0
    assert feedback_sign(plain) == -1.0


def test_plots_leave_out_channels_without_a_path(capsys, tmp_path):
    _text(capsys, *MACH, "--plot", str(tmp_path))
    assert (tmp_path / "poles.png").stat().st_size > 0
    assert (tmp_path / "rlocus_phi_da.png").stat().st_size > 0
    # vertical flight: aileron to heading and rudder to roll are round-off
    assert not (tmp_path / "rlocus_psi_da.png").exists()
    assert not (tmp_path / "bode_p_dr.png").exists()


def test_every_gain_crossover_is_found():
    # G = 10 s / (s^2 + 0.2 s + 1): |G(jw)| = 1 where 100 w^2 = (1 - w^2)^2 + 0.04 w^2,
    # i.e. w^4 - 101.96 w^2 + 1 = 0: w^2 = (101.96 -+ sqrt(101.96^2 - 4)) / 2, two
    # crossovers (rising below the resonance, falling above it)
    from dynamics.linear.margins import crossovers

    poles = np.roots([1.0, 0.2, 1.0])
    tf = TransferFunction(
        "q", "de", np.array([0j]), poles, 10.0, np.array([10.0, 0.0]), np.array([1, 0.2, 1.0])
    )
    root = math.sqrt(101.96**2 - 4.0)
    expected = [math.sqrt((101.96 - root) / 2.0), math.sqrt((101.96 + root) / 2.0)]
    gains, _ = crossovers(tf, 1.0)
    assert gains == pytest.approx(expected, rel=1e-9)


def test_locus_gain_grid_has_no_jumps_through_a_break_away():
    # G = 1 / (s (s + 2)): the poles meet at s = -1 for k = 1 and leave the axis there;
    # the refined grid must step the branches by less than the requested size throughout
    from dynamics.linear.margins import locus_gains, root_locus

    tf = TransferFunction(
        "y",
        "u",
        np.array([]),
        np.array([0j, -2 + 0j]),
        1.0,
        np.array([1.0]),
        np.array([1.0, 2.0, 0.0]),
    )
    gains = locus_gains(tf, 10.0, max_step=0.02)
    locus = root_locus(tf, gains)
    steps = np.abs(np.diff(locus, axis=0))
    assert gains[0] == 0.0 and gains[-1] == pytest.approx(10.0)
    assert np.max(steps) <= 0.02 + 1e-12

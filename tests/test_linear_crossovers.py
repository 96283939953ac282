"""Margins that answer the design question: every crossover, the design one first, the
drift's left out, the attitude loop around the closed rate loop, disk margins."""

from __future__ import annotations

import contextlib
import functools
import io
import json
import math

import numpy as np
import pytest

from dynamics.linear.margins import disk_margin, margins
from dynamics.linear.transfer import TransferFunction
from hil.cli import main
from tests.linear_cases import CONFIGS

CANARD = str(CONFIGS / "canard-controlled.toml")
LONG = [0, 2, 4, 7]  # du dw dq dphi_y


@functools.cache
def _report(*args: str) -> dict:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["linearize", CANARD, "--t", "8", "--plant-only", *args, "--json"]) == 0
    return json.loads(buf.getvalue())


def _loop(rep: dict, w: np.ndarray, out_state: int, k: float, inner=None) -> np.ndarray:
    """k c (jwI - A)^-1 b on the longitudinal block of the reported A, B (numpy only);
    ``inner`` (state, k_i) closes de = v - k_i x_state first."""
    a = np.array(rep["A"])[np.ix_(LONG, LONG)]
    b = np.array(rep["B"])[LONG, rep["input_names"].index("de")]
    c = np.zeros(4)
    c[LONG.index(out_state)] = 1.0
    if inner is not None:
        ci = np.zeros(4)
        ci[LONG.index(inner[0])] = 1.0
        a = a - inner[1] * np.outer(b, ci)
    return np.array([k * c @ np.linalg.solve(1j * x * np.eye(4) - a, b) for x in w])


def _first(m: dict) -> dict:
    return m["crossovers"][0]


def test_q_de_design_crossover_is_listed_first_with_its_margin():
    # at t = 8 s the q/de rate loop's gain puts |k G(j w_c)| = 1 at w_c = 2 x the short
    # period wn; below it, where the pitch-drift pole and the zero at the origin lift |G|,
    # it crosses 0 dB again with a negative phase margin (the issue: -115.2 deg at
    # 8.76 rad/s) -- the smallest margin, which used to hide the design crossover
    rep = _report()
    m = rep["transfer_functions"]["q/de"]["margins"]
    wn = next(x["wn_rad_s"] for x in rep["modes"] if x["name"] == "short period")
    first = _first(m)
    assert first["design"] and first["kind"] == "gain"
    assert first["rad_s"] == pytest.approx(2.0 * wn, rel=1e-6)
    ell = _loop(rep, np.array([first["rad_s"]]), 4, m["loop_gain"])[0]
    assert abs(ell) == pytest.approx(1.0, rel=1e-6)
    pm = (math.degrees(np.angle(ell)) + 180.0 + 180.0) % 360.0 - 180.0
    assert first["phase_margin_deg"] == pytest.approx(pm, abs=0.01)
    assert m["phase_margin_deg"] == first["phase_margin_deg"]  # the reported margin
    others = [c for c in m["crossovers"][1:] if c["kind"] == "gain"]
    assert others and min(c["phase_margin_deg"] for c in others) < 0.0
    # every listed gain crossover is a root of |L| = 1 (numpy sweep of the same L)
    for c in others:
        assert abs(_loop(rep, np.array([c["rad_s"]]), 4, m["loop_gain"])[0]) == pytest.approx(
            1.0, rel=1e-6
        )


def test_crossovers_below_the_floor_are_left_out_and_counted(capsys):
    # r/dr has zeros at +-0.0057j and the heading-drift pole near 1e-6 1/s: it crosses
    # 0 dB down there, where no loop is closed
    m = _report()["transfer_functions"]["r/dr"]["margins"]
    assert m["floor_rad_s"] == 1e-3 and m["below_floor"] >= 1
    assert all(c["rad_s"] >= 1e-3 for c in m["crossovers"])
    assert m["gain_crossover_rad_s"] >= 1e-3
    assert main(["linearize", CANARD, "--t", "8", "--plant-only"]) == 0
    assert "below 0.001 rad/s left out" in capsys.readouterr().out


def test_successive_closure_puts_the_attitude_loop_around_the_closed_rate_loop():
    # theta/de with de = v - k_q q closed first: L_o = k_t c_theta (sI - A + k_q b c_q)^-1 b,
    # built here from the reported A and B alone; the design gain puts |L_o(j w_c)| = 1
    rep = _report("--successive")
    m = rep["transfer_functions"]["theta/de"]["margins"]
    kq = rep["transfer_functions"]["q/de"]["margins"]["loop_gain"]
    assert m["around"] == "q/de" and m["inner_loop_gain"] == kq
    first = _first(m)
    assert first["design"]
    ell = _loop(rep, np.array([first["rad_s"]]), 7, m["loop_gain"], inner=(4, kq))[0]
    assert abs(ell) == pytest.approx(1.0, rel=1e-6)
    pm = (math.degrees(np.angle(ell)) + 180.0 + 180.0) % 360.0 - 180.0
    assert first["phase_margin_deg"] == pytest.approx(pm, abs=0.01)
    # both loops closed on the longitudinal block: stable as the report says
    a = np.array(rep["A"])[np.ix_(LONG, LONG)]
    b = np.array(rep["B"])[LONG, rep["input_names"].index("de")]
    gain_row = np.zeros(4)
    gain_row[LONG.index(4)], gain_row[LONG.index(7)] = kq, m["loop_gain"]
    stable = bool(np.all(np.linalg.eigvals(a - np.outer(b, gain_row)).real < 0.0))
    assert m["closed_loop_stable"] == stable
    # without --successive it is attitude feedback alone, and says so
    assert _report()["transfer_functions"]["theta/de"]["margins"]["around"] is None


def _tf(zeros, poles, gain):
    z, p = np.array(zeros, dtype=complex), np.array(poles, dtype=complex)
    num = gain * np.atleast_1d(np.real(np.poly(z)))
    return TransferFunction("y", "u", z, p, gain, num, np.real(np.poly(p)))


def test_disk_margin_of_an_integrator_is_two():
    # L = k/s: (1 - L)/(1 + L) = (s - k)/(s + k) is all-pass, so alpha = 2 / 1 = 2:
    # the disk's gain margin is unbounded and its phase margin 2 atan(1) = 90 deg
    mg = margins(_tf([], [0j], 1.0), 5.0)
    assert mg.disk_margin == pytest.approx(2.0, rel=1e-9)
    assert mg.disk_gain_margin_db is None
    assert mg.disk_phase_margin_deg == pytest.approx(90.0, rel=1e-9)


def test_disk_margin_matches_a_dense_sweep_and_sits_inside_the_classical_margins():
    # L = 4 / (s + 1)^3: classical GM 2 (6.02 dB, |L(j sqrt 3)| = 4/8); the disk margin
    # alpha = 2 / max |(1 - L)/(1 + L)|, swept here on a dense numpy grid
    tf = _tf([], [-1, -1, -1], 4.0)
    w = np.logspace(-3, 3, 2_000_001)
    ell = 4.0 / (1j * w + 1.0) ** 3
    alpha = 2.0 / np.max(np.abs((1.0 - ell) / (1.0 + ell)))
    assert disk_margin(tf) == pytest.approx(alpha, rel=1e-6)
    mg = margins(tf)
    assert mg.gain_margin_db == pytest.approx(20.0 * math.log10(2.0), abs=1e-6)
    assert 0.0 < mg.disk_gain_margin_db < mg.gain_margin_db
    assert 0.0 < mg.disk_phase_margin_deg < mg.phase_margin_deg


def test_an_unstable_closed_loop_has_no_disk_margin():
    assert margins(_tf([], [-1, -1, -1], 4.0), 3.0).disk_margin == 0.0  # k 12 > 8


def test_fin_loops_together_have_the_smallest_input_disk_margin_when_decoupled():
    # all six loops closed at once on the 9-state rigid body, broken at the plant inputs:
    # input j sees L_j = (k_rate c_rate + k_att c_att) (jwI - A)^-1 b_j. The planes are
    # decoupled at t = 8 s (axisymmetric, no spin), so L is diagonal and the joint disk
    # margin is the smallest of 2 / max |(1 - L_j)/(1 + L_j)|, swept here with numpy
    rep = _report("--successive")
    mm = rep["mimo"]
    assert mm["closed_loop_stable"] and not mm["sampled"]
    tfs = rep["transfer_functions"]
    a = np.array(rep["A"])[:9, :9]
    b = np.array(rep["B"])[:9]
    state = {"q": 4, "p": 3, "r": 5, "theta": 7, "phi": 6, "psi": 8}
    w = np.logspace(-3, 4, 40_001)
    alphas = []
    for inp, (rate, att) in {"de": ("q", "theta"), "da": ("p", "phi"), "dr": ("r", "psi")}.items():
        row = np.zeros(9)
        for out in (rate, att):
            row[state[out]] += tfs[f"{out}/{inp}"]["margins"]["loop_gain"]
        bj = b[:, rep["input_names"].index(inp)]
        resp = np.linalg.solve(1j * w[:, None, None] * np.eye(9) - a, bj)
        ell = resp @ row
        alphas.append(2.0 / np.max(np.abs((1.0 - ell) / (1.0 + ell))))
    assert mm["disk_margin"] == pytest.approx(min(alphas), rel=1e-4)
    # the closed loop of all six, by its eigenvalues
    k = np.zeros((3, 9))
    for j, inp in enumerate(("de", "da", "dr")):
        for out in ("q", "p", "r", "theta", "phi", "psi"):
            key = f"{out}/{inp}"
            if key in tfs and "margins" in tfs[key]:
                k[j, state[out]] += tfs[key]["margins"]["loop_gain"]
    cols = [rep["input_names"].index(i) for i in ("de", "da", "dr")]
    assert np.all(np.linalg.eigvals(a - b[:, cols] @ k).real < 0.0)

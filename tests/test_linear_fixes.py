"""Fixes: continuous Bode phase with right-half-plane roots, the analytic/numerical
warning, mode names from the eigenvectors, root-locus views, the loci plotted."""

from __future__ import annotations

import contextlib
import functools
import io
import json
import math

import numpy as np
import pytest

from dynamics.linear.margins import phase_deg
from dynamics.linear.transfer import TransferFunction
from hil.cli import main
from hil.reports.linear_plots import locus_limit
from tests.linear_cases import CONFIGS

CANARD = str(CONFIGS / "canard-controlled.toml")


@functools.cache
def _report(t: str) -> dict:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["linearize", CANARD, "--t", t, "--json"]) == 0
    return json.loads(buf.getvalue())


def _tf(zeros, poles, gain, dt=None):
    z, p = np.array(zeros, dtype=complex), np.array(poles, dtype=complex)
    num = gain * np.atleast_1d(np.real(np.poly(z)))
    return TransferFunction("y", "u", z, p, gain, num, np.real(np.poly(p)), dt)


@pytest.mark.parametrize("dt", [None, 0.02])
def test_phase_is_continuous_through_right_half_plane_roots(dt):
    # alpha/de at t = 20 s had poles and zeros in the right half plane whose imaginary
    # parts (0.069 .. 0.103 rad/s) made the summed principal angles jump 360 deg; the
    # phase must equal numpy's unwrapped angle of G itself, up to one multiple of 360
    poles = [0.16 + 0.069j, 0.16 - 0.069j, -0.39 + 2.29j, -0.39 - 2.29j]
    zeros = [0.09 + 0.103j, 0.09 - 0.103j, -5.0]
    if dt is not None:  # the same roots mapped to z = e^(s dt)
        poles, zeros = list(np.exp(np.array(poles) * dt)), list(np.exp(np.array(zeros) * dt))
    tf = _tf(zeros, poles, 3.0, dt)
    w = np.logspace(-3, math.log10(math.pi / dt) - 1e-6 if dt else 3, 20001)
    x = 1j * w if dt is None else np.exp(1j * w * dt)
    g = 3.0 * np.prod([x - z for z in zeros], axis=0) / np.prod([x - p for p in poles], axis=0)
    want = np.degrees(np.unwrap(np.angle(g)))
    got = phase_deg(tf, w)
    shift = got[0] - want[0]
    assert shift == pytest.approx(360.0 * round(shift / 360.0), abs=1e-6)
    assert got - shift == pytest.approx(want, abs=1e-6)


def test_analytic_and_numerical_disagreement_is_a_warning_near_apogee():
    # at t = 21.5 s (reference alpha ~11 deg) the derivative model, linear in alpha,
    # parts from the nonlinear one: compare the JSON's two B matrices block by block
    rep = _report("21.5")
    num, ana = np.array(rep["B"]), np.array(rep["analytic"]["B"])
    de = rep["input_names"].index("de")
    moments = num[3:6, de]
    assert abs(ana[4, de] - num[4, de]) > 0.01 * np.max(np.abs(moments))  # M_de, by hand
    a = rep["analytic"]
    assert a["warning"].startswith("WARNING") and "M_de" in a["warning"]
    assert "the margins use the numerical model" in a["warning"]
    m_de = next(d for d in a["differences"] if d["entry"] == "M_de")
    assert m_de["relative"] == pytest.approx((ana[4, de] - num[4, de]) / num[4, de], rel=1e-9)
    # in coast the two agree within 1 % of every block: no warning
    assert _report("8")["analytic"]["warning"] is None


def test_pitch_drift_is_named_from_its_eigenvector_near_apogee():
    # at 21.5 s the drift (the gravity turning the path, |lambda| ~ g sin(gamma) / V) has
    # merged with the speed mode into 0.19 +- 0.42j, which was called the phugoid, while a
    # slow real eigenvalue near -1.4e-4 got the drift's name
    rep = _report("21.5")
    drift = [m for m in rep["modes"] if m["name"].startswith("pitch drift")]
    assert len(drift) == 1
    lam = complex(*drift[0]["eigenvalue"])
    closed = abs(complex(*drift[0]["approx_eigenvalue"]))
    assert lam.imag > 0.0 and 0.5 < abs(lam) / closed < 2.0
    slow = [m for m in rep["modes"] if abs(complex(*m["eigenvalue"])) < 1e-3]
    slow = [m for m in slow if m["subsystem"] == "longitudinal"]
    assert slow and all(not m["name"].startswith("pitch drift") for m in slow)
    # its eigenvector lives on the pitch attitude and the horizontal path (scaled)
    vec = np.array(rep["eigenvectors"]["re"]) + 1j * np.array(rep["eigenvectors"]["im"])
    eig = np.array([complex(*e) for e in rep["eigenvalues"]])
    v = vec[:, int(np.argmin(np.abs(eig - lam)))]
    v0 = rep["condition"]["airspeed_mps"]
    scaled = np.abs(v) * np.array([1 / v0] * 3 + [1 / abs(lam)] * 3 + [1] * 3 + [abs(lam) / v0] * 3)
    share = np.sum(scaled[[4, 7, 9, 10]] ** 2) / np.sum(scaled**2)
    assert share > 0.4
    # in coast the names stand as before
    names = {m["name"] for m in _report("8")["modes"]}
    assert {"short period", "speed", "pitch drift", "altitude"} <= names


def test_root_locus_view_holds_the_design_point():
    # p/da with the servo at max q: the design gain moves the roll pole from -38 to
    # about -129 rad/s, beyond the singularities the view used to be sized by
    rep = _report("3")
    tf_rep = rep["transfer_functions"]["p/da"]
    k = tf_rep["margins"]["loop_gain"]
    l_p = rep["A"][3][3]
    l_da = rep["B"][3][rep["input_names"].index("da")]
    wn, zeta = 2 * math.pi * 12.0, 0.7
    poles = np.roots(np.polymul([1.0, -l_p], [1.0, 2 * zeta * wn, wn * wn]))
    tf = _tf([], poles, l_da * wn * wn)
    lim = locus_limit(tf, (k,))
    closed = np.roots(np.polyadd(np.real(np.poly(poles)), [k * l_da * wn * wn]))
    assert np.all(np.abs(closed) < lim)
    assert np.max(np.abs(closed)) > 1.5 * abs(l_p)  # (the old view stopped at 1.5 |L_p|)


def test_loci_of_the_designed_loops_only_unless_all_loci():
    # 12 of the 25 plots were loci of channels no loop is closed on (cross channels,
    # alpha, beta, h): by default the loops with margins get one, --all-loci every channel
    from hil.reports.linear_plots import locus_channels

    rep = _report("8")
    tfs = {}
    for key, d in rep["transfer_functions"].items():
        z = [complex(*x) for x in d["zeros"]]
        p = [complex(*x) for x in d["poles"]]
        tfs[key] = _tf(z, p, d["gain"]) if d["gain"] else _tf([], p, 0.0)
    gains = {
        k: d["margins"]["loop_gain"] for k, d in rep["transfer_functions"].items() if "margins" in d
    }
    assert set(locus_channels(tfs, gains)) == {
        "q/de",
        "theta/de",
        "p/da",
        "phi/da",
        "r/dr",
        "psi/dr",
    }
    every = set(locus_channels(tfs, gains, all_loci=True))
    assert {"beta/da", "alpha/de", "h/de"} <= every and "p/dr" not in every  # (no path)

"""Transfer functions against the state-space model, and margins of hand-worked loops."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from dynamics.linear.inputs import control_inputs
from dynamics.linear.jacobian import numerical_model
from dynamics.linear.margins import closed_loop_poles, margins, root_locus
from dynamics.linear.statespace import LATERAL, LONGITUDINAL
from dynamics.linear.transfer import (
    channel_states,
    channel_transfer_functions,
    from_state_space,
    output_row,
    transfer_function,
)
from dynamics.linear.trim import reference_at_time
from tests.linear_cases import plant


@pytest.fixture(scope="module")
def coast_model():
    rocket, model, rows = plant()
    return numerical_model(model, reference_at_time(rows, 8.0), control_inputs(rocket.airframe))


def _block(lin, out, inp):
    idx = channel_states(lin, out, inp, True)
    return (
        lin.A[np.ix_(idx, idx)],
        lin.B[idx, lin.input_index(inp)],
        output_row(lin, out)[idx],
    )


@pytest.mark.parametrize("out,inp", [("alpha", "de"), ("theta", "de"), ("beta", "dr")])
def test_poles_and_response_match_the_state_space_model_up_to_the_stated_rule(
    coast_model, out, inp
):
    tf = transfer_function(coast_model, out, inp)
    a, b, c = _block(coast_model, out, inp)
    eig = np.linalg.eigvals(a)
    radius = np.max(np.abs(eig))
    for p in tf.poles:  # the poles are eigenvalues of the channel's subsystem
        assert np.min(np.abs(eig - p)) < 1e-8 * radius
    # an eigenvalue that is not a pole is uncontrollable or unobservable (PBH: [lam I - A,
    # b] or [lam I - A; c] loses rank), or it cancelled against a zero of the full
    # C (sI - A)^-1 B (scipy's ss2zpk) by the stated rule: |p - z| <= 1e-3 max(|p|, |z|),
    # or both within 1e-3 rad/s of the origin
    full_zeros, _, _ = signal.ss2zpk(a, b.reshape(-1, 1), c.reshape(1, -1), np.zeros((1, 1)))
    n = len(b)
    bound = np.zeros(4)
    ws = np.array([0.3, 5.0, 18.0, 200.0])
    for lam in eig:
        if np.min(np.abs(tf.poles - lam)) < 1e-8 * radius:
            continue
        m = lam * np.eye(n) - a
        ctrb = np.linalg.svd(np.column_stack([m, b]), compute_uv=False)[-1]
        obsv = np.linalg.svd(np.vstack([m, c]), compute_uv=False)[-1]
        if min(ctrb, obsv) < 1e-9 * radius:
            continue
        z = full_zeros[np.argmin(np.abs(full_zeros - lam))]
        d = abs(z - lam)
        assert d <= 1e-3 * max(abs(z), abs(lam)) * 1.01 or max(abs(z), abs(lam)) <= 1e-3, lam
        # cancelling (s - z)/(s - p) changes G(jw) by the factor 1 + (p - z)/(jw - p)
        bound += d / np.abs(1j * ws - lam)
    # so the response at a few points is C (jwI - A)^-1 B within that bound
    for w, tol in zip(ws, bound, strict=True):
        direct = c @ np.linalg.solve(1j * w * np.eye(len(b)) - a, b)
        assert abs(tf(1j * w) - direct) <= (1.01 * tol + 1e-6) * abs(direct)
    # and scipy's polynomial route gives the same rational function away from the pairs
    num, den = signal.ss2tf(a, b.reshape(-1, 1), c.reshape(1, -1), np.zeros((1, 1)))
    s = 200.0 + 700.0j
    assert tf(s) == pytest.approx(np.polyval(num[0], s) / np.polyval(den, s), rel=1e-5)
    # in climbing coast the pitch-drift / spiral pole is unstable: no DC gain, said so
    dc, reason = tf.dc_gain_or_reason()
    assert dc is None and reason.startswith("unstable pole")


def test_channels_live_on_their_subsystems(coast_model):
    tfs = channel_transfer_functions(coast_model)
    for key in ("theta/de", "alpha/de", "q/de", "h/de", "phi/da", "p/da", "psi/dr", "beta/dr"):
        assert key in tfs
    assert set(channel_states(coast_model, "q", "de", True)) == set(LONGITUDINAL)
    assert set(channel_states(coast_model, "p", "da", True)) == set(LATERAL)
    # p/da of an axisymmetric rocket is first order, L_da / (s - L_p) (eq 154): the roll
    # angle (uncontrollable from p) cancels
    p_da = tfs["p/da"]
    a = coast_model.A
    assert len(p_da.poles) == 1
    assert p_da.poles[0].real == pytest.approx(a[3, 3], rel=1e-6)
    assert p_da.gain == pytest.approx(coast_model.B[3, 1], rel=1e-6)
    # roll from rudder of a symmetric cruciform is zero (11.4)
    assert tfs["p/dr"].gain == 0.0


def _tf(num, den):
    a, b, c, _ = signal.tf2ss(num, den)
    return from_state_space(a, b[:, 0], c[0])


def test_gain_margin_of_k_over_s_s1_s2():
    # G = K / (s (s+1)(s+2)): phase -90 - atan w - atan(w/2) = -180 where
    # w * w/2 = 1, w = sqrt(2); |G(j sqrt 2)| = K / (sqrt2 sqrt3 sqrt6) = K / 6, GM = 6 / K
    for k in (1.0, 2.0, 3.0):
        mg = margins(_tf([1.0], [1.0, 3.0, 2.0, 0.0]), k)
        assert mg.phase_crossover_rad_s == pytest.approx(math.sqrt(2.0), rel=1e-8)
        assert mg.gain_margin == pytest.approx(6.0 / k, rel=1e-8)
        assert mg.gain_margin_db == pytest.approx(20 * math.log10(6.0 / k), rel=1e-8)
    # at K = 2: |G| = 1 where x (1 + x)(4 + x) = 4 with x = w^2, i.e. x^3 + 5x^2 + 4x - 4 = 0
    x = max(r.real for r in np.roots([1.0, 5.0, 4.0, -4.0]) if abs(r.imag) < 1e-12)
    wc = math.sqrt(x)
    pm = 180.0 - 90.0 - math.degrees(math.atan(wc) + math.atan(wc / 2.0))
    mg = margins(_tf([1.0], [1.0, 3.0, 2.0, 0.0]), 2.0)
    assert mg.gain_crossover_rad_s == pytest.approx(wc, rel=1e-8)
    assert mg.phase_margin_deg == pytest.approx(pm, rel=1e-8)


def test_phase_margin_of_a_type_one_loop():
    # G = sqrt2 / (s (s + 1)): |G(j1)| = sqrt2 / sqrt2 = 1, phase -90 - 45: PM = 45 deg,
    # and the phase never reaches -180: no phase crossover, infinite gain margin
    mg = margins(_tf([math.sqrt(2.0)], [1.0, 1.0, 0.0]))
    assert mg.gain_crossover_rad_s == pytest.approx(1.0, rel=1e-8)
    assert mg.phase_margin_deg == pytest.approx(45.0, rel=1e-8)
    assert mg.gain_margin is None


def test_root_locus_crosses_the_axis_at_the_gain_margin():
    # 1 + k / (s (s+1)(s+2)) = 0 at k = 6: s^3 + 3 s^2 + 2 s + 6 = (s + 3)(s^2 + 2):
    # poles -3 and +-j sqrt 2, the same crossing as the gain margin above
    tf = _tf([1.0], [1.0, 3.0, 2.0, 0.0])
    poles = np.sort_complex(closed_loop_poles(tf, 6.0))
    assert poles == pytest.approx(np.sort_complex([-3.0, -1j * math.sqrt(2), 1j * math.sqrt(2)]))
    locus = root_locus(tf, np.linspace(0.0, 10.0, 101))
    assert locus.shape == (101, 3)
    assert np.sort_complex(locus[0]) == pytest.approx(np.sort_complex([-2.0, -1.0, 0.0]), abs=1e-9)
    # branches are continuous: no jump larger than the step would move a root
    assert np.max(np.abs(np.diff(locus, axis=0))) < 0.5


def test_phase_margin_of_a_high_gain_loop_crossing_far_above_its_pole():
    # G = 1000 / (s + 1) (a roll-rate loop): |G(jw)| = 1000 / sqrt(1 + w^2) = 1 at
    # w = sqrt(1000^2 - 1), three decades above the pole; PM = 180 - atan(w) deg
    wc = math.sqrt(1000.0**2 - 1.0)
    mg = margins(_tf([1000.0], [1.0, 1.0]))
    assert mg.gain_crossover_rad_s == pytest.approx(wc, rel=1e-8)
    assert mg.phase_margin_deg == pytest.approx(180.0 - math.degrees(math.atan(wc)), rel=1e-8)
    # a zero at the origin, G = 1e-3 s / (s + 1): |G| = 1e-3 w / sqrt(1 + w^2) < 1e-3 for all w,
    # so no crossover anywhere however far the range is widened
    assert margins(_tf([1e-3, 0.0], [1.0, 1.0])).gain_crossover_rad_s is None


def test_closed_loop_stability_beside_the_margins_of_an_unstable_plant():
    # G = 1 / (s - 1), delta = -k y: closed-loop pole s = 1 - k, stable only for k > 1,
    # while G has one pole in the right half plane at every k
    tf = _tf([1.0], [1.0, -1.0])
    for k, stable in ((0.5, False), (3.0, True)):
        mg = margins(tf, k)
        assert mg.open_loop_unstable_poles == 1
        assert mg.closed_loop_stable is stable
    # k = 3: |3 / (jw - 1)| = 1 at w = sqrt(8); angle = -(180 - atan(w)), PM = atan(sqrt 8)
    mg = margins(tf, 3.0)
    assert mg.gain_crossover_rad_s == pytest.approx(math.sqrt(8.0), rel=1e-8)
    assert mg.phase_margin_deg == pytest.approx(math.degrees(math.atan(math.sqrt(8.0))), rel=1e-8)

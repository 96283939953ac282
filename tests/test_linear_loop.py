"""The loop as flown: servo, delay (Pade) and the flight computer's zero-order hold.

The example's roll loop (canard rocket, t = 3 s, its own roll_gain) is checked against
a frequency sweep and scipy's ZOH built independently of the code, and against `fly`."""

from __future__ import annotations

import functools
import json
import math
import tomllib

import numpy as np
import pytest
from scipy import interpolate, signal

from dynamics.linear.loop import pade_coefficients, zoh
from hil.cli import main
from tests.linear_cases import CONFIGS

CANARD = CONFIGS / "canard-controlled.toml"
SPEC = tomllib.loads(CANARD.read_text())
ROLL_GAIN = SPEC["control"]["roll_gain"]  # 0.015 rad per rad/s
WN = 2.0 * math.pi * SPEC["servo"]["natural_freq_hz"]
ZETA = SPEC["servo"]["damping"]
IMU_LATENCY = 0.0005  # s: the default [sensors.imu] latency_s (the file sets none)


@functools.cache
def _report(*args: str) -> dict:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["linearize", str(CANARD), "--t", "3", *args, "--json"]) == 0
    return json.loads(buf.getvalue())


def _roll_plant(rep: dict) -> tuple[float, float]:
    a, b = np.array(rep["A"]), np.array(rep["B"])
    return a[3, 3], b[3, rep["input_names"].index("da")]  # L_p, L_da


@pytest.mark.parametrize("order", [1, 2, 3, 5])
def test_pade_coefficients_match_scipy_from_the_taylor_series(order):
    # e^(-x) = sum (-x)^k / k!; scipy.interpolate.pade builds p/q from those coefficients
    tau = 0.004
    taylor = [(-1.0) ** k / math.factorial(k) for k in range(2 * order + 1)]
    p, q = interpolate.pade(taylor, order)
    num, den = pade_coefficients(tau, order)
    # scipy's are in x = s tau, ascending after poly1d; rescale to s and normalise
    want_num = np.array([p.coeffs[i] * tau ** (order - i) for i in range(order + 1)])
    want_den = np.array([q.coeffs[i] * tau ** (order - i) for i in range(order + 1)])
    assert num == pytest.approx(want_num / want_den[0], rel=1e-10)
    assert den == pytest.approx(want_den / want_den[0], rel=1e-10)


def test_zoh_matches_scipy_cont2discrete():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(4, 4)) - 2.0 * np.eye(4)
    b = rng.normal(size=4)
    ad, bd = zoh(a, b, 0.02)
    want = signal.cont2discrete((a, b.reshape(-1, 1), np.eye(4), np.zeros((4, 1))), 0.02)
    assert ad == pytest.approx(want[0], rel=1e-10, abs=1e-12)
    assert bd == pytest.approx(want[1][:, 0], rel=1e-10, abs=1e-12)


def test_roll_loop_with_the_servo_has_the_swept_negative_gain_margin():
    # continuous loop L = k L_da / (s - L_p) * wn^2 / (s^2 + 2 zeta wn s + wn^2): a dense
    # numpy sweep finds the phase crossover (Im L = 0, Re L < 0); GM = -20 log10 |L|
    rep = _report("--loop-gain", str(ROLL_GAIN), "--rate", "0", "--pade", "0")
    l_p, l_da = _roll_plant(rep)
    w = np.logspace(0, 4, 400_001)
    s = 1j * w
    loop = ROLL_GAIN * l_da / (s - l_p) * WN**2 / (s * s + 2 * ZETA * WN * s + WN**2)
    i = np.nonzero((np.sign(loop.imag[:-1]) != np.sign(loop.imag[1:])) & (loop.real[:-1] < 0))
    gm_db = -20.0 * math.log10(abs(loop[i[0][0]]))
    m = rep["transfer_functions"]["p/da"]["margins"]
    assert m["gain_margin_db"] == pytest.approx(gm_db, abs=0.01)
    assert m["gain_margin_db"] < -6.0 and not m["closed_loop_stable"]
    assert m["phase_crossover_rad_s"] == pytest.approx(w[i[0][0]], rel=1e-4)
    assert m["plant"]["gain_margin_db"] is None and m["plant"]["closed_loop_stable"]
    assert any("above the servo's bandwidth" in x for x in m["warnings"])


def test_roll_loop_sampled_at_50_hz_loses_stability_where_scipy_says():
    # the sampled loop (servo, the IMU's 0.5 ms as a 2nd-order Pade, ZOH at 50 Hz) built
    # with scipy alone: polynomials -> tf2ss -> cont2discrete(zoh); the critical gain k*
    # puts the largest closed-loop eigenvalue of Ad - k Bd Cd on the unit circle, and the
    # gain margin is k*/k
    rep = _report("--loop-gain", str(ROLL_GAIN))
    l_p, l_da = _roll_plant(rep)
    taylor = [(-1.0) ** k / math.factorial(k) for k in range(5)]
    p, q = interpolate.pade(taylor, 2)
    tau = IMU_LATENCY
    pn = np.array([p.coeffs[i] * tau ** (2 - i) for i in range(3)])
    pd = np.array([q.coeffs[i] * tau ** (2 - i) for i in range(3)])
    num = l_da * WN**2 * pn
    den = np.polymul(np.polymul([1.0, -l_p], [1.0, 2 * ZETA * WN, WN**2]), pd)
    a, b, c, d = signal.tf2ss(num, den)
    ad, bd, cd, _, _ = signal.cont2discrete((a, b, c, d), 1.0 / 50.0, method="zoh")

    def radius(k: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(ad - k * bd @ cd))))

    lo, hi = 1e-5, ROLL_GAIN
    assert radius(lo) < 1.0 < radius(hi)
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if radius(mid) < 1.0 else (lo, mid)
    gm_db = 20.0 * math.log10(lo / ROLL_GAIN)
    m = rep["transfer_functions"]["p/da"]["margins"]
    assert rep["loop"]["rate_hz"] == 50.0 and m["sampled"]
    assert m["gain_margin_db"] == pytest.approx(gm_db, abs=0.02)
    assert m["gain_margin_db"] < -12.0  # the issue: -12.7 dB (servo + ZOH, no latency)
    assert not m["closed_loop_stable"]
    # the continuous loop with the servo and the delay is beside it, less negative
    assert -12.0 < m["continuous"]["gain_margin_db"] < -6.0


def _flight(tmp_path, gain: float, dt: float):
    """The canard rocket with a 0.3 deg tail cant (to roll it) and a servo without
    free play (the linear model's servo), flown by `fly`'s loop with roll_gain ``gain``
    sampled every ``dt`` s, up to past max q."""
    from dynamics.offline import fly
    from hil.config import load_rocket
    from hil.config.flight_setup import build_controller, build_simulation

    text = CANARD.read_text()
    text = text.replace("roll_offset_deg = 45.0\n", "roll_offset_deg = 45.0\ncant_deg = 0.3\n")
    text = text.replace("deadband_deg = 0.1", "deadband_deg = 0.0")
    text = text.replace("backlash_deg = 0.2", "backlash_deg = 0.0")
    text = text.replace(f"roll_gain = {ROLL_GAIN}", f"roll_gain = {gain!r}")
    motor = (CONFIGS / "motors" / "rh-k600.eng").as_posix()
    text = text.replace('"motors/rh-k600.eng"', f'"{motor}"')
    path = tmp_path / "canted.toml"
    path.write_text(text)
    rocket = load_rocket(path)
    assert rocket.control.roll_gain == gain
    sim = build_simulation(rocket)
    rows = fly(sim, until="apogee", dt=dt, controller=build_controller(rocket), max_time=3.6)
    window = [r for r in rows if 2.5 <= r.t <= 3.5]  # max q is near 3.0 s
    return np.degrees([r.commands[0] for r in window])


def test_fly_chatters_at_the_example_gain_and_50_hz_and_not_with_6_db_margin(tmp_path):
    # the linear verdict in the nonlinear flight: at the example's gain the 50 Hz loop
    # is unstable (above), and the canard command swings to both sides far beyond the
    # 1.5 deg the cant needs; at the gain the sampled loop's margin says leaves 6 dB
    # (k* / 2), it holds still
    chatter = _flight(tmp_path, ROLL_GAIN, 0.02)
    assert chatter.min() < -5.0 and chatter.max() > 3.0
    assert np.sum(np.diff(np.sign(np.diff(chatter))) != 0) > 20  # it oscillates
    m = _report("--loop-gain", str(ROLL_GAIN))["transfer_functions"]["p/da"]["margins"]
    k_safe = ROLL_GAIN * 10.0 ** (m["gain_margin_db"] / 20.0) / 2.0
    steady = _flight(tmp_path, k_safe, 0.02)
    assert np.ptp(steady) < 0.1 and np.all(steady < 0.0)

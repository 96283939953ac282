"""Servo model against closed forms: step responses, rate limit, stops, backlash, load."""

from __future__ import annotations

import math

import pytest

from dynamics.actuators import ServoModel, ServoParams

DEG = math.pi / 180.0

# A servo with every nonlinearity out of the way, to expose the linear dynamics.
LINEAR = dict(rate_limit_dps=1e7, min_deg=-90.0, max_deg=90.0, deadband_deg=0.0, backlash_deg=0.0)


def run(servo: ServoModel, cmd: float, t_end: float, dt: float, load: float = 0.0) -> list[float]:
    n = round(t_end / dt)
    return [servo.step(cmd, dt, load) for _ in range(n)]


def test_first_order_step_matches_closed_form():
    # x(t) = 1 - exp(-t/tau) for a unit step from rest.
    tau = 0.03
    s = ServoModel(ServoParams(order=1, time_constant_s=tau, **LINEAR))
    dt = 1e-3
    ys = run(s, 1.0 * DEG, 0.2, dt)
    for k in (9, 29, 99, 199):
        t = (k + 1) * dt
        assert ys[k] == pytest.approx(DEG * (1.0 - math.exp(-t / tau)), rel=1e-9)


@pytest.mark.parametrize("zeta", [0.3, 0.5, 0.7])
def test_second_order_overshoot_and_peak_time(zeta):
    # Peak overshoot exp(-zeta pi / sqrt(1 - zeta^2)) at t_p = pi / (wn sqrt(1 - zeta^2)).
    fn = 15.0
    s = ServoModel(ServoParams(order=2, natural_freq_hz=fn, damping=zeta, **LINEAR))
    dt = 1e-5
    ys = run(s, 1.0 * DEG, 0.2, dt)
    peak = max(ys)
    k = ys.index(peak)
    wn = 2 * math.pi * fn
    assert peak / DEG - 1.0 == pytest.approx(
        math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=1e-6
    )
    assert (k + 1) * dt == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta**2)), abs=2 * dt)


def test_second_order_critically_and_over_damped_settle_without_overshoot():
    for zeta in (1.0, 2.0):
        s = ServoModel(ServoParams(order=2, damping=zeta, **LINEAR))
        ys = run(s, 1.0 * DEG, 1.0, 1e-3)
        assert max(ys) <= DEG * (1 + 1e-12)
        assert ys[-1] == pytest.approx(DEG, rel=1e-6)


def test_critical_damping_closed_form():
    # zeta = 1: x(t) = 1 - (1 + wn t) exp(-wn t).
    s = ServoModel(ServoParams(order=2, natural_freq_hz=10.0, damping=1.0, **LINEAR))
    wn = 2 * math.pi * 10.0
    ys = run(s, 10 * DEG, 0.05, 1e-3)
    t = 0.05
    assert ys[-1] == pytest.approx(10 * DEG * (1 - (1 + wn * t) * math.exp(-wn * t)), rel=1e-9)


@pytest.mark.parametrize("order", [1, 2])
def test_rate_limited_ramp_slope(order):
    # A 20 deg step at 400 deg/s: the middle of the move is a straight ramp at 400 deg/s.
    p = ServoParams(order=order, rate_limit_dps=400.0, deadband_deg=0.0, backlash_deg=0.0)
    s = ServoModel(p)
    dt = 1e-3
    ys = run(s, 20 * DEG, 0.1, dt)
    slope = (ys[15] - ys[5]) / (10 * dt)
    assert slope == pytest.approx(400 * DEG, rel=1e-9)
    assert s.rate <= 400 * DEG + 1e-12


def test_position_limits_hold_and_rate_zeroed():
    s = ServoModel(ServoParams(min_deg=-20.0, max_deg=20.0, backlash_deg=0.0))
    ys = run(s, 50 * DEG, 0.5, 1e-3)
    assert max(ys) <= 20 * DEG
    assert ys[-1] == pytest.approx(20 * DEG, abs=1e-12)
    assert s.shaft_rate == 0.0
    ys = run(s, -50 * DEG, 0.5, 1e-3)
    assert min(ys) >= -20 * DEG
    assert ys[-1] == pytest.approx(-20 * DEG, abs=1e-12)


@pytest.mark.parametrize("order", [1, 2])
def test_backlash_gap_on_reversal(order):
    # Approaching 2 deg from below the output lags the shaft by b/2; from above it leads
    # by b/2: the two settled outputs differ by exactly the backlash b.
    b = 0.5
    s = ServoModel(ServoParams(order=order, backlash_deg=b, deadband_deg=0.0, damping=1.0))
    run(s, 2 * DEG, 1.0, 1e-3)
    from_below = s.position
    run(s, 5 * DEG, 1.0, 1e-3)
    run(s, 2 * DEG, 1.0, 1e-3)
    from_above = s.position
    assert from_above - from_below == pytest.approx(b * DEG, rel=1e-6)
    assert from_below == pytest.approx((2 - b / 2) * DEG, rel=1e-6)


def test_backlash_small_reversal_inside_gap_does_not_move_output():
    b = 1.0
    s = ServoModel(ServoParams(order=1, backlash_deg=b, deadband_deg=0.0))
    run(s, 3 * DEG, 1.0, 1e-3)
    out = s.position
    run(s, 2.5 * DEG, 1.0, 1e-3)  # shaft reverses by 0.5 deg < gap of 1 deg
    assert s.position == out
    assert s.shaft_position == pytest.approx(2.5 * DEG, rel=1e-9)


def test_deadband_ignores_small_command_and_settles_within_it():
    db = 0.5
    s = ServoModel(ServoParams(order=1, deadband_deg=db, backlash_deg=0.0))
    run(s, 0.4 * DEG, 0.5, 1e-3)
    assert s.position == 0.0
    run(s, 3.0 * DEG, 0.5, 1e-3)
    assert abs(s.position - 3.0 * DEG) <= db * DEG
    assert s.position < 3.0 * DEG


def test_stall_torque_stops_motion_and_half_load_halves_speed():
    stall = 0.8
    base = dict(order=1, rate_limit_dps=200.0, deadband_deg=0.0, backlash_deg=0.0)
    s = ServoModel(ServoParams(stall_torque_nm=stall, **base))
    # Load -stall opposes a positive move: speed 0.
    run(s, 10 * DEG, 0.2, 1e-3, load=-stall)
    assert s.position == 0.0
    # Half the stall torque opposing: the rate-limited slope is half of 200 deg/s.
    s.reset()
    ys = run(s, 15 * DEG, 0.05, 1e-3, load=-0.5 * stall)
    assert (ys[20] - ys[10]) / 0.01 == pytest.approx(100 * DEG, rel=1e-9)
    # A load that aids the motion does not slow it.
    s.reset()
    ys = run(s, 15 * DEG, 0.05, 1e-3, load=+0.5 * stall)
    assert (ys[20] - ys[10]) / 0.01 == pytest.approx(200 * DEG, rel=1e-9)


def test_dt_convergence_with_rate_limit_active():
    # Default servo, a rate-limited 15 deg step, compared with a 10 us reference run.
    # The only dt-dependent part is when the rate limit lets go, which happens at the
    # first step boundary after the continuous exit: a delay d <= dt leaves a rate error
    # of about wn^2 lim d^2 / 2, i.e. a position error of order wn lim dt^2 (bound below).
    wn, lim = 2 * math.pi * 15.0, 400 * DEG
    times = (0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1)

    def traj(dt: float) -> list[float]:
        s = ServoModel(ServoParams(deadband_deg=0.0, backlash_deg=0.0))
        ys = run(s, 15 * DEG, 0.1, dt)
        return [ys[round(t / dt) - 1] for t in times]

    ref = traj(1e-5)
    errs = {}
    for dt in (5e-3, 2e-3, 1e-3, 1e-4):
        errs[dt] = max(abs(a - b) for a, b in zip(traj(dt), ref, strict=True))
        assert errs[dt] <= wn * lim * dt * dt
    assert errs[1e-4] < errs[5e-3] / 100
    s = ServoModel(ServoParams())
    ys = run(s, 15 * DEG, 1.0, 5e-3)
    assert ys[-1] == pytest.approx(15 * DEG, abs=0.2 * DEG)


def test_linear_part_is_exact_for_any_dt():
    # Without nonlinearities the zero-order-hold update is exact: dt = 5 ms and 0.1 ms
    # give the same position at t = 50 ms.
    def at(dt: float) -> float:
        s = ServoModel(ServoParams(order=2, **LINEAR))
        return run(s, 1 * DEG, 0.05, dt)[-1]

    assert at(5e-3) == pytest.approx(at(1e-4), rel=1e-9)


def test_deterministic_and_reset():
    a, b = ServoModel(), ServoModel()
    cmds = [math.sin(0.01 * k) * 10 * DEG for k in range(500)]
    ya = [a.step(c, 1e-3, 0.1) for c in cmds]
    yb = [b.step(c, 1e-3, 0.1) for c in cmds]
    assert ya == yb
    a.reset(5 * DEG)
    assert a.position == 5 * DEG and a.rate == 0.0


def test_stuck_servo_holds_whatever_the_command_and_moves_again_when_freed():
    # first order, linear: from rest at 2 deg, freed, a 10 deg command is followed as
    # x = 10 - 8 exp(-t/tau) deg (the closed form of the first test, shifted)
    tau = 0.03
    s = ServoModel(ServoParams(order=1, time_constant_s=tau, **LINEAR))
    run(s, 2.0 * DEG, 1.0, 1e-3)  # settled at 2 deg (1 s = 33 tau)
    s.stick()
    held = s.position
    assert held == pytest.approx(2.0 * DEG, rel=1e-9)
    assert run(s, 10.0 * DEG, 0.5, 1e-3)[-1] == held and s.rate == 0.0 and s.stuck
    s.stick(120.0 * DEG)  # told a position past the stop (90 deg): held at the stop
    assert s.step(0.0, 1e-3) == 90.0 * DEG and s.shaft_position == 90.0 * DEG
    s.stick(held)
    s.free()
    ys = run(s, 10.0 * DEG, 0.1, 1e-3)
    assert ys[49] == pytest.approx(DEG * (10.0 - 8.0 * math.exp(-0.05 / tau)), rel=1e-9)


def test_bad_params_rejected():
    with pytest.raises(ValueError, match="order"):
        ServoParams(order=3)
    with pytest.raises(ValueError, match="min_deg"):
        ServoParams(min_deg=10.0, max_deg=-10.0)

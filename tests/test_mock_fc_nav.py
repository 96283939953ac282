"""The loopback FC's vertical estimate takes its ground level on the pad, even when the
rocket leaves the pad before the calibration time has passed."""

from __future__ import annotations

from links.mocks.fc_estimator import G0, AttitudeEstimator
from links.mocks.fc_telemetry import NavEstimate, TelemetryConfig

A = 100.0  # m/s^2 of climb, straight up, from t = t_launch
IMU_DT = 0.004  # 250 Hz
BARO_EVERY = 5  # 50 Hz


def _fly(t_launch: float, t_end: float, ground: float = 1190.0) -> NavEstimate:
    """Perfect sensors: body x up, specific force g (+ A once launched) on body x,
    pressure altitude the true height above ``ground``."""
    att = AttitudeEstimator()
    nav = NavEstimate(TelemetryConfig(rate_hz=50.0))
    n = round(t_end / IMU_DT)
    for k in range(n + 1):
        t = k * IMU_DT
        tau = max(0.0, t - t_launch)
        f = G0 + (A if t >= t_launch else 0.0)
        att.update(IMU_DT, f, 0.0, 0.0, 0.0, 0.0, 0.0)
        nav.on_imu(IMU_DT, att, f, 0.0, 0.0)
        if k % BARO_EVERY == 0:
            nav.on_baro(t, ground + 0.5 * A * tau * tau)
    return nav


def test_launched_at_once_the_estimate_follows_the_climb():
    # launched at t = 0: the first baro sample is the ground. Truth at t = 2 s: h = A t^2/2
    # = 200 m, v = A t = 200 m/s. The prediction integrates the exact specific force
    # (forward Euler at 4 ms: v exact, h short by A t dt / 2 = 0.4 m); the correction
    # pulls toward a baro height held between 50 Hz samples, on average half a period
    # (10 ms) old, 2 m at 200 m/s: 3 m and 1 m/s bound it. Averaging the first
    # calib_s = 1 s of the climb into the ground level instead would put the ground at
    # the mean height A/6 = 16.7 m, and start the speed at 0 at t = 1 s (100 m/s off).
    nav = _fly(0.0, 2.0)
    assert nav.ground_alt == 1190.0
    assert abs(nav.h - 200.0) < 3.0
    assert abs(nav.vz_up - 200.0) < 1.0


def test_at_rest_the_ground_is_the_pads_average():
    # on the pad for 1.5 s (longer than calib_s): the ground is the mean of the pad's
    # samples, all 1190 m here; 1 s after the launch, h = A/2 = 50 m, v = 100 m/s (the
    # held baro's lag at 100 m/s: 1 m)
    nav = _fly(1.5, 2.5)
    assert nav.ground_alt == 1190.0
    assert abs(nav.h - 50.0) < 2.0
    assert abs(nav.vz_up - 100.0) < 1.0

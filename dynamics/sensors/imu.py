"""Accelerometer and gyroscope: lever arm, errors, vibration, saturation, quantisation.

Measurement model, per sensor, in this order (eq numbers are this docstring's):

1. lever arm: a = a_cg + w_dot x r + w x (w x r), r the IMU position from the CG, body axes;
2. axes: m = diag(1 + scale) R_mis a, with R_mis the small misalignment rotation;
3. + bias (fixed part + random walk: b_k = b_{k-1} + sigma_rw sqrt(dt) n);
4. + white noise, sigma = density sqrt(rate) (a density in units/sqrt(Hz) seen through
   an integrate-and-sample of period 1/rate);
5. + boost vibration while the motor burns: per-axis AR(1) (first-order low-pass) noise of
   stationary RMS ``vib_*_rms`` and corner ``vib_bandwidth_hz``, times the thrust fraction;
6. quantise to the LSB (round to nearest), then saturate as a two's-complement converter
   whose full scale is +-range: codes -N .. N - 1 with N = range / LSB, so a 16-bit
   +-16 g part reads at most +32767 LSB = 16 g * 32767/32768 and at least -16 g (PX4
   turns HIL_SENSOR's accelerometer into 16-bit counts at +-16 g: a reading of exactly
   +16 g would wrap to -16 g there). With quantisation off, clip at +-range exactly.

Input specific force is the true non-gravitational acceleration at the CG in body FRD
(a rocket standing on the pad: (+g, 0, 0)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dynamics.samples import ImuSample
from dynamics.sensors._vec import Vec3, matmul, rotation_from_vector
from dynamics.sensors.noise import NoiseStreams
from dynamics.sensors.timing import SensorTiming, TimedSensor

G0 = 9.80665  # m/s^2, standard gravity (the "g" of accelerometer data sheets)
_DEG = math.pi / 180.0
_ZERO: Vec3 = (0.0, 0.0, 0.0)


def _saturation(full_scale: float, lsb: float) -> tuple[float, float]:
    """(lowest, highest) reading of a converter of full scale +-``full_scale`` (step 6)."""
    if lsb <= 0.0:
        return -full_scale, full_scale
    ratio = full_scale / lsb
    return -math.floor(ratio + 1e-9) * lsb, (math.ceil(ratio - 1e-9) - 1) * lsb


@dataclass(frozen=True)
class ImuConfig:
    """IMU errors and timing. SI units: m/s^2, rad/s, m, s; ranges in g and deg/s.

    Defaults: a 16-bit MEMS IMU at +-16 g / +-2000 deg/s sampled at 250 Hz (PX4's
    simulator IMU rate). Set an LSB to 0 to turn quantisation off.
    """

    rate_hz: float = 250.0
    latency_s: float = 0.0005
    jitter_s: float = 20e-6
    lever_arm_m: Vec3 = _ZERO
    accel_range_g: float = 16.0
    gyro_range_dps: float = 2000.0
    accel_lsb: float = 16.0 * G0 / 32768.0
    gyro_lsb: float = 2000.0 * _DEG / 32768.0
    accel_noise_density: float = 2.0e-3  # m/s^2/sqrt(Hz)
    gyro_noise_density: float = 1.0e-4  # rad/s/sqrt(Hz)
    accel_bias: Vec3 = _ZERO
    gyro_bias: Vec3 = _ZERO
    accel_bias_rw: float = 1.0e-4  # m/s^2/sqrt(s)
    gyro_bias_rw: float = 1.0e-5  # rad/s/sqrt(s)
    accel_scale: Vec3 = _ZERO  # scale-factor error per axis (0.01 = +1 %)
    gyro_scale: Vec3 = _ZERO
    accel_misalignment: Vec3 = _ZERO  # small rotation vector, rad
    gyro_misalignment: Vec3 = _ZERO
    vib_accel_rms: float = 2.0  # m/s^2 per axis at full thrust
    vib_gyro_rms: float = 0.01  # rad/s per axis at full thrust
    vib_bandwidth_hz: float = 60.0

    def __post_init__(self) -> None:
        for name in ("accel_range_g", "gyro_range_dps"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"imu {name} must be > 0, got {getattr(self, name)!r}")
        for name in (
            "accel_lsb",
            "gyro_lsb",
            "accel_noise_density",
            "gyro_noise_density",
            "accel_bias_rw",
            "gyro_bias_rw",
            "vib_accel_rms",
            "vib_gyro_rms",
            "vib_bandwidth_hz",
        ):
            if getattr(self, name) < 0.0:
                raise ValueError(f"imu {name} must be >= 0, got {getattr(self, name)!r}")


def _axes_matrix(scale: Vec3, misalignment: Vec3) -> tuple[float, ...]:
    s = ((1.0 + scale[0], 0.0, 0.0), (0.0, 1.0 + scale[1], 0.0), (0.0, 0.0, 1.0 + scale[2]))
    m = matmul(s, rotation_from_vector(misalignment))
    return tuple(v for row in m for v in row)


class ImuModel(TimedSensor):
    """Stateful IMU: ``sample(t, f_cg, omega, omega_dot, thrust_fraction) -> ImuSample``."""

    def __init__(self, config: ImuConfig, streams: NoiseStreams, name: str = "imu") -> None:
        c = config
        self.config = c
        self.name = name
        self._n = streams.get(name)
        self.timing = SensorTiming(c.rate_hz, c.latency_s, c.jitter_s, streams.get(name + ".clock"))
        self._ma = _axes_matrix(c.accel_scale, c.accel_misalignment)
        self._mg = _axes_matrix(c.gyro_scale, c.gyro_misalignment)
        self._sig_a = c.accel_noise_density * math.sqrt(c.rate_hz)
        self._sig_g = c.gyro_noise_density * math.sqrt(c.rate_hz)
        self._alo, self._ahi = _saturation(c.accel_range_g * G0, c.accel_lsb)
        self._glo, self._ghi = _saturation(c.gyro_range_dps * _DEG, c.gyro_lsb)
        self._t_last: float | None = None
        self.reset_state()

    def reset_state(self) -> None:
        """Bias random walks back to zero, vibration state to rest."""
        self._ba = [0.0, 0.0, 0.0]
        self._bg = [0.0, 0.0, 0.0]
        self._va = [0.0, 0.0, 0.0]
        self._vg = [0.0, 0.0, 0.0]
        self._t_last = None

    @property
    def bias_walk(self) -> tuple[Vec3, Vec3]:
        """Current random-walk part of the (accel, gyro) biases."""
        return tuple(self._ba), tuple(self._bg)  # type: ignore[return-value]

    def sample(
        self,
        t: float,
        specific_force: Vec3,
        omega: Vec3,
        omega_dot: Vec3 = _ZERO,
        thrust_fraction: float = 0.0,
        lever_arm: Vec3 | None = None,
    ) -> ImuSample:
        """Measure at time ``t`` (s); ``lever_arm`` overrides the configured one (CG moves)."""
        c = self.config
        n = self._n.normal
        dt = self.config_period if self._t_last is None else max(t - self._t_last, 0.0)
        self._t_last = t

        fx, fy, fz = specific_force
        p, q, r = omega
        rx, ry, rz = c.lever_arm_m if lever_arm is None else lever_arm
        if rx != 0.0 or ry != 0.0 or rz != 0.0:
            dpx, dpy, dpz = omega_dot
            # w x r, then w x (w x r)
            cx, cy, cz = q * rz - r * ry, r * rx - p * rz, p * ry - q * rx
            fx += dpy * rz - dpz * ry + q * cz - r * cy
            fy += dpz * rx - dpx * rz + r * cx - p * cz
            fz += dpx * ry - dpy * rx + p * cy - q * cx

        ma, mg = self._ma, self._mg
        ax = ma[0] * fx + ma[1] * fy + ma[2] * fz
        ay = ma[3] * fx + ma[4] * fy + ma[5] * fz
        az = ma[6] * fx + ma[7] * fy + ma[8] * fz
        gx = mg[0] * p + mg[1] * q + mg[2] * r
        gy = mg[3] * p + mg[4] * q + mg[5] * r
        gz = mg[6] * p + mg[7] * q + mg[8] * r

        ba, bg = self._ba, self._bg
        if dt > 0.0:
            sa = c.accel_bias_rw * math.sqrt(dt)
            sg = c.gyro_bias_rw * math.sqrt(dt)
            for i in range(3):
                ba[i] += sa * n()
                bg[i] += sg * n()

        sig_a, sig_g = self._sig_a, self._sig_g
        ax += c.accel_bias[0] + ba[0] + sig_a * n()
        ay += c.accel_bias[1] + ba[1] + sig_a * n()
        az += c.accel_bias[2] + ba[2] + sig_a * n()
        gx += c.gyro_bias[0] + bg[0] + sig_g * n()
        gy += c.gyro_bias[1] + bg[1] + sig_g * n()
        gz += c.gyro_bias[2] + bg[2] + sig_g * n()

        if thrust_fraction > 0.0 and dt > 0.0:
            # AR(1) with stationary variance rms^2: x' = a x + sqrt(1 - a^2) rms n
            a = math.exp(-2.0 * math.pi * c.vib_bandwidth_hz * dt)
            k = math.sqrt(max(0.0, 1.0 - a * a))
            va, vg = self._va, self._vg
            for i in range(3):
                va[i] = a * va[i] + k * c.vib_accel_rms * n()
                vg[i] = a * vg[i] + k * c.vib_gyro_rms * n()
            ax += thrust_fraction * va[0]
            ay += thrust_fraction * va[1]
            az += thrust_fraction * va[2]
            gx += thrust_fraction * vg[0]
            gy += thrust_fraction * vg[1]
            gz += thrust_fraction * vg[2]

        la, lg = c.accel_lsb, c.gyro_lsb
        if la > 0.0:
            ax, ay, az = round(ax / la) * la, round(ay / la) * la, round(az / la) * la
        if lg > 0.0:
            gx, gy, gz = round(gx / lg) * lg, round(gy / lg) * lg, round(gz / lg) * lg
        alo, ahi, glo, ghi = self._alo, self._ahi, self._glo, self._ghi
        return ImuSample(
            t,
            min(max(ax, alo), ahi),
            min(max(ay, alo), ahi),
            min(max(az, alo), ahi),
            min(max(gx, glo), ghi),
            min(max(gy, glo), ghi),
            min(max(gz, glo), ghi),
        )

    @property
    def config_period(self) -> float:
        """The configured sample period, s."""
        return 1.0 / self.config.rate_hz

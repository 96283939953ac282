"""GPS receiver: geodetic fix of the true NED position, noise, loss of lock, latency.

Position error = random walk (``pos_rw_m_per_sqrt_s``, the slow wander of a real fix)
+ white noise; velocity error white. The fix is lost when the kinematic acceleration
magnitude exceeds ``max_accel_g`` or the speed ``max_speed_mps`` (the CoCom-style export
limit, 515 m/s) and comes back once the receiver has been within both limits for
``reacquire_s``. While lost: fix_type 0, no satellites, the last fix held, accuracies
``lost_accuracy_m``. Altitudes share the pad altitude's datum (the geoid is not modelled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dynamics.samples import GpsSample
from dynamics.sensors.geodesy import LocalFrame
from dynamics.sensors.noise import NoiseStreams
from dynamics.sensors.timing import SensorTiming, TimedSensor

G0 = 9.80665
FIX_NONE = 0
FIX_3D = 3

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class GpsConfig:
    """GPS errors, limits and timing (m, m/s, s). Defaults: a u-blox M8/M9-class receiver."""

    rate_hz: float = 10.0
    latency_s: float = 0.1
    jitter_s: float = 1e-3
    eph_m: float = 1.2
    epv_m: float = 1.8
    satellites: int = 12
    pos_white_h_m: float = 0.3
    pos_white_v_m: float = 0.5
    pos_rw_m_per_sqrt_s: float = 0.01
    vel_noise_h_mps: float = 0.05
    vel_noise_v_mps: float = 0.08
    max_accel_g: float = 4.0
    max_speed_mps: float = 515.0
    reacquire_s: float = 2.0
    lost_accuracy_m: float = 99.99

    def __post_init__(self) -> None:
        for name in ("max_accel_g", "max_speed_mps"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"gps {name} must be > 0, got {getattr(self, name)!r}")
        for name in (
            "reacquire_s",
            "pos_white_h_m",
            "pos_white_v_m",
            "pos_rw_m_per_sqrt_s",
            "vel_noise_h_mps",
            "vel_noise_v_mps",
        ):
            if getattr(self, name) < 0.0:
                raise ValueError(f"gps {name} must be >= 0, got {getattr(self, name)!r}")


class GpsModel(TimedSensor):
    """Stateful receiver: ``sample(t, pos_ned, vel_ned, accel_mps2) -> GpsSample``.

    ``accel_mps2`` is the magnitude of the kinematic (inertial) acceleration, which is what
    a receiver's tracking loops see (on the pad it is 0, not g).
    """

    def __init__(
        self,
        config: GpsConfig,
        streams: NoiseStreams,
        pad_lat_deg: float,
        pad_lon_deg: float,
        pad_alt_m: float,
        name: str = "gps",
    ) -> None:
        c = config
        self.config = c
        self.name = name
        self.frame = LocalFrame(pad_lat_deg, pad_lon_deg, pad_alt_m)
        self._n = streams.get(name)
        self.timing = SensorTiming(c.rate_hz, c.latency_s, c.jitter_s, streams.get(name + ".clock"))
        self._walk = [0.0, 0.0, 0.0]
        self._t_last: float | None = None
        self._locked = True
        self._ok_since: float | None = None
        self._last: GpsSample | None = None

    @property
    def has_fix(self) -> bool:
        """Whether the receiver has a fix now."""
        return self._locked

    def _update_lock(self, t: float, speed: float, accel: float) -> None:
        c = self.config
        over = accel > c.max_accel_g * G0 or speed > c.max_speed_mps
        if over:
            self._locked = False
            self._ok_since = None
        elif not self._locked:
            if self._ok_since is None:
                self._ok_since = t
            if t - self._ok_since >= c.reacquire_s - 1e-9:
                self._locked = True
                self._ok_since = None

    def sample(self, t: float, pos_ned: Vec3, vel_ned: Vec3, accel_mps2: float = 0.0) -> GpsSample:
        """Measure at time ``t`` from the true NED position, velocity and acceleration."""
        c = self.config
        n = self._n.normal
        dt = 1.0 / c.rate_hz if self._t_last is None else max(t - self._t_last, 0.0)
        self._t_last = t
        w = self._walk
        s = c.pos_rw_m_per_sqrt_s * math.sqrt(dt)
        w[0] += s * n()
        w[1] += s * n()
        w[2] += s * n()
        pn = pos_ned[0] + w[0] + c.pos_white_h_m * n()
        pe = pos_ned[1] + w[1] + c.pos_white_h_m * n()
        pd = pos_ned[2] + w[2] + c.pos_white_v_m * n()
        vn = vel_ned[0] + c.vel_noise_h_mps * n()
        ve = vel_ned[1] + c.vel_noise_h_mps * n()
        vd = vel_ned[2] + c.vel_noise_v_mps * n()

        vx, vy, vz = vel_ned
        self._update_lock(t, math.sqrt(vx * vx + vy * vy + vz * vz), accel_mps2)
        if not self._locked:
            last = self._last
            if last is None:
                lat, lon, h = self.frame.to_geodetic(pn, pe, pd)
                return GpsSample(
                    t, lat, lon, h, 0.0, 0.0, 0.0, FIX_NONE, c.lost_accuracy_m, c.lost_accuracy_m, 0
                )
            return GpsSample(
                t,
                last.lat_deg,
                last.lon_deg,
                last.alt_m,
                last.vn,
                last.ve,
                last.vd,
                FIX_NONE,
                c.lost_accuracy_m,
                c.lost_accuracy_m,
                0,
            )
        lat, lon, h = self.frame.to_geodetic(pn, pe, pd)
        out = GpsSample(t, lat, lon, h, vn, ve, vd, FIX_3D, c.eph_m, c.epv_m, c.satellites)
        self._last = out
        return out

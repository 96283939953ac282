"""The loopback FC's navigation estimate and the telemetry a PX4 would send of it.

Vertical channel: a complementary filter. The accelerometer's specific force, rotated to
NED by the attitude estimate and with gravity added, predicts height and vertical speed;
the barometer (pressure altitude minus the ground level averaged over the first
``calib_s`` seconds of samples) corrects them with gains ``k_h`` (1/s) and ``k_v`` (1/s^2).
The ground level is taken on the pad: a specific force above ``liftoff_g`` (the motor
burning) ends its averaging at once, with the samples so far (or the next one), and the
estimate starts there at rest. A rocket launched before ``calib_s`` had passed would
otherwise average its own climb into the ground level and start its estimate at zero
speed in the boost (the height off by the mean height climbed for the rest of the
flight: 21 m for the canard rocket launched at once).
Horizontal: the last HIL_GPS fix relative to the first one (flat earth) and its velocity.

The telemetry: ATTITUDE_QUATERNION, LOCAL_POSITION_NED, ALTITUDE, GLOBAL_POSITION_INT at
``rate_hz`` and ESTIMATOR_STATUS at 1 Hz, stamped with the FC's clock (in lockstep the
HIL_SENSOR time_usec it answers, as PX4 does: time_boot_ms = time_usec // 1000).
``alt_bias_m`` is added to every altitude it reports (a fault to score, not flown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from links.mavlink.wire import mavlink
from links.mocks.fc_estimator import G0, AttitudeEstimator

EARTH_RADIUS_M = 6_371_000.0
# ESTIMATOR_STATUS flags (MAVLink ESTIMATOR_STATUS_FLAGS)
EST_ATTITUDE = 1
EST_VELOCITY_HORIZ = 2
EST_VELOCITY_VERT = 4
EST_POS_HORIZ_REL = 8
EST_POS_HORIZ_ABS = 16
EST_POS_VERT_ABS = 32


@dataclass
class TelemetryConfig:
    """What the loopback FC streams of its estimate (``rate_hz`` 0: nothing)."""

    rate_hz: float = 0.0
    alt_bias_m: float = 0.0
    calib_s: float = 1.0
    k_h: float = 2.0
    k_v: float = 1.0
    liftoff_g: float = 2.0


class NavEstimate:
    """Height, vertical speed (baro + accelerometer) and horizontal position (GPS)."""

    def __init__(self, cfg: TelemetryConfig) -> None:
        self.cfg = cfg
        self._calib: list[float] = []
        self._calib_t0: float | None = None
        self.ground_alt: float | None = None
        self.h = 0.0  # m above the ground level
        self.vz_up = 0.0  # m/s, up positive
        self.gps_origin: tuple[float, float, float] | None = None  # lat, lon (deg), alt (m)
        self.n = self.e = 0.0
        self.vn = self.ve = 0.0
        self.gps_ok = False
        self.lat_deg = self.lon_deg = 0.0
        self.alt_amsl = 0.0
        self._baro_h = 0.0
        self._lifted_off = False  # the pad's calibration ended by the motor's thrust

    @property
    def vertical_valid(self) -> bool:
        """Whether the baro altitude has its ground reference yet."""
        return self.ground_alt is not None

    def on_baro(self, t: float, alt: float) -> None:
        """Take a barometric altitude sample (m) at FC time ``t``."""
        if self.ground_alt is None:
            if self._calib_t0 is None:
                self._calib_t0 = t
            self._calib.append(alt)
            if self._lifted_off or t - self._calib_t0 >= self.cfg.calib_s:
                self._set_ground()
            return
        self._baro_h = alt - self.ground_alt
        self.alt_amsl = alt

    def _set_ground(self) -> None:
        """The ground level from the pad's samples; the estimate at rest on it."""
        self.ground_alt = sum(self._calib) / len(self._calib)
        self.h = self._baro_h = self._calib[-1] - self.ground_alt
        self.vz_up = 0.0

    def on_imu(self, dt: float, att: AttitudeEstimator, ax: float, ay: float, az: float) -> None:
        """Predict with the specific force in NED (up component) plus gravity, correct
        with the latest baro height."""
        if self.ground_alt is None and not self._lifted_off:
            if ax * ax + ay * ay + az * az > (self.cfg.liftoff_g * G0) ** 2:
                self._lifted_off = True
                if self._calib:
                    self._set_ground()
        if self.ground_alt is None or not att.initialised or not 0.0 < dt < 0.5:
            return
        ux, uy, uz = att.up_in_body()
        a_up = ux * ax + uy * ay + uz * az - G0
        r = self._baro_h - self.h
        self.h += dt * (self.vz_up + self.cfg.k_h * r)
        self.vz_up += dt * (a_up + self.cfg.k_v * r)

    def on_gps(self, m: mavlink.MAVLink_message) -> None:
        """Take a HIL_GPS fix for the horizontal estimate."""
        if m.fix_type < 3:
            self.gps_ok = False
            return
        lat, lon, alt = m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3
        if not (math.isfinite(lat) and math.isfinite(lon)):
            return
        if self.gps_origin is None:
            self.gps_origin = (lat, lon, alt)
        lat0, lon0, _ = self.gps_origin
        self.n = math.radians(lat - lat0) * EARTH_RADIUS_M
        self.e = math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
        self.vn, self.ve = m.vn * 0.01, m.ve * 0.01
        self.lat_deg, self.lon_deg = lat, lon
        self.gps_ok = True


class TelemetryStreamer:
    """Builds the telemetry messages when due (by FC time)."""

    def __init__(self, cfg: TelemetryConfig) -> None:
        self.cfg = cfg
        self._next_us: int | None = None
        self._next_status_us: int | None = None
        self.sent = 0

    def due(self, time_usec: int, att: AttitudeEstimator, nav: NavEstimate) -> list:
        """The messages due at FC time ``time_usec`` (empty when none)."""
        cfg = self.cfg
        if cfg.rate_hz <= 0.0 or not att.initialised:
            return []
        out = []
        if self._next_status_us is None or time_usec >= self._next_status_us:
            self._next_status_us = time_usec + 1_000_000
            out.append(self._status(time_usec, nav))
        if self._next_us is not None and time_usec < self._next_us:
            return out
        self._next_us = time_usec + int(1e6 / cfg.rate_hz)
        ms = (time_usec // 1000) & 0xFFFFFFFF
        out.append(
            mavlink.MAVLink_attitude_quaternion_message(
                ms, att.qw, att.qx, att.qy, att.qz, 0.0, 0.0, 0.0, [0.0, 0.0, 0.0, 0.0]
            )
        )
        if nav.vertical_valid:
            h = nav.h + cfg.alt_bias_m
            out.append(
                mavlink.MAVLink_local_position_ned_message(
                    ms, nav.n, nav.e, -h, nav.vn, nav.ve, -nav.vz_up
                )
            )
            amsl = nav.ground_alt + h
            out.append(
                mavlink.MAVLink_altitude_message(time_usec, amsl, amsl, h, h, math.nan, math.nan)
            )
            if nav.gps_ok:
                out.append(
                    mavlink.MAVLink_global_position_int_message(
                        ms,
                        int(round(nav.lat_deg * 1e7)),
                        int(round(nav.lon_deg * 1e7)),
                        int(round(amsl * 1000.0)),
                        int(round(h * 1000.0)),
                        _i16(nav.vn * 100.0),
                        _i16(nav.ve * 100.0),
                        _i16(-nav.vz_up * 100.0),
                        65535,
                    )
                )
        self.sent += len(out)
        return out

    def _status(self, time_usec: int, nav: NavEstimate) -> mavlink.MAVLink_message:
        flags = EST_ATTITUDE
        if nav.vertical_valid:
            flags |= EST_VELOCITY_VERT | EST_POS_VERT_ABS
        if nav.gps_ok:
            flags |= EST_VELOCITY_HORIZ | EST_POS_HORIZ_REL | EST_POS_HORIZ_ABS
        return mavlink.MAVLink_estimator_status_message(
            time_usec, flags, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        )


def _i16(x: float) -> int:
    return int(max(-32768, min(32767, round(x))))

"""MAVLink messages from the plain sample types: units, masks and wire-width clamps.

Units are PX4's (see the protocols page): HIL_SENSOR accelerations are specific force in
body FRD (m/s^2), rates rad/s, field gauss, pressures hPa, pressure altitude m, °C.
Every integer field is clamped to its wire width and every NaN sent as 0, each counted
in a ``FieldClamps`` (pymavlink raises struct.error on overflow, and a supersonic rocket
overflows the int16 cm/s velocities).
"""

from __future__ import annotations

import math

import dynamics.samples as samples
from dynamics.samples import (
    BaroSample,
    DiffPressureSample,
    GpsSample,
    ImuSample,
    MagSample,
)
from links.mavlink.counters import FieldClamps
from links.mavlink.hot import finite_float32
from links.mavlink.wire import (
    FIELDS_ACCEL,
    FIELDS_BARO,
    FIELDS_DIFF,
    FIELDS_GYRO,
    FIELDS_MAG,
    mavlink,
)

INT16 = (-32768, 32767)
UINT16_MAX = 65535
INT32 = (-(2**31), 2**31 - 1)
COG_UNKNOWN = 65535
_G0 = 9.80665
# below this ground speed the course over ground is sent as unknown
_COG_MIN_SPEED = 0.1


def fields_updated(
    accel: bool = False,
    gyro: bool = False,
    mag: bool = False,
    baro: bool = False,
    diff: bool = False,
) -> int:
    """The HIL_SENSOR mask with the whole group of each fresh sensor set."""
    mask = 0
    if accel:
        mask |= FIELDS_ACCEL
    if gyro:
        mask |= FIELDS_GYRO
    if mag:
        mask |= FIELDS_MAG
    if baro:
        mask |= FIELDS_BARO
    if diff:
        mask |= FIELDS_DIFF
    return mask


_SENSOR_KEYS = tuple(
    "HIL_SENSOR." + k
    for k in (
        "xacc",
        "yacc",
        "zacc",
        "xgyro",
        "ygyro",
        "zgyro",
        "xmag",
        "ymag",
        "zmag",
        "abs_pressure",
        "diff_pressure",
        "pressure_alt",
        "temperature",
    )
)


_CLAMP_ORDER = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 10)  # imu, mag, baro, then diff


def hil_sensor_values(
    clamps: FieldClamps,
    imu: ImuSample | None,
    baro: BaroSample | None,
    mag: MagSample | None,
    diff: DiffPressureSample | None,
) -> tuple[float, ...]:
    """HIL_SENSOR's 13 float fields in wire order (xacc .. temperature), clamped and
    counted as ``hil_sensor`` does; a missing sample sends zeros."""
    if imu is not None:
        a = (imu.ax, imu.ay, imu.az, imu.gx, imu.gy, imu.gz)
    else:
        a = (0.0,) * 6
    m = (mag.mx, mag.my, mag.mz) if mag is not None else (0.0, 0.0, 0.0)
    dp = diff.diff_pressure_pa * 0.01 if diff is not None else 0.0
    if baro is not None:
        values = (*a, *m, baro.pressure_pa * 0.01, dp, baro.pressure_alt_m, baro.temperature_c)
    else:
        values = (*a, *m, 0.0, dp, 0.0, 0.0)
    if finite_float32(values):
        return values
    # a value to clamp or zero: every field through the counted clamp, in the order
    # ``hil_sensor`` counts them (a zero of a missing sample passes uncounted)
    f = clamps.float_field
    out = list(values)
    for i in _CLAMP_ORDER:
        out[i] = f(_SENSOR_KEYS[i], values[i])
    return tuple(out)


def hil_sensor(
    clamps: FieldClamps,
    time_usec: int,
    imu: ImuSample | None,
    baro: BaroSample | None,
    mag: MagSample | None,
    diff: DiffPressureSample | None,
    fields: int,
    sensor_id: int = 0,
) -> mavlink.MAVLink_hil_sensor_message:
    """HIL_SENSOR (107). A missing sample sends zeros; its bits in ``fields`` are the caller's."""
    f = clamps.float_field
    if imu is not None:
        ax = f("HIL_SENSOR.xacc", imu.ax)
        ay = f("HIL_SENSOR.yacc", imu.ay)
        az = f("HIL_SENSOR.zacc", imu.az)
        gx = f("HIL_SENSOR.xgyro", imu.gx)
        gy = f("HIL_SENSOR.ygyro", imu.gy)
        gz = f("HIL_SENSOR.zgyro", imu.gz)
    else:
        ax = ay = az = gx = gy = gz = 0.0
    if mag is not None:
        mx = f("HIL_SENSOR.xmag", mag.mx)
        my = f("HIL_SENSOR.ymag", mag.my)
        mz = f("HIL_SENSOR.zmag", mag.mz)
    else:
        mx = my = mz = 0.0
    if baro is not None:
        p_hpa = f("HIL_SENSOR.abs_pressure", baro.pressure_pa * 0.01)
        alt = f("HIL_SENSOR.pressure_alt", baro.pressure_alt_m)
        temp = f("HIL_SENSOR.temperature", baro.temperature_c)
    else:
        p_hpa = alt = temp = 0.0
    dp_hpa = f("HIL_SENSOR.diff_pressure", diff.diff_pressure_pa * 0.01) if diff else 0.0
    return mavlink.MAVLink_hil_sensor_message(
        int(time_usec),
        ax,
        ay,
        az,
        gx,
        gy,
        gz,
        mx,
        my,
        mz,
        p_hpa,
        dp_hpa,
        alt,
        temp,
        int(fields) & 0xFFFFFFFF,
        sensor_id,
    )


def hil_gps(clamps: FieldClamps, time_usec: int, gps: GpsSample) -> mavlink.MAVLink_hil_gps_message:
    """HIL_GPS (113): degE7, mm, accuracies and velocities in cm and cm/s, cog in cdeg."""
    c = clamps.int_field
    vn, ve, vd = gps.vn, gps.ve, gps.vd
    ground = math.hypot(vn, ve) if vn == vn and ve == ve else math.nan
    if ground == ground and ground >= _COG_MIN_SPEED:
        cog = c("HIL_GPS.cog", math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0, 0, 35999)
    else:
        cog = COG_UNKNOWN
    return mavlink.MAVLink_hil_gps_message(
        int(time_usec),
        c("HIL_GPS.fix_type", gps.fix_type, 0, 255),
        c("HIL_GPS.lat", gps.lat_deg * 1e7, *INT32),
        c("HIL_GPS.lon", gps.lon_deg * 1e7, *INT32),
        c("HIL_GPS.alt", gps.alt_m * 1000.0, *INT32),
        c("HIL_GPS.eph", gps.eph_m * 100.0, 0, UINT16_MAX),
        c("HIL_GPS.epv", gps.epv_m * 100.0, 0, UINT16_MAX),
        c("HIL_GPS.vel", ground * 100.0, 0, UINT16_MAX),
        c("HIL_GPS.vn", vn * 100.0, *INT16),
        c("HIL_GPS.ve", ve * 100.0, *INT16),
        c("HIL_GPS.vd", vd * 100.0, *INT16),
        cog,
        c("HIL_GPS.satellites_visible", gps.satellites, 0, 255),
        0,
        0,
    )


def hil_state_quaternion(
    clamps: FieldClamps, time_usec: int, truth: samples.GroundTruth
) -> mavlink.MAVLink_hil_state_quaternion_message:
    """HIL_STATE_QUATERNION (115), ground truth.

    ``truth.q`` is (w, x, y, z) body->NED; ``rates`` body p, q, r rad/s; ``v_ned`` m/s
    sent as int16 cm/s; airspeeds m/s as uint16 cm/s; ``accel_body`` specific force m/s^2
    in body FRD, sent as int16 milli-g.
    """
    q, rates, v_ned, accel_body = truth.q, truth.rates, truth.v_ned, truth.accel_body
    c = clamps.int_field
    f = clamps.float_field
    k = "HIL_STATE_QUATERNION."
    quat = [f(k + "attitude_quaternion", x) for x in q]
    mg = 1000.0 / _G0
    return mavlink.MAVLink_hil_state_quaternion_message(
        int(time_usec),
        quat,
        f(k + "rollspeed", rates[0]),
        f(k + "pitchspeed", rates[1]),
        f(k + "yawspeed", rates[2]),
        c(k + "lat", truth.lat_deg * 1e7, *INT32),
        c(k + "lon", truth.lon_deg * 1e7, *INT32),
        c(k + "alt", truth.alt_m * 1000.0, *INT32),
        c(k + "vx", v_ned[0] * 100.0, *INT16),
        c(k + "vy", v_ned[1] * 100.0, *INT16),
        c(k + "vz", v_ned[2] * 100.0, *INT16),
        c(k + "ind_airspeed", truth.ind_airspeed * 100.0, 0, UINT16_MAX),
        c(k + "true_airspeed", truth.true_airspeed * 100.0, 0, UINT16_MAX),
        c(k + "xacc", accel_body[0] * mg, *INT16),
        c(k + "yacc", accel_body[1] * mg, *INT16),
        c(k + "zacc", accel_body[2] * mg, *INT16),
    )


def system_time(
    clamps: FieldClamps, time_unix_usec: int, time_boot_ms: int
) -> mavlink.MAVLink_system_time_message:
    """SYSTEM_TIME (2): wall-clock µs since the Unix epoch and ms since boot."""
    return mavlink.MAVLink_system_time_message(
        clamps.int_field("SYSTEM_TIME.time_unix_usec", time_unix_usec, 0, 2**64 - 1),
        clamps.int_field("SYSTEM_TIME.time_boot_ms", time_boot_ms, 0, 2**32 - 1),
    )


def heartbeat(
    mav_type: int,
    autopilot: int,
    base_mode: int = 0,
    custom_mode: int = 0,
    system_status: int = mavlink.MAV_STATE_ACTIVE,
) -> mavlink.MAVLink_heartbeat_message:
    """HEARTBEAT (0)."""
    return mavlink.MAVLink_heartbeat_message(
        mav_type, autopilot, base_mode & 0xFF, custom_mode, system_status, 3
    )


def statustext(
    text: str, severity: int = mavlink.MAV_SEVERITY_INFO
) -> mavlink.MAVLink_statustext_message:
    """STATUSTEXT (253), cut to the 50 characters the field holds."""
    return mavlink.MAVLink_statustext_message(severity, text.encode("utf-8")[:50], 0, 0)

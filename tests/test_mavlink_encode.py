"""Encoders: units, masks, MAVLink 2 framing and wire-width clamps (no sockets)."""

import math

import dynamics.samples as samples
from dynamics.samples import (
    BaroSample,
    DiffPressureSample,
    GpsSample,
    ImuSample,
    MagSample,
)
from links.mavlink import encode
from links.mavlink.counters import FieldClamps
from links.mavlink.wire import mavlink, new_codec


def _roundtrip(msg):
    tx = new_codec(1, 220)
    buf = msg.pack(tx)
    rx = new_codec(9, 9)
    out = rx.parse_buffer(buf)
    assert out is not None and len(out) == 1
    return buf, out[0]


def test_field_groups_are_px4s():
    # protocols page: accel bits 0-2, gyro 3-5, mag 6-8, baro bits 9+11+12, diff bit 10
    assert encode.fields_updated(accel=True) == 0b111
    assert encode.fields_updated(gyro=True) == 0b111 << 3
    assert encode.fields_updated(mag=True) == 0b111 << 6
    assert encode.fields_updated(baro=True) == (1 << 9) | (1 << 11) | (1 << 12)
    assert encode.fields_updated(diff=True) == 1 << 10
    assert encode.fields_updated(True, True, True, True, True) == 0x1FFF
    assert encode.fields_updated(accel=True, gyro=True) == 0x3F
    assert encode.fields_updated() == 0


def test_hil_sensor_units_and_id_extension_survive_mavlink2():
    clamps = FieldClamps()
    imu = ImuSample(0.0, 9.81, -0.25, 0.125, 0.5, -0.75, 1.25)
    baro = BaroSample(0.0, 101325.0, 15.0, 12.5)
    mag = MagSample(0.0, 0.21506, 0.01021, 0.42974)
    diff = DiffPressureSample(0.0, 612.5)
    msg = encode.hil_sensor(clamps, 123456789, imu, baro, mag, diff, 0x1FFF, sensor_id=3)
    buf, m = _roundtrip(msg)
    assert buf[0] == 0xFD  # MAVLink 2 start byte
    assert m.get_type() == "HIL_SENSOR"
    assert m.id == 3  # extension field: lost in MAVLink 1 framing
    assert m.time_usec == 123456789
    assert math.isclose(m.abs_pressure, 1013.25, rel_tol=1e-6)  # Pa -> hPa
    assert math.isclose(m.diff_pressure, 6.125, rel_tol=1e-6)
    assert math.isclose(m.pressure_alt, 12.5, rel_tol=1e-6)
    assert math.isclose(m.temperature, 15.0, rel_tol=1e-6)
    for got, want in zip(
        (m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro, m.xmag, m.ymag, m.zmag),
        (9.81, -0.25, 0.125, 0.5, -0.75, 1.25, 0.21506, 0.01021, 0.42974),
        strict=True,
    ):
        assert math.isclose(got, want, rel_tol=1e-6)  # float32 on the wire
    assert m.fields_updated == 0x1FFF
    assert clamps.total == 0


def test_hil_gps_units_and_clamps_at_400_mps():
    clamps = FieldClamps()
    # 400 m/s north, 10 m/s east, 400 m/s up (vd = -400): int16 cm/s holds +-327.67 m/s
    gps = GpsSample(0.0, 47.3977419, 8.5455938, 488.25, 400.0, 10.0, -400.0, 3, 1.5, 2.5, 12)
    _buf, m = _roundtrip(encode.hil_gps(clamps, 5_000_000, gps))
    assert m.lat == 473977419 and m.lon == 85455938  # degE7
    assert m.alt == 488250  # mm
    assert (m.eph, m.epv) == (150, 250)  # cm
    assert (m.vn, m.ve, m.vd) == (32767, 1000, -32768)
    # ground speed hypot(400, 10) = 400.125 m/s = 40012 cm/s fits uint16
    assert m.vel == 40012
    # course atan2(10, 400) = 1.4321 deg
    assert m.cog == round(math.degrees(math.atan2(10.0, 400.0)) * 100)
    assert (m.fix_type, m.satellites_visible) == (3, 12)
    assert clamps.clamped == {"HIL_GPS.vn": 1, "HIL_GPS.vd": 1}


def test_hil_gps_at_rest_has_unknown_course_and_nan_is_zeroed_and_counted():
    clamps = FieldClamps()
    gps = GpsSample(0.0, 1.0, 2.0, 3.0, 0.0, 0.0, math.nan, 3, math.nan, 1.0, 8)
    _buf, m = _roundtrip(encode.hil_gps(clamps, 1, gps))
    assert m.cog == 65535
    assert m.vd == 0 and m.eph == 0
    assert clamps.nan == {"HIL_GPS.vd": 1, "HIL_GPS.eph": 1}


def test_hil_gps_vel_uint16_clamp():
    clamps = FieldClamps()
    # 700 m/s ground speed = 70000 cm/s > 65535
    gps = GpsSample(0.0, 0.0, 0.0, 0.0, 300.0, 632.4555, 0.0, 3, 1.0, 1.0, 8)
    _buf, m = _roundtrip(encode.hil_gps(clamps, 1, gps))
    assert m.vel == 65535 and m.ve == 32767 and m.vn == 30000
    assert clamps.clamped["HIL_GPS.vel"] == 1


def test_hil_state_quaternion_40g_and_supersonic_clamped():
    clamps = FieldClamps()
    g0 = 9.80665
    q = (math.cos(0.3), 0.0, math.sin(0.3), 0.0)
    truth = samples.GroundTruth(
        q,
        (0.1, -0.2, 0.3),
        47.0,
        8.0,
        1500.0,
        (10.0, -20.0, -450.0),
        420.0,
        700.0,
        (40.0 * g0, 0.5 * g0, -1.0 * g0),
    )
    msg = encode.hil_state_quaternion(clamps, 7, truth)
    _buf, m = _roundtrip(msg)
    assert m.xacc == 32767  # 40 g = 40000 milli-g > int16
    assert m.yacc == 500 and m.zacc == -1000
    assert (m.vx, m.vy, m.vz) == (1000, -2000, -32768)
    assert m.ind_airspeed == 42000
    assert m.true_airspeed == 65535  # 70000 cm/s > uint16
    assert m.alt == 1500000
    assert math.isclose(m.attitude_quaternion[2], math.sin(0.3), rel_tol=1e-6)
    assert clamps.clamped == {
        "HIL_STATE_QUATERNION.xacc": 1,
        "HIL_STATE_QUATERNION.vz": 1,
        "HIL_STATE_QUATERNION.true_airspeed": 1,
    }


def test_heartbeat_is_a_rocket_without_autopilot():
    _buf, m = _roundtrip(encode.heartbeat(mavlink.MAV_TYPE_ROCKET, mavlink.MAV_AUTOPILOT_INVALID))
    assert m.type == 9 and m.autopilot == 8

"""The high-power example flown past Mach 1 in lockstep against the mock FC, every sensor
on: HIL_SENSOR units and masks against the true state, clamps, accelerometer clipping,
GPS loss and reacquisition, the tlog read back by pymavlink, and the apogee of `fly`.
"""

import math
import struct

import numpy as np
import pytest
from pygeomag import GeoMag

from dynamics.offline import fly
from hil.config import load_rocket
from hil.config.flight_setup import build_simulation
from tests.hil_helpers import events, fly_session, rocket_copy, state, tlog_messages

G0 = 9.80665
PAD_ALT = 1400.0
LAT, LON = 32.99, -106.97
ELEV = math.radians(85.0)
T_LAUNCH = 1.0
SEED = 7
SENSORS = """
[sensors.imu]
accel_range_g = 8.0
[sensors.pitot]
rate_hz = 50.0
[hil]
ground_truth = true
"""


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hp")
    path = rocket_copy(tmp, "highpower-transonic.toml", SENSORS)
    summary, run = fly_session(
        path,
        tmp / "runs",
        clock="lockstep",
        duration_s=T_LAUNCH + 31.0,
        launch_on=f"time:{T_LAUNCH}",
        seed=SEED,
    )
    ev = events(run)
    base = next(e for e in ev if e["event"] == "time_base")
    st = state(run)
    tlog = run / "telemetry.tlog"
    msgs = tlog_messages(tlog, ["HIL_SENSOR", "HIL_GPS", "HIL_STATE_QUATERNION"])
    by = {"HIL_SENSOR": [], "HIL_GPS": [], "HIL_STATE_QUATERNION": []}
    for m in msgs:
        by[m.get_type()].append(m)
    return dict(
        summary=summary,
        run=run,
        path=path,
        events=ev,
        base_us=base["time_base_us"],
        dt_us=base["dt_us"],
        st=st,
        **by,
    )


def tick_of(fl, m):
    return (m.time_usec - fl["base_us"]) // fl["dt_us"]


def body_from_ned(q, v):
    """R(q)^T v for q = (w, x, y, z) body->NED, written out independently."""
    w, x, y, z = q
    r = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return [sum(r[i][j] * v[i] for i in range(3)) for j in range(3)]


def row_q(st, i):
    return (st["q0"][i], st["q1"][i], st["q2"][i], st["q3"][i])


def test_flight_completes_past_mach_1_without_error(flight):
    s = flight["summary"]
    assert s["ended"] == "completed"
    assert s["max_mach"] > 1.0
    # the tlog holds every HIL_SENSOR sent, a lockstep resend (an answer slower than
    # [hil] lockstep_resend_s, on a loaded machine) included
    assert s["messages"]["hil_sensor"] + s["link"]["lockstep_resends"] == len(flight["HIL_SENSOR"])


def test_apogee_matches_offline_fly_within_half_percent(flight):
    # Same file, same seed, same wind and turbulence; `fly` takes variable steps (<= 20 ms,
    # ending on thrust breakpoints), the run fixed 1 ms steps: both converge to one apogee.
    ref = build_simulation(load_rocket(flight["path"]), seed=SEED)
    fly(ref, until="apogee", record=False)
    got = flight["summary"]["apogee_m"]
    assert abs(got - ref.record.apogee_m) / ref.record.apogee_m < 0.005


def test_time_usec_strictly_increasing_by_the_sensor_period(flight):
    t = np.array([m.time_usec for m in flight["HIL_SENSOR"]], dtype=np.int64)
    # 1 kHz physics, 250 Hz sensors: every 4 ticks, 4000 µs; a lockstep resend repeats
    # the HIL_SENSOR before it (step 0), nothing else
    assert len(t) > 7000
    d = np.diff(t)
    assert set(d[d != 0].tolist()) == {4000}
    assert np.count_nonzero(d == 0) == flight["summary"]["link"]["lockstep_resends"]


def test_masks_are_whole_groups_and_only_when_fresh(flight):
    groups = {"accel": 0x7, "gyro": 0x38, "mag": 0x1C0, "baro": 0x1A00, "diff": 0x400}
    sens = flight["HIL_SENSOR"]
    fields = {
        "mag": lambda m: (m.xmag, m.ymag, m.zmag),
        "baro": lambda m: (m.abs_pressure, m.pressure_alt, m.temperature),
        "diff": lambda m: (m.diff_pressure,),
    }
    counts = dict.fromkeys(groups, 0)
    prev = None
    for m in sens:
        fu = m.fields_updated
        assert fu & ~0x1FFF == 0
        for g, bits in groups.items():
            assert fu & bits in (0, bits), (g, hex(fu))
            counts[g] += bool(fu & bits)
        if prev is not None:
            for g, get in fields.items():
                if not fu & groups[g]:
                    assert get(m) == get(prev), g  # nothing new: the last sample repeated
        prev = m
    n = len(sens)
    # the IMU runs at the HIL_SENSOR rate; mag 100 Hz, baro 50 Hz, pitot 50 Hz of 250 Hz
    assert counts["accel"] == counts["gyro"] >= n - 2
    assert abs(counts["mag"] / n - 0.4) < 0.01
    assert abs(counts["baro"] / n - 0.2) < 0.01
    assert abs(counts["diff"] / n - 0.2) < 0.01


def pad_messages(fl):
    return [m for m in fl["HIL_SENSOR"] if tick_of(fl, m) < 1000 * T_LAUNCH - 10]


def test_pad_pressure_temperature_and_pressure_altitude(flight):
    st = flight["st"]
    d = st["d"][0]
    h = PAD_ALT - d  # the sensor (at the CG) stands a little above the pad
    # US 1976 troposphere: geopotential H = R0 h / (R0 + h), p = p0 (1 - L H / T0)^(g0 / (R L))
    r0 = 6356766.0
    hg = r0 * h / (r0 + h)
    rgas = 8.31432 / 0.0289644
    t_std = 288.15 - 0.0065 * hg
    p = 101325.0 * (t_std / 288.15) ** (G0 / (rgas * 0.0065))
    baro = [m for m in pad_messages(flight) if m.fields_updated & 0x1A00]
    p_hpa = np.mean([m.abs_pressure for m in baro])
    assert abs(p_hpa - p / 100.0) < 0.05  # hPa; noise 1.5 Pa, drift 0.2 Pa/sqrt(s)
    # the file's +5 K temperature offset, reported in °C
    temp = np.mean([m.temperature for m in baro])
    assert abs(temp - (t_std + 5.0 - 273.15)) < 0.05
    # pressure altitude: the standard atmosphere inverted at the measured pressure
    for m in baro[:20]:
        ha = 288.15 / 0.0065 * (1.0 - (m.abs_pressure * 100.0 / 101325.0) ** (rgas * 0.0065 / G0))
        assert abs(m.pressure_alt - ha) < 0.3
    assert abs(np.mean([m.pressure_alt for m in baro]) - hg) < 0.5


def test_pad_specific_force_gyro_and_mag(flight):
    st = flight["st"]
    pad = pad_messages(flight)
    q = row_q(st, 0)
    # on the rail the rail holds the rocket up: specific force = -gravity = g up,
    # i.e. g sin(85°) along body +x and g cos(85°) across it. Normal gravity
    # (Somigliana) at the latitude, free-air reduced to the pad altitude.
    s2 = math.sin(math.radians(LAT)) ** 2
    g = 9.7803253359 * (1 + 0.00193185265241 * s2) / math.sqrt(1 - 0.00669437999013 * s2)
    g *= 1.0 - 2.0 * (PAD_ALT - st["d"][0]) / 6371000.0
    f_exp = body_from_ned(q, (0.0, 0.0, -g))
    assert abs(f_exp[0] - g * math.sin(ELEV)) < 1e-6
    assert abs(math.hypot(f_exp[1], f_exp[2]) - g * math.cos(ELEV)) < 1e-6
    acc = np.mean([(m.xacc, m.yacc, m.zacc) for m in pad], axis=0)
    assert np.allclose(acc, f_exp, atol=0.01)
    gyro = np.mean([(m.xgyro, m.ygyro, m.zgyro) for m in pad], axis=0)
    assert np.all(np.abs(gyro) < 2e-3)
    # WMM field at the pad on the file's date, nT -> gauss, rotated into body axes
    r = GeoMag().calculate(glat=LAT, glon=LON, alt=PAD_ALT / 1000.0, time=2026.9)
    b_exp = body_from_ned(q, (r.x * 1e-5, r.y * 1e-5, r.z * 1e-5))
    mags = [m for m in pad if m.fields_updated & 0x1C0]
    b = np.mean([(m.xmag, m.ymag, m.zmag) for m in mags], axis=0)
    assert np.allclose(b, b_exp, atol=0.002)  # 3 mgauss noise, ~100 samples


def test_in_flight_gyro_and_coasting_specific_force(flight):
    st, sens = flight["st"], flight["HIL_SENSOR"]
    rows = {int(k): i for i, k in enumerate(st["tick"])}
    burnout = 3.8  # s of flight, the motor file's last point
    checked = 0
    rng = 8.0 * G0
    for m in sens:
        k = tick_of(flight, m)
        i = rows[k]
        tf = st["t_flight_s"][i]
        if not (burnout + 0.2 < tf < 25.0):
            continue
        # the sample was taken 1 or 2 ticks earlier (0.5 ms latency, 20 µs jitter)
        best = None
        for j in (i - 1, i - 2):
            f_exp = [st[c][j] / st["mass"][j] for c in ("fx", "fy", "fz")]
            f_exp = [max(-rng, min(rng, x)) for x in f_exp]
            w_exp = (st["p"][j], st["q"][j], st["r"][j])
            err = max(
                max(abs(a - b) for a, b in zip((m.xacc, m.yacc, m.zacc), f_exp, strict=True)),
                max(
                    abs(a - b) * 20 for a, b in zip((m.xgyro, m.ygyro, m.zgyro), w_exp, strict=True)
                ),
            )
            best = err if best is None else min(best, err)
        assert best < 0.2, (tf, best)
        checked += 1
    assert checked > 4000


def test_accelerometer_clipped_exactly_at_its_range(flight):
    # +-8 g with the default 16-bit step of the +-16 g part (16 g / 32768): 16384 codes
    # each side, so the boost (above 8 g) reads the top code, 8 g * 16383/16384, exactly
    top = f32(16383 * (16.0 * G0 / 32768))
    xs = [m.xacc for m in flight["HIL_SENSOR"]]
    assert max(xs) == top
    assert sum(x == top for x in xs) > 50
    assert all(-8.0 * G0 <= x <= top for x in xs)


def test_ground_truth_velocity_clamped_not_wrapped_and_counted(flight):
    st = flight["st"]
    rows = {int(k): i for i, k in enumerate(st["tick"])}
    clamped = 0
    for m in flight["HIL_STATE_QUATERNION"]:
        i = rows[tick_of(flight, m)]
        q = row_q(st, i)
        # NED velocity = R(q) v_body; vertical component only needed
        w, x, y, z = q
        u, v, ww = st["u"][i], st["v"][i], st["w"][i]
        vd = 2 * (x * z - w * y) * u + 2 * (y * z + w * x) * v + (1 - 2 * (x * x + y * y)) * ww
        want = vd * 100.0
        if want < -32768:
            assert m.vz == -32768  # clamped at the int16 limit, never wrapped positive
            clamped += 1
        else:
            assert abs(m.vz - want) <= 1.0
    assert clamped > 100
    link = flight["summary"]["link"]
    assert link["clamps"]["HIL_STATE_QUATERNION.vz"] == clamped
    assert link["clamps_total"] >= clamped


def test_gps_lost_in_boost_and_reacquired_after_reacquire_s(flight):
    st, gps = flight["st"], flight["HIL_GPS"]
    launched = st["launched"] > 0
    i0 = int(np.argmax(launched))
    # kinematic acceleration from the state log: d/dt of NED velocity (central differences)
    n = len(st["tick"])
    vned = np.zeros((n, 3))
    for i in range(n):
        w, x, y, z = row_q(st, i)
        b = (st["u"][i], st["v"][i], st["w"][i])
        vned[i] = [
            (1 - 2 * (y * y + z * z)) * b[0]
            + 2 * (x * y - w * z) * b[1]
            + 2 * (x * z + w * y) * b[2],
            2 * (x * y + w * z) * b[0]
            + (1 - 2 * (x * x + z * z)) * b[1]
            + 2 * (y * z - w * x) * b[2],
            2 * (x * z - w * y) * b[0]
            + 2 * (y * z + w * x) * b[1]
            + (1 - 2 * (x * x + y * y)) * b[2],
        ]
    acc = np.linalg.norm(np.gradient(vned, 0.001, axis=0), axis=1)
    high = np.nonzero((acc > 4.0 * G0) & launched)[0]
    t_high_first, t_high_last = st["t_s"][high[0]], st["t_s"][high[-1]]
    fixes = [(tick_of(flight, m) / 1000.0, m.fix_type) for m in gps]
    lost = [t for t, f in fixes if f == 0]
    assert lost, "the fix is never lost"
    assert all(f == 3 for t, f in fixes if t < st["t_s"][i0])  # 3D fix on the pad
    # lost within a GPS period plus its 0.1 s latency of the acceleration passing 4 g
    assert t_high_first <= lost[0] <= t_high_first + 0.1 + 0.1 + 0.01
    # back once the acceleration has stayed below 4 g for reacquire_s = 2 s
    back = next(t for t, f in fixes if f == 3 and t > lost[-1])
    assert t_high_last + 2.0 <= back <= t_high_last + 2.0 + 0.1 + 0.1 + 0.01
    assert all(f == 3 for t, f in fixes if t > back)


def test_gps_position_consistent_with_ned_position(flight):
    st, gps = flight["st"], flight["HIL_GPS"]
    rows = {int(k): i for i, k in enumerate(st["tick"])}
    # WGS-84 radii of curvature at the pad: meridian M and prime vertical N
    a, e2 = 6378137.0, 6.69437999014e-3
    s2 = math.sin(math.radians(LAT)) ** 2
    big_n = a / math.sqrt(1 - e2 * s2)
    big_m = a * (1 - e2) / (1 - e2 * s2) ** 1.5
    checked = 0
    for m in gps:
        if m.fix_type != 3:
            continue
        i = rows[tick_of(flight, m)]
        j = max(0, i - 100)  # 0.1 s latency
        n_, e_, d_ = st["n"][j], st["e"][j], st["d"][j]
        h = PAD_ALT - d_
        lat = LAT + math.degrees(n_ / (big_m + h))
        lon = LON + math.degrees(e_ / ((big_n + h) * math.cos(math.radians(LAT))))
        speed = math.sqrt(st["u"][j] ** 2 + st["v"][j] ** 2 + st["w"][j] ** 2)
        tol = 3.0 + 0.003 * speed  # noise + random walk, and ±2 ms of sample timing
        assert abs(m.lat * 1e-7 - lat) * big_m * math.pi / 180 < tol
        assert abs(m.lon * 1e-7 - lon) * big_n * math.cos(math.radians(LAT)) * math.pi / 180 < tol
        assert abs(m.alt * 1e-3 - h) < tol
        checked += 1
    assert checked > 200


def test_tlog_holds_both_directions_and_events_show_flight(flight):
    msgs = tlog_messages(flight["run"] / "telemetry.tlog", ["HIL_ACTUATOR_CONTROLS", "HEARTBEAT"])
    assert (
        sum(m.get_type() == "HIL_ACTUATOR_CONTROLS" for m in msgs) >= len(flight["HIL_SENSOR"]) - 1
    )
    names = [e["event"] for e in flight["events"]]
    for want in ("launch", "liftoff", "rail_exit", "burnout", "apogee"):
        assert want in names

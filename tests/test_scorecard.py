"""rocket-hil scorecard: a lockstep run against the loopback FC sending its estimate as
telemetry (with a known altitude bias), scored against the state log; the clear errors."""

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from hil.cli import main
from hil.errors import UserError
from hil.scorecard.fc_track import TELEMETRY_TYPES
from hil.scorecard.score import error_stats, quat_angle_deg, score_run
from hil.scorecard.truth import PHASES
from links.mocks.fc_telemetry import TelemetryConfig
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import CONFIGS, events, fly_session, rocket_copy, state, tlog_messages

BIAS_M = 7.0
ARM_S = 3.0
pytestmark = pytest.mark.xdist_group("scorecard")


def fc_cfg(rate_hz: float, bias: float = 0.0) -> MockFcConfig:
    return MockFcConfig(
        arm_after_s=ARM_S,
        drogue_channel=8,
        telemetry=TelemetryConfig(rate_hz=rate_hz, alt_bias_m=bias),
    )


@pytest.fixture(scope="module")
def biased_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("scorecard")
    # the simulator's own drogue timer pushed out to 60 s: the FC deploys it (channel 8)
    path = rocket_copy(
        tmp,
        "model-subsonic.toml",
        append="[events.drogue]\nchannel = 8\nthreshold = 0.5\n",
        replace=(("delay = 3.0", "delay = 60.0"),),
    )
    summary, run = fly_session(
        path,
        tmp / "runs",
        fc_cfg(20.0, BIAS_M),
        clock="lockstep",
        launch_on="arm",
        duration_s=16.0,
    )
    assert summary["ended"] == "completed"
    return run


def test_bias_injected_in_the_fc_altitude_is_what_the_scorecard_reports(biased_run):
    r = score_run(biased_run).report
    alt = r["fc_altitude_error_m"]
    # on the pad the truth is 0 m; the FC's height is its baro filter less the ground level
    # it averaged over its first second, plus the bias. Baro noise 1.5 Pa is 0.125 m
    # (dp/dh = rho g = 12 Pa/m); averaged over 50 samples 0.02 m; drift 0.2 Pa/sqrt(s)
    # over 3 s is 0.03 m: 0.25 m holds the bias with a wide margin
    pad = alt["by_phase"]["pad"]
    assert pad["n"] > 20
    assert abs(pad["mean"] - BIAS_M) < 0.25, pad
    # under the chute (a few m/s): baro latency 10 ms x 5 m/s, drift over 16 s (0.06 m),
    # the complementary filter's accelerometer-bias offset b / k_v (<0.1 m): 0.5 m
    desc = alt["by_phase"]["descent"]
    assert desc["n"] > 20
    assert abs(desc["mean"] - BIAS_M) < 0.5, desc
    assert alt["max"] >= BIAS_M - 0.25  # (the rms is lower: the boost lag pulls the other way)
    # vertical speed carries no bias: on the pad it is noise only
    assert abs(r["fc_vertical_speed_error_mps"]["by_phase"]["pad"]["mean"]) < 0.2
    # the gyro-integrated attitude of a 13 s flight stays within a few degrees
    assert r["fc_attitude_error_deg"]["max"] < 3.0
    assert set(alt["by_phase"]) == set(PHASES)


def test_time_base_is_the_lockstep_sensor_clock(biased_run):
    r = score_run(biased_run)
    assert r.report["time_alignment"]["method"] == "lockstep_time_usec"
    assert r.report["time_alignment"]["uncertainty_s"] == pytest.approx(1e-3)
    # every estimate lands on a physics tick (1 kHz): FC time is the HIL_SENSOR time_usec
    t = r.track.altitude.t
    assert np.all(np.abs(t * 1000.0 - np.round(t * 1000.0)) < 1e-6)
    tb = next(e for e in events(biased_run) if e["event"] == "time_base")
    lpos = tlog_messages(biased_run / "telemetry.tlog", ["LOCAL_POSITION_NED"])
    assert lpos[0].time_boot_ms * 1000 - tb["time_base_us"] == pytest.approx(t[0] * 1e6)


def test_position_invalid_time_matches_the_gps_fix_outages_the_run_sent(biased_run):
    r = score_run(biased_run).report
    sensors = tlog_messages(biased_run / "telemetry.tlog", ["HIL_GPS"])
    tb = next(e for e in events(biased_run) if e["event"] == "time_base")["time_base_us"]
    launch = next(e for e in events(biased_run) if e["event"] == "launch")["t_s"]
    t = np.array([(m.time_usec - tb) * 1e-6 for m in sensors])
    lost = np.array([m.fix_type < 3 for m in sensors])
    dt = np.diff(np.append(t, t[-1]))
    outage = float(np.sum(dt[lost & (t >= launch)]))
    # the mock reports its flags once a second: its invalid time is the outage to within
    # one report period at each end of every outage
    spans = r["fc_estimator_invalid_intervals_s"]
    assert r["fc_estimator_invalid_s"] is not None
    assert abs(r["fc_estimator_invalid_s"] - outage) <= 2.0 * max(1, len(spans))


def test_fc_drogue_scored_against_the_truth_then(biased_run):
    r = score_run(biased_run).report
    drogue = [e for e in r["fc_events"] if e["what"] == "drogue"]
    assert len(drogue) == 1
    # the FC fires after its baro saw the drop past apogee: descending, in descent
    assert drogue[0]["true_phase"] == "descent" and drogue[0]["true_vertical_speed_mps"] < 0
    # its "apogee detected": the baro must drop 5 m (hysteresis) below the peak, about
    # sqrt(2 * 5 / g) = 1.0 s after the true apogee, plus noise and the 50 Hz baro rate
    assert 0.5 < r["fc_apogee_detect_delay_s"] < 2.0
    assert r["fc_apogee_detected_s"] == pytest.approx(
        r["true_apogee_s"] + r["fc_apogee_detect_delay_s"]
    )


def test_cli_json_and_plots(biased_run, tmp_path, capsys):
    assert main(["scorecard", str(biased_run), "--json", "--plot", str(tmp_path / "p")]) == 0
    r = json.loads(capsys.readouterr().out)
    for key in (
        "fc_altitude_error_m",
        "fc_vertical_speed_error_mps",
        "fc_attitude_error_deg",
        "fc_position_error_m",
        "fc_estimator_invalid_s",
        "fc_events",
        "fc_warnings",
    ):
        assert key in r
    assert {"max", "rms", "by_phase"} <= set(r["fc_altitude_error_m"])
    # PNGs of the figures' sizes at 110 dpi: the 9 x 10 in time series and the
    # 12 x 3.6 in error histograms (hil/scorecard/plots.py)
    sizes = []
    for p in r["plots"]:
        head = (tmp_path / "p").joinpath(p.rsplit("/", 1)[1]).read_bytes()[:24]
        assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
        sizes.append((int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")))
    assert sizes == [(990, 1100), (1320, 396)]
    assert main(["scorecard", str(biased_run)]) == 0
    text = capsys.readouterr().out
    assert "altitude (m)" in text and "lockstep_time_usec" in text
    # event times are flight time with the session time beside: launched on the FC's arm,
    # ARM_S s of sensor time in, so the two differ by the launch's session time
    assert r["t_launch_s"] == pytest.approx(ARM_S, abs=0.05)
    m = re.search(r"FC drogue at ([\d.]+) s flight time \(([\d.]+) s session time\)", text)
    assert m, text
    assert float(m[2]) - float(m[1]) == pytest.approx(r["t_launch_s"], abs=2e-3)


def test_run_without_telemetry_is_a_clear_error(biased_run, tmp_path, capsys):
    copy = tmp_path / "run"
    shutil.copytree(biased_run, copy)
    (copy / "telemetry.tlog").unlink()
    assert main(["scorecard", str(copy)]) == 2
    err = capsys.readouterr().err
    assert "no telemetry.tlog" in err and "--telemetry-hz" in err and "--fc-telemetry" in err


def test_tlog_without_fc_estimate_is_a_clear_error(tmp_path, capsys):
    path = rocket_copy(tmp_path, "model-subsonic.toml")
    _summary, run = fly_session(
        path,
        tmp_path / "runs",
        MockFcConfig(arm_after_s=0.2),
        clock="lockstep",
        launch_on="arm",
        duration_s=1.0,
    )
    assert main(["scorecard", str(run)]) == 2
    err = capsys.readouterr().err
    assert "no flight-computer telemetry" in err and "Traceback" not in err


def test_not_a_run_folder(tmp_path, capsys):
    assert main(["scorecard", str(tmp_path)]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_quaternion_angle_and_stats_by_hand():
    # a rotation of 10 degrees about x: q = (cos 5deg, sin 5deg, 0, 0) against identity
    h = math.radians(5.0)
    a = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    b = np.array([[math.cos(h), math.sin(h), 0.0, 0.0], [-math.cos(h), -math.sin(h), 0, 0]])
    assert quat_angle_deg(a, b) == pytest.approx([10.0, 10.0])  # q and -q: one rotation
    s = error_stats(np.array([3.0, -4.0]), np.array([0.0, 1.0]), np.array([0, 1]))
    # rms = sqrt((9 + 16) / 2), max |e| = 4 at t = 1, mean -0.5
    assert s["rms"] == pytest.approx(math.sqrt(12.5)) and s["max"] == 4.0
    assert s["t_max_s"] == 1.0 and s["mean"] == -0.5
    assert s["by_phase"]["pad"]["rms"] == 3.0 and s["by_phase"]["coast"]["n"] == 0


def _ulog_from_truth(
    run, path, alt_offset_m, roll_err_deg, invalid, dropout, extra=None, fc_us=None
):
    """A ULog of the run's truth with known errors: altitude + ``alt_offset_m``, attitude
    turned ``roll_err_deg`` about the body x axis, xy_valid false in ``invalid`` (s), no
    sample at all in ``dropout`` (s); 50 Hz on the physics ticks, PX4's clock = time_usec
    (or ``fc_us(row)`` of the state log's row). ``extra(writer, fc_us_of_t)`` adds topics."""
    from tests.ulog_writer import UlogWriter

    s = state(run)
    tb = next(e for e in events(run) if e["event"] == "time_base")["time_base_us"]
    w = UlogWriter()
    if extra is not None:
        extra(w, lambda t: tb + int(round(t * 1e6)))
    lpos = w.topic(
        "vehicle_local_position",
        [("float", n) for n in ("x", "y", "z", "vz")] + [("bool", "xy_valid"), ("bool", "z_valid")],
    )
    att = w.topic("vehicle_attitude", [("float[4]", "q")])
    h = math.radians(roll_err_deg) / 2.0
    c, sn = math.cos(h), math.sin(h)
    kept = 0
    for i in range(0, len(s["t_s"]), 20):
        t = s["t_s"][i]
        if dropout[0] <= t < dropout[1]:
            continue
        kept += 1
        w0, x0, y0, z0 = (s[k][i] for k in ("q0", "q1", "q2", "q3"))
        # q (x) (cos h, sin h, 0, 0): a roll error in body axes
        q = (w0 * c - x0 * sn, x0 * c + w0 * sn, y0 * c + z0 * sn, z0 * c - y0 * sn)
        # the true vertical speed: -(R row 3 . body velocity)
        vd = (
            2 * (x0 * z0 - w0 * y0) * s["u"][i]
            + 2 * (y0 * z0 + w0 * x0) * s["v"][i]
            + (1 - 2 * (x0 * x0 + y0 * y0)) * s["w"][i]
        )
        us = tb + int(round(t * 1e6)) if fc_us is None else fc_us(i)
        alt = -(s["d"][i] - s["d"][0])
        valid = not (invalid[0] <= t < invalid[1])
        w.add(
            lpos,
            us,
            s["n"][i] - s["n"][0],
            s["e"][i] - s["e"][0],
            -(alt + alt_offset_m),
            vd,
            valid,
            True,
        )
        w.add(att, us, list(q))
    w.write(path)
    return kept


def test_ulog_with_known_offset_roll_error_invalid_window_and_dropout(biased_run, tmp_path):
    ulg = tmp_path / "flight.ulg"
    kept = _ulog_from_truth(biased_run, ulg, 3.0, 2.0, (5.0, 6.5), (8.0, 9.0))
    r = score_run(biased_run, ulg).report
    assert r["time_alignment"]["method"] == "lockstep_ulog_timestamp"
    alt = r["fc_altitude_error_m"]
    # by construction: +3 m everywhere (float32 of a few hundred metres: 3e-5 m)
    assert alt["n"] == kept and abs(alt["mean"] - 3.0) < 1e-3 and abs(alt["max"] - 3.0) < 1e-3
    for p in ("pad", "boost", "coast", "descent"):
        assert abs(alt["by_phase"][p]["rms"] - 3.0) < 1e-3, p
    assert r["fc_vertical_speed_error_mps"]["max"] < 1e-3
    assert r["fc_position_error_m"]["max"] < 1e-3
    # a 2 deg roll about the nose: the quaternion angle is 2 deg, the nose does not move
    assert abs(r["fc_attitude_error_deg"]["mean"] - 2.0) < 0.01
    assert r["fc_nose_direction_error_deg"]["max"] < 0.01
    # xy_valid false from 5.0 s to the first valid sample at 6.5 s
    assert r["fc_estimator_invalid_s"] == pytest.approx(1.5, abs=1e-6)
    # 1 s of dropout at 50 Hz: 50 samples fewer than the 50 Hz grid
    assert kept == len(range(0, len(state(biased_run)["t_s"]), 20)) - 50


CLIP = (4.0, 4.5)  # s of session time the IMU clips
T_PARACHUTE = 9.5  # the DO_PARACHUTE release in vehicle_command
T_OUT = 9.75  # actuator_outputs[8] (the drogue channel, threshold 0.5) to 2000 us
T_FAILSAFE = 11.0
T_ARMED = 3.0
WARN = "Baro sensor timeout"


def _events_and_sensors(w, us_of):
    """sensor_combined at 100 Hz clipping in CLIP; vehicle_status arming at T_ARMED, into
    AUTO_LOITER at T_FAILSAFE with failsafe set; a parachute command; a PWM output step;
    a logged warning and a logged info line (not a warning)."""
    sc = w.topic(
        "sensor_combined", [("uint8_t", "accelerometer_clipping"), ("uint8_t", "gyro_clipping")]
    )
    for k in range(0, 1600):
        t = k * 0.01
        w.add(sc, us_of(t), 1 if CLIP[0] - 1e-9 <= t < CLIP[1] - 1e-9 else 0, 0)
    vs = w.topic(
        "vehicle_status",
        [("uint8_t", "arming_state"), ("uint8_t", "nav_state"), ("bool", "failsafe")],
    )
    for t, arming, nav, fs in (
        (0.5, 1, 4, False),
        (T_ARMED, 2, 3, False),
        (T_FAILSAFE, 2, 4, True),
    ):
        w.add(vs, us_of(t), arming, nav, fs)
    vc = w.topic(
        "vehicle_command", [("float", "param1"), ("float", "param2"), ("uint32_t", "command")]
    )
    w.add(vc, us_of(T_PARACHUTE), 2.0, 0.0, 208)
    w.add(vc, us_of(T_PARACHUTE + 0.1), 1.0, 0.0, 400)  # arm/disarm: not a deployment
    ao = w.topic("actuator_outputs", [("uint32_t", "noutputs"), ("float[16]", "output")])
    for t in (1.0, 5.0, T_OUT, 12.0):
        out = [1500.0] * 16
        out[8] = 2000.0 if t >= T_OUT else 1000.0
        w.add(ao, us_of(t), 16, out)
    w.log(4, us_of(8.0), WARN)
    w.log(6, us_of(8.5), "Takeoff detected")


def test_ulog_events_clipping_and_warnings_come_back_exactly(biased_run, tmp_path):
    ulg = tmp_path / "events.ulg"
    _ulog_from_truth(biased_run, ulg, 0.0, 0.0, (0, 0), (0, 0), extra=_events_and_sensors)
    r = score_run(biased_run, ulg).report
    # clipping: 50 samples of 10 ms, each counted until the next
    assert r["fc_clipping_s"] == pytest.approx(CLIP[1] - CLIP[0], abs=1e-6)
    assert sum(r["fc_clipping_by_phase_s"].values()) == pytest.approx(0.5, abs=1e-6)
    ev = {(e["what"], e["source"]): e for e in r["fc_events"]}
    s = state(biased_run)
    alt = -(s["d"] - s["d"][0])

    def true_alt(t):  # the state log's altitude, interpolated between its 1 kHz rows
        return float(np.interp(t, s["t_s"], alt))

    para = ev[("MAV_CMD_DO_PARACHUTE (2, 0)", "ulog vehicle_command")]
    assert para["t_s"] == pytest.approx(T_PARACHUTE, abs=1e-6)
    assert para["true_altitude_m"] == pytest.approx(true_alt(T_PARACHUTE), abs=1e-6)
    drogue = ev[("drogue", "ulog actuator_outputs output[8]")]
    assert drogue["t_s"] == pytest.approx(T_OUT, abs=1e-6)
    assert drogue["true_altitude_m"] == pytest.approx(true_alt(T_OUT), abs=1e-6)
    assert ev[("armed", "ulog vehicle_status.arming_state")]["t_s"] == pytest.approx(T_ARMED)
    assert ev[("nav_state AUTO_MISSION", "ulog vehicle_status.nav_state")]["true_phase"] == "pad"
    fs = ev[("failsafe on", "ulog vehicle_status.failsafe")]
    assert fs["t_s"] == pytest.approx(T_FAILSAFE, abs=1e-6)
    # the command 400 is not a deployment; the run's own drogue (seen on its link) is there too
    assert not any("400" in e["what"] for e in r["fc_events"])
    assert any(e["what"] == "drogue" and e["source"] == "run" for e in r["fc_events"])
    ulog_warn = [w for w in r["fc_warnings"] if w["source"] != "STATUSTEXT"]
    assert [(w["text"], w["severity"]) for w in ulog_warn] == [
        (WARN, 4),
        ("failsafe (vehicle_status; nav_state AUTO_LOITER)", 4),
    ]
    assert ulog_warn[0]["t_s"] == pytest.approx(8.0, abs=1e-6)


def test_ulog_without_sensor_combined_has_no_clipping_figure(biased_run, tmp_path):
    ulg = tmp_path / "plain.ulg"
    _ulog_from_truth(biased_run, ulg, 0.0, 0.0, (0, 0), (0, 0))
    r = score_run(biased_run, ulg).report
    assert r["fc_clipping_s"] is None
    # the telemetry has no clipping either
    assert score_run(biased_run).report["fc_clipping_s"] is None


def test_ulog_errors_are_clear(biased_run, tmp_path, capsys):
    assert main(["scorecard", str(biased_run), "--ulog", str(tmp_path / "none.ulg")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.ulg"
    bad.write_bytes(b"not a ulog at all")
    assert main(["scorecard", str(biased_run), "--ulog", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "not a readable ULog" in err and "Traceback" not in err


@pytest.mark.wallclock  # the pairing's lag is this machine's loopback latency (it was
# -0.8 ms once under load): test_ulog_of_a_real_time_run_paired_on_a_known_fc_clock and
# test_clock_pairing_* hold the pairing exactly on known clocks in the default suite
@pytest.mark.parametrize("fc_lockstep", [True, False])
def test_realtime_run_aligned_by_the_fc_clock_paired_with_ours(tmp_path, fc_lockstep):
    # no lockstep on our side: the FC's own stamps (the sensor time it answers with, or
    # with fc_lockstep False its own clock since boot) are put on our clock through its
    # HIL_ACTUATOR_CONTROLS in the tlog, then on the session clock by the state log's
    # mono_s. On the pad the truth does not change, so the bias comes back whatever the
    # alignment; the alignment itself: every message lands at or before its arrival
    path = rocket_copy(tmp_path, "model-subsonic.toml")
    cfg = fc_cfg(20.0, BIAS_M)
    cfg.lockstep = fc_lockstep
    _s, run = fly_session(
        path,
        tmp_path / "runs",
        cfg,
        clock="realtime",
        launch_on="arm",
        duration_s=ARM_S + 0.5,
        rt_priority=False,
    )
    r = score_run(run).report
    a = r["time_alignment"]
    assert a["method"] == "tlog_fc_time_paired", a
    # paired by every answer the tlog holds (counted here from the tlog itself); each
    # message put on our clock lands at or before its arrival (how long before is the
    # machine's latency: test_clock_pairing_* check the pairing on known clocks)
    answers = tlog_messages(run / "telemetry.tlog", ["HIL_ACTUATOR_CONTROLS"])
    assert a["pairing_answers"] == len(answers)
    assert a["median_arrival_lag_s"] >= 0.0
    # how many estimates came on the pad is this machine's (the FC without lockstep sends
    # by its wall clock); each one carries the bias to within the filtered baro noise
    # (a few cm), so any of them does: the mean and the largest error
    pad = r["fc_altitude_error_m"]["by_phase"]["pad"]
    assert pad["n"] >= 1 and abs(pad["mean"] - BIAS_M) < 0.25, pad
    assert abs(pad["max"] - BIAS_M) < 0.25, pad


def test_clock_pairing_finds_a_known_offset_and_drift_from_the_least_delayed_answers():
    from hil.scorecard.clock_pairing import BIN_S, pair_from_answers

    # an FC clock 20 ppm fast against ours, booted at 1234.5 s of our clock: every
    # answer arrives 0.3 ms plus a delay >= 0 after it was stamped, and in every BIN_S of
    # FC time one answer has no extra delay. The lower envelope is then exactly
    # rx = 1234.5003 + (1 + 20e-6) fc: the pairing finds that line, with no scatter
    rng = np.random.default_rng(4)
    fc_s = np.arange(0.0, 8.0, 0.005)  # 200 answers a second for 8 s of FC time
    extra = rng.exponential(2e-3, fc_s.size)
    extra[:: int(BIN_S / 0.005)] = 0.0  # the first answer of each bin
    rx = 1234.5 + (1.0 + 20e-6) * fc_s + 0.3e-3 + extra
    pair = pair_from_answers(rx, np.round(fc_s * 1e6), 0.4e-3, "smallest")
    assert pair.answers == fc_s.size
    assert pair.offset_s == pytest.approx(1234.5003, abs=1e-9)
    assert pair.drift == pytest.approx(20e-6, abs=1e-9)
    assert pair.scatter_s < 1e-9
    assert pair.uncertainty_s == pytest.approx(0.4e-3, abs=1e-9)  # the bound given
    # the map back: an FC time of 5 s is our 1234.5003 + 5.0001 s
    assert pair.mono_of(np.array([5e6]))[0] == pytest.approx(1239.5004, abs=1e-9)


def test_clock_pairing_with_few_bins_is_the_smallest_gap_and_too_few_answers_refused():
    from hil.scorecard.clock_pairing import MIN_ANSWERS, pair_from_answers

    # 1 s of FC time is two bins, fewer than MIN_BINS: no drift fitted, the offset is the
    # smallest receive - FC time; with no round trip known the bound is the median excess
    fc_s = np.arange(0.0, 1.0, 0.1)
    rx = 50.0 + fc_s + np.array([3, 1, 4, 1, 5, 9, 2, 6, 5, 3]) * 1e-3
    pair = pair_from_answers(rx, fc_s * 1e6, float("nan"), "(unknown)")
    assert pair.drift == 0.0 and pair.offset_s == pytest.approx(50.001, abs=1e-12)
    assert pair.latency_bound_s == pytest.approx(np.median(rx - fc_s - 50.001), abs=1e-12)
    with pytest.raises(UserError, match="too few to pair") as exc:
        pair_from_answers(rx[: MIN_ANSWERS - 1], fc_s[: MIN_ANSWERS - 1] * 1e6, 1e-3, "x")
    assert "\n" not in str(exc.value)


def test_telemetry_on_another_clock_falls_back_to_the_receive_time(biased_run, tmp_path):
    # the FC's answers on one clock, its telemetry on another (shifted 10 s): the pairing
    # does not hold for the telemetry (it would arrive before it was sent), so each
    # message's tlog receive stamp is used, and said
    from links.mavlink.wire import mavlink, mavutil

    copy = tmp_path / "run"
    shutil.copytree(biased_run, copy)
    summary = json.loads((copy / "summary.json").read_text())
    summary["clock"] = "realtime"
    (copy / "summary.json").write_text(json.dumps(summary))
    src = mavutil.mavlink_connection(str(biased_run / "telemetry.tlog"))
    codec = mavlink.MAVLink(None)
    out = bytearray()
    try:
        while (m := src.recv_msg()) is not None:
            if m.get_type() == "LOCAL_POSITION_NED":
                m.time_boot_ms += 10_000
                codec.srcSystem, codec.srcComponent = m.get_srcSystem(), m.get_srcComponent()
                buf = m.pack(codec, force_mavlink1=False)
            else:
                buf = m.get_msgbuf()
            out += int(m._timestamp * 1e6).to_bytes(8, "big") + bytes(buf)
    finally:
        src.close()
    (copy / "telemetry.tlog").write_bytes(bytes(out))
    r = score_run(copy).report
    assert r["time_alignment"]["method"] == "tlog_receive_time"
    assert r["fc_altitude_error_m"]["by_phase"]["pad"]["n"] > 20


MISSION = """
[mission]
rocket = "{rocket}"
launch_on = "arm"
clock = "lockstep"
duration = 9.0

[fc]
arm_after = 3.0
telemetry_hz = {hz}

[[expect]]
name = "the FC knew its altitude"
key = "fc_altitude_error_m.max"
max = 25.0

[[expect]]
name = "and its attitude on the pad"
key = "fc_attitude_error_deg.by_phase.pad.max"
max = 2.0
"""


@pytest.mark.parametrize("hz", [20.0, 0.0])
def test_mission_expects_on_scorecard_keys(tmp_path, capsys, hz):
    path = tmp_path / "m.toml"
    path.write_text(MISSION.format(rocket=CONFIGS / "model-subsonic.toml", hz=hz))
    rc = main(["mission", str(path), "--out", str(tmp_path / "runs"), "--json"])
    out = json.loads(capsys.readouterr().out)
    summary = out["summary"]
    if hz:
        # the loopback FC's altitude error in boost is a few metres (baro lag): far under 25
        assert rc == 0 and out["passed"], out["expectations"]
        assert out["expectations"][0]["value"] == summary["fc_altitude_error_m"]["max"]
    else:
        # no telemetry: the expectations fail (a CI run catches a lost estimate), and why
        assert rc == 1 and [e["passed"] for e in out["expectations"]] == [False, False]
        assert "no flight-computer telemetry" in summary["scorecard_error"]


FC_DRIFT = 50e-6  # the FC's crystal 50 ppm fast against ours


def _restamp_answers(src_run: Path, copy: Path, rng) -> float:
    """``copy``: ``src_run`` as a real-time run whose FC answers arrived on a known clock.
    Its summary says realtime; every FC HIL_ACTUATOR_CONTROLS in its tlog is restamped as
    received at ``boot + (1 + FC_DRIFT) * fc + delay`` (fc its time_usec in s), the delay
    random (>= 0) but none for the first answer of each BIN_S of FC time, as the least
    delayed answers of a link are. Returns ``boot``: our clock when the FC clock read 0."""
    from hil.scorecard.clock_pairing import BIN_S
    from links.mavlink.wire import mavutil

    shutil.copytree(src_run, copy)
    summary = json.loads((copy / "summary.json").read_text())
    summary["clock"] = "realtime"
    (copy / "summary.json").write_text(json.dumps(summary))
    answers = tlog_messages(src_run / "telemetry.tlog", ["HIL_ACTUATOR_CONTROLS"])
    fc0 = answers[0].time_usec
    # the first answer arrives at the state log's first mono_s
    boot = state(src_run)["mono_s"][0] - (1.0 + FC_DRIFT) * fc0 * 1e-6
    src = mavutil.mavlink_connection(str(src_run / "telemetry.tlog"))
    out = bytearray()
    try:
        while (m := src.recv_msg()) is not None:
            stamp = m._timestamp
            if m.get_type() == "HIL_ACTUATOR_CONTROLS":
                first = (m.time_usec - fc0) % int(BIN_S * 1e6) == 0
                delay = 0.0 if first else rng.exponential(2e-3)
                stamp = boot + (1.0 + FC_DRIFT) * m.time_usec * 1e-6 + delay
            out += int(round(stamp * 1e6)).to_bytes(8, "big") + bytes(m.get_msgbuf())
    finally:
        src.close()
    (copy / "telemetry.tlog").write_bytes(bytes(out))
    return boot


def test_ulog_of_a_real_time_run_paired_on_a_known_fc_clock(biased_run, tmp_path):
    # the ULog path of a real-time run, on clocks known exactly: the FC's answers arrive
    # on the line boot + (1 + 50 ppm) * fc with a delay >= 0 that is 0 at the first of each
    # bin (see _restamp_answers), and its ULog is stamped on that FC clock at each state
    # row's mono_s. The pairing's lower envelope is then that line: it must find the FC's
    # boot and its drift (to the tlog's 1 µs stamps), and put each ULog sample back on its
    # own row: the 3 m offset in every phase of the flight. A drift left out would put
    # the samples up to 0.8 ms of our clock off (16 s x 50 ppm), 2.6 ms of session time
    # in this lockstep run's folder (16 s flown in 4.8 s of its clock): 0.26 m at 100 m/s
    run = tmp_path / "run"
    boot = _restamp_answers(biased_run, run, np.random.default_rng(5))
    mono = state(run)["mono_s"]
    ulg = tmp_path / "board.ulg"
    fc_us = lambda i: int(round((mono[i] - boot) / (1.0 + FC_DRIFT) * 1e6))  # noqa: E731
    # (the first row left out: at the state log's first mono_s, a µs of rounding would
    # put it before the run, where nothing is scored)
    kept = _ulog_from_truth(run, ulg, 3.0, 0.0, (0, 0), (0.0, 0.005), fc_us=fc_us)
    r = score_run(run, ulg).report
    a = r["time_alignment"]
    assert a["method"] == "ulog_paired_by_hil_actuator_controls"
    answers = tlog_messages(run / "telemetry.tlog", ["HIL_ACTUATOR_CONTROLS"])
    assert a["pairing_answers"] == len(answers)
    assert a["fc_clock_offset_s"] == pytest.approx(boot, abs=2e-6)
    assert a["fc_clock_drift_ppm"] == pytest.approx(FC_DRIFT * 1e6, abs=0.05)  # 1 µs / 16 s
    alt = r["fc_altitude_error_m"]
    # a µs of our clock is at most 22 µs of session time here (a tick in 46 µs of it):
    # at most 3 mm in boost
    assert alt["n"] == kept and abs(alt["mean"] - 3.0) < 5e-3 and abs(alt["max"] - 3.0) < 5e-3
    for p in ("pad", "boost", "coast", "descent"):
        assert abs(alt["by_phase"][p]["rms"] - 3.0) < 5e-3, p


@pytest.mark.wallclock
def test_realtime_ulog_paired_through_the_fc_clock_in_the_tlog(tmp_path):
    # no lockstep: the loopback FC streams HIL_ACTUATOR_CONTROLS stamped with its own
    # clock, µs since it booted, as a board's hrt_absolute_time. The ULog below is stamped
    # on that clock: the known offset between its clock and ours is its boot time. How
    # close the pairing comes is this machine's loopback latency: outside the default
    # suite (-m wallclock); the pairing on a known clock is the test above
    path = rocket_copy(tmp_path, "model-subsonic.toml")
    peers = []
    _s, run = fly_session(
        path,
        tmp_path / "runs",
        MockFcConfig(lockstep=False, rate_hz=200.0, arm_after_s=1.0),
        peer_hook=lambda peer, _session: peers.append(peer),
        clock="realtime",
        launch_on="arm",
        duration_s=4.0,
        rt_priority=False,
    )
    boot = peers[0].fc.boot_s
    mono = state(run)["mono_s"]
    ulg = tmp_path / "board.ulg"
    _ulog_from_truth(
        run,
        ulg,
        3.0,
        0.0,
        (0, 0),
        (0, 0),
        fc_us=lambda i: int(round((mono[i] - boot) * 1e6)),
    )
    r = score_run(run, ulg).report
    a = r["time_alignment"]
    assert a["method"] == "ulog_paired_by_hil_actuator_controls"
    # the offset found is the boot time, late by the link's smallest one-way latency
    # (loopback: well under a millisecond at the least-delayed of hundreds of answers)
    assert abs(a["fc_clock_offset_s"] - boot) < 5e-3, a
    assert abs(a["fc_clock_drift_ppm"]) < 1000.0
    answers = tlog_messages(run / "telemetry.tlog", ["HIL_ACTUATOR_CONTROLS"])
    assert a["pairing_answers"] == len(answers) and math.isfinite(a["uncertainty_s"])
    alt = r["fc_altitude_error_m"]
    # on the pad the truth stands still: the 3 m offset exactly (float32)
    assert abs(alt["by_phase"]["pad"]["mean"] - 3.0) < 1e-3
    # in flight a pairing late by delta costs delta x the climb rate (< 5 ms x 100 m/s)
    assert abs(alt["mean"] - 3.0) < 0.5 and alt["by_phase"]["boost"]["n"] > 10


def test_realtime_ulog_without_fc_answers_is_a_clear_error(biased_run, tmp_path, capsys):
    # a ULog of a real-time run whose tlog has no FC clock to pair it with
    copy = tmp_path / "run"
    shutil.copytree(biased_run, copy)
    (copy / "telemetry.tlog").write_bytes(b"")
    summary = json.loads((copy / "summary.json").read_text())
    summary["clock"] = "realtime"
    (copy / "summary.json").write_text(json.dumps(summary))
    ulg = tmp_path / "f.ulg"
    _ulog_from_truth(biased_run, ulg, 0.0, 0.0, (0, 0), (0, 0))
    assert main(["scorecard", str(copy), "--ulog", str(ulg)]) == 2
    err = capsys.readouterr().err
    assert "too few to pair" in err and "Traceback" not in err


def test_the_error_panel_is_scaled_to_the_flight_not_the_landing_impact():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hil.scorecard.plots import _fit_in_flight
    from hil.scorecard.truth import LANDED, Truth

    # 10 s of flight, landed from 8 s: the estimate is within 1 m in flight and 132 m off
    # at the impact (a lagging estimator against a truth that stopped)
    t = np.linspace(0.0, 10.0, 101)
    zeros = np.zeros_like(t)
    phase = np.where(t < 8.0, 3, LANDED)
    truth = Truth(t, zeros, zeros, zeros, zeros, np.tile([1.0, 0, 0, 0], (101, 1)), phase,
                  0.0, 1.0, 4.0)  # fmt: skip
    err = np.where(t < 8.0, np.sin(t), 0.0)
    err[t >= 8.5] = 132.0
    fig, ax = plt.subplots()
    ax.plot(t, err)
    _fit_in_flight(ax, [(t, err)], truth)
    lo, hi = ax.get_ylim()
    plt.close(fig)
    # sin spans -1..1 in flight: the scale is that with 10 % either side, not 132 m
    assert -1.3 < lo < -1.0 and 1.0 < hi < 1.3


def test_the_estimate_picked_from_the_tlog_scores_as_the_whole_tlog_does(biased_run, monkeypatch):
    # in lockstep only the estimate's records (and the first HIL_SENSOR of each sender)
    # are decoded; the same scorecard as decoding every record, and the pick is a
    # small part of the tlog (the exchange is most of it)
    from pymavlink import mavutil

    import hil.scorecard.tlog_filter as tlog_filter

    picked = score_run(biased_run).report
    ids = {getattr(mavutil.mavlink, f"MAVLINK_MSG_ID_{k}") for k in TELEMETRY_TYPES}
    kept = tlog_filter.pick(
        biased_run / "telemetry.tlog", ids, {mavutil.mavlink.MAVLINK_MSG_ID_HIL_SENSOR}
    )
    assert kept is not None and 0 < len(kept) < (biased_run / "telemetry.tlog").stat().st_size / 2
    monkeypatch.setattr(tlog_filter, "pick", lambda *a, **k: None)
    whole = score_run(biased_run).report
    assert json.dumps(picked, sort_keys=True, default=str) == json.dumps(
        whole, sort_keys=True, default=str
    )


def test_a_tlog_with_junk_is_not_picked(tmp_path):
    from hil.scorecard.tlog_filter import pick

    path = tmp_path / "t.tlog"
    path.write_bytes(b"\x00" * 8 + b"not a frame at all")
    assert pick(path, {31}, {107}) is None

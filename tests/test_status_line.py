"""The live status line: labelled fields (real-time factor, each fin set by name, the
CAN servos' health) on one line of at most 120 columns, however much there is to show."""

from __future__ import annotations

import argparse
import io
import math

import pytest

from hil.config import load_rocket
from hil.session.can_servos import open_can_servos
from hil.session.session import Session, SessionOptions, open_run_log
from hil.session.status_line import WIDTH, StatusFields, fc_altitude_error, format_status
from links.mavlink.fc_estimate import AltitudeEstimate
from links.mavlink.link import MavlinkLink
from links.mocks.fc_mixer import FinChannel
from links.mocks.fc_telemetry import TelemetryConfig
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import CONFIGS, MockPeer


def _fields(**kw) -> StatusFields:
    base = dict(
        t=123.45, real_time_factor=4.21, phase="free", altitude_m=2345.6, airspeed_mps=234.5,
        mach=0.69, alpha_deg=1.2, fins=[("canards", (3.0, 0.1, 0.1, 0.1), (False,) * 4)],
        fc_rate=250.0, can=True, can_age_s=0.012,
    )  # fmt: skip
    base.update(kw)
    return StatusFields(**base)


def test_the_common_line_is_labelled_in_full():
    line = format_status(_fields())
    assert len(line) <= WIDTH
    assert "x4.21 real time" in line
    assert "canards +3.0 +0.1 +0.1 +0.1" in line
    assert "aoa +1.2" in line and "FC 250/s" in line and line.endswith("CAN ok")


def test_a_faulted_servo_is_marked_on_its_fin_and_named_by_kind():
    fins = [("canards", (3.0, -1.0, -1.0, -1.0), (True, False, False, False))]
    line = format_status(_fields(fins=fins, can_faults=["stuck"]))
    assert len(line) <= WIDTH
    assert "canards +3! -1 -1 -1" in line  # whole degrees: room made for the fault
    assert line.endswith("CAN fault (!): stuck")


def test_worst_case_fits_120_columns():
    # two movable sets of four, every servo faulted three ways, every number at its widest
    fins = [("canards", (-12.3,) * 4, (True,) * 4), ("tailfins", (-12.3,) * 4, (True,) * 4)]
    for t in (0.0, 9999.99):
        for alpha in (None, -179.9):
            f = _fields(
                t=t, real_time_factor=123.45, phase="descent", altitude_m=-99999.0,
                airspeed_mps=9999.0, mach=12.34, alpha_deg=alpha, fins=fins,
                fc_rate=123456.0, overruns=123456, fc_alt_error_m=-99999.9,
                can_faults=["feedback-missing", "node-offline", "tracking"],
            )  # fmt: skip
            line = format_status(f)
            assert len(line) <= WIDTH, (len(line), line)
            assert "CAN fault (!)" in line and "overruns 123456" in line


def test_a_run_with_can_servos_prints_lines_within_120_columns(tmp_path):
    # the canard rocket on loopback DroneCAN servos, lockstep against the mock FC
    rocket = load_rocket(CONFIGS / "canard-controlled.toml")
    out = io.StringIO()
    opts = SessionOptions(
        clock="lockstep", duration_s=1.0, log_dir=str(tmp_path / "runs"), status=True
    )
    log = open_run_log(rocket, opts)
    args = argparse.Namespace(can="virtual:status_line", can_mode="sim-drives", mock_servos=True)
    servos = open_can_servos(rocket, args, log, opts.seed)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    fc = MockFcConfig(
        fins=[FinChannel(k, math.radians(90.0 * k)) for k in range(4)],
        placement="canard",
        arm_after_s=0.0,
    )
    peer = MockPeer(link.conn.local_port, fc)
    try:
        assert link.wait_for_peer(5.0)
        Session(rocket, link, opts, servos=servos, out=out, log=log).run()
    finally:
        peer.close()
    lines = [ln for ln in out.getvalue().splitlines() if ln.startswith("t ")]
    assert lines  # the first status line goes out at the first tick
    for ln in lines:
        assert len(ln) <= WIDTH, ln
        assert "real time" in ln or " rt " in ln
        assert "canards " in ln and "CAN " in ln
        assert "tail " not in ln  # movable, but neither the FC nor a servo drives it


def test_fc_altitude_error_is_shown_when_its_telemetry_comes_in():
    assert "alt err" not in format_status(_fields())
    assert "FC 250/s alt err +7.2m" in format_status(_fields(fc_alt_error_m=7.24, fins=[]))
    # with four canards the line sheds the decimals (fins, then this) to stay in 120
    line = format_status(_fields(fc_alt_error_m=-7.24))
    assert "FC 250/s alt err -7m" in line and len(line) <= WIDTH


def test_fc_altitude_error_against_the_truth_at_the_estimate_time_by_hand():
    # lockstep: the estimate is stamped 20 ms before now (time_boot_ms 1_000_480 against a
    # time base of 1_000_000_000 us: session t 0.480 s; now 0.500 s). Climbing at 100 m/s,
    # the truth then was 250 - 100 x 0.020 = 248 m; the FC said 251 m: +3 m
    est = AltitudeEstimate(251.0, 1_000_480 * 1000, 0.0, "LOCAL_POSITION_NED", True)
    kw = dict(lockstep=True, time_base_us=1_000_000_000, t_now=0.5, age_s=9.0)
    got = fc_altitude_error(est, **kw, alt_now=250.0, vz_up_now=100.0)
    assert got == pytest.approx(3.0)
    # real time: the lag is the estimate's age on our clock (0.05 s): 251 - (250 - 5) = 6
    kw = dict(lockstep=False, time_base_us=0, t_now=0.5, age_s=0.05)
    assert fc_altitude_error(est, **kw, alt_now=250.0, vz_up_now=100.0) == pytest.approx(6.0)
    # a stale estimate (older than a second) is not compared with the truth now
    kw["age_s"] = 1.5
    assert fc_altitude_error(est, **kw, alt_now=250.0, vz_up_now=100.0) is None
    assert fc_altitude_error(None, **kw, alt_now=250.0, vz_up_now=100.0) is None


def test_a_run_shows_the_fc_altitude_bias_it_injected(tmp_path):
    # the loopback FC reports its height 7 m high; on the pad the truth is constant, so the
    # status line (once a second, real time) shows +7 m to within its baro noise (0.125 m
    # per sample, filtered)
    rocket = load_rocket(CONFIGS / "model-subsonic.toml")
    out = io.StringIO()
    opts = SessionOptions(
        clock="realtime",
        duration_s=3.5,
        launch_on="arm",
        log_dir=str(tmp_path / "runs"),
        status=True,
        rt_priority=False,
    )
    log = open_run_log(rocket, opts)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    cfg = MockFcConfig(arm_after_s=60.0, telemetry=TelemetryConfig(rate_hz=20.0, alt_bias_m=7.0))
    peer = MockPeer(link.conn.local_port, cfg)
    try:
        assert link.wait_for_peer(5.0)
        Session(rocket, link, opts, out=out, log=log).run()
    finally:
        peer.close()
    lines = [ln for ln in out.getvalue().splitlines() if ln.startswith("t ")]
    shown = [float(ln.split("alt err ")[1].split("m")[0]) for ln in lines if "alt err" in ln]
    assert shown, lines
    for v in shown:
        assert abs(v - 7.0) < 0.5, lines

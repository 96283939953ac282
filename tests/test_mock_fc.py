"""The loopback flight controller: lockstep over TCP, apogee, mixer signs, estimator."""

import math
import threading
import time

from dynamics.samples import BaroSample, ImuSample
from links.mavlink.link import MavlinkLink
from links.mocks.fc_estimator import AttitudeEstimator
from links.mocks.fc_mixer import FinChannel, FinMixer, cruciform, rate_damping
from links.mocks.mock_fc import MockFcConfig, MockFlightController

G0 = 9.80665
REST = ImuSample(0.0, G0, 0.0, 0.0, 0.0, 0.0, 0.0)  # vertical on the pad: +g on body x


class Peer:
    """A mock FC serving in a thread against our link."""

    def __init__(self, port, cfg):
        self.fc = MockFlightController(f"tcp:127.0.0.1:{port}", cfg, connect_timeout_s=3)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.fc.run, args=(self.stop, 30.0), daemon=True)
        self.thread.start()

    def close(self):
        self.stop.set()
        self.thread.join(5)
        self.fc.close()


def _step(link, t_usec, imu=REST, baro=None, timeout=2.0):
    mask = 0x3F | (0x1A00 if baro is not None else 0)
    link.send_sensors(t_usec, imu, baro, None, None, mask)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for a in link.poll(0.05):
            if a.time_usec == t_usec:
                return a
    raise AssertionError(f"no answer to time_usec {t_usec}")


def test_lockstep_handshake_time_usec_echoed_and_increasing():
    link = MavlinkLink("tcpin:127.0.0.1:0")
    peer = Peer(link.conn.local_port, MockFcConfig(arm_after_s=0.0))
    try:
        assert link.wait_for_peer(3.0)
        got = [_step(link, 4000 * (i + 1)) for i in range(300)]
        times = [a.time_usec for a in got]
        assert times == [4000 * (i + 1) for i in range(300)]
        assert all(b > a for a, b in zip(times, times[1:], strict=False))
        assert all(a.lockstep for a in got) and got[-1].armed
        assert peer.fc.sensors_received == 300 and peer.fc.actuators_sent == 300
        assert link.fc_lockstep_seen
        assert any(s.text.startswith("armed") for s in link.statustexts)
    finally:
        peer.close()
        link.close()


def test_drogue_fires_at_baro_apogee():
    # h(t) = v0 t - g t^2 / 2: true peak at t = v0 / g = 10.197 s, 509.9 m. With 5 m of
    # hysteresis the drop is confirmed sqrt(2 * 5 / g) = 1.0097 s after the peak.
    v0, rate = 100.0, 50.0
    cfg = MockFcConfig(arm_after_s=0.0, drogue_channel=7, apogee_hysteresis_m=5.0)
    link = MavlinkLink("tcpin:127.0.0.1:0")
    peer = Peer(link.conn.local_port, cfg)
    try:
        assert link.wait_for_peer(3.0)
        fired_at = None
        for i in range(int(13.0 * rate)):
            t = i / rate
            h = v0 * t - 0.5 * G0 * t * t
            a = _step(link, 1_000_000 + i * 20_000, baro=BaroSample(t, 0.0, 15.0, 100.0 + h))
            if a.controls[7] == 1.0 and fired_at is None:
                fired_at = t
        t_peak = v0 / G0
        assert abs(peer.fc.apogee.apogee_time - t_peak) <= 1.5 / rate
        assert abs(fired_at - (t_peak + math.sqrt(2 * 5.0 / G0))) <= 2.0 / rate
        assert any(s.text == "apogee detected" for s in link.statustexts)
    finally:
        peer.close()
        link.close()


def test_roll_damping_on_the_wire_and_zero_while_disarmed():
    cfg = MockFcConfig(kp=0.3, kq=0.0, kr=0.0)
    link = MavlinkLink("tcpin:127.0.0.1:0")
    peer = Peer(link.conn.local_port, cfg)
    try:
        assert link.wait_for_peer(3.0)
        spin = ImuSample(0.0, G0, 0.0, 0.0, 0.5, 0.0, 0.0)
        a = _step(link, 1000, spin)
        assert not a.armed and a.controls == (0.0,) * 16
        link.send_command_long(400, (1.0,))  # MAV_CMD_COMPONENT_ARM_DISARM, arm
        a = _step(link, 2000, spin)
        for _ in range(20):
            if a.armed:
                break
            a = _step(link, a.time_usec + 1000, spin)
        assert a.armed
        # roll damping: -kp p = -0.15 on every fin, pitch/yaw zero
        assert [round(c, 6) for c in a.controls[:4]] == [-0.15] * 4
    finally:
        peer.close()
        link.close()


def test_peer_disappears_and_comes_back():
    link = MavlinkLink("tcpin:127.0.0.1:0", retry_interval_s=0.05)
    port = link.conn.local_port
    peer = Peer(port, MockFcConfig())
    try:
        assert link.wait_for_peer(3.0)
        t = 0
        for _ in range(20):
            t += 4000
            _step(link, t)
        peer.close()
        deadline = time.monotonic() + 3.0
        while link.conn.connected and time.monotonic() < deadline:
            t += 4000
            link.send_sensors(t, REST, None, None, None, 0x3F)
            link.poll(0.02)
        assert not link.conn.connected and link.conn.disconnects == 1
        peer = Peer(port, MockFcConfig())
        assert link.wait_for_peer(3.0)
        for _ in range(20):
            t += 4000
            assert _step(link, t).time_usec == t
        assert link.stats()["reconnects"] == 1
    finally:
        peer.close()
        link.close()


def _fin_moments(fins, commands, placement):
    """Moment of unit normal forces c_k n_k at each fin, by cross product (conventions page).

    Fin at azimuth phi: position rho = (dx, cos phi, sin phi) about the CG (unit radius),
    dx = -1 for a tail, +1 for canards; normal n = (0, -sin phi, cos phi).
    """
    dx = -1.0 if placement == "tail" else 1.0
    L = M = N = 0.0
    for f in fins:
        c = f.sign * commands[f.channel]
        rho = (dx, math.cos(f.azimuth_rad), math.sin(f.azimuth_rad))
        F = (0.0, -c * math.sin(f.azimuth_rad), c * math.cos(f.azimuth_rad))
        L += rho[1] * F[2] - rho[2] * F[1]
        M += rho[2] * F[0] - rho[0] * F[2]
        N += rho[0] * F[1] - rho[1] * F[0]
    return L, M, N


def test_mixer_hand_computed_four_fins():
    mixer = FinMixer(cruciform((0, 1, 2, 3)), "tail")
    out = [0.0] * 16
    mixer.mix(*rate_damping(1.0, 0.0, 0.0, 0.3, 0.5, 0.5), out)
    assert out[:4] == [-0.3] * 4  # roll: -Kp p on every fin
    # pitch rate q = +1: fins at 0 and 180 deg (+y, -y) get -Kq cos(phi) = -0.5, +0.5;
    # fin at +y then pushes up (toward -z) from behind the CG: nose down, against q
    mixer.mix(*rate_damping(0.0, 1.0, 0.0, 0.3, 0.5, 0.5), out)
    assert [round(x, 12) for x in out[:4]] == [-0.5, 0.0, 0.5, 0.0]


def test_mixer_moments_oppose_rates_for_tail_canard_and_three_fins():
    layouts = [
        (cruciform((0, 1, 2, 3)), "tail"),
        (cruciform((4, 5, 6, 7), math.radians(45.0)), "tail"),
        (cruciform((0, 1, 2)), "canard"),
        (
            [
                FinChannel(0, 0.0, -1.0),
                FinChannel(1, math.pi / 2, 1.0),
                FinChannel(2, math.pi, -1.0),
                FinChannel(3, 1.5 * math.pi, 1.0),
            ],
            "tail",
        ),
    ]
    for fins, placement in layouts:
        mixer = FinMixer(fins, placement)
        for axis in range(3):
            rates = [0.0, 0.0, 0.0]
            rates[axis] = 0.2
            out = [0.0] * 16
            mixer.mix(*rate_damping(*rates, 1.0, 1.0, 1.0), out)
            moments = _fin_moments(fins, out, placement)
            assert moments[axis] < -1e-3, (placement, axis, moments)
            for other in range(3):
                if other != axis:
                    assert abs(moments[other]) < 1e-9


def test_estimator_initialises_vertical_and_integrates_gyro():
    est = AttitudeEstimator()
    est.update(0.0, G0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert est.body_x_up_angle() < 1e-6  # acos near 1 loses half the digits
    # under 3 g of thrust no accelerometer correction: 1 s at q = 0.1 rad/s tilts 0.1 rad
    for _ in range(1000):
        est.update(0.001, 3 * G0, 0.0, 0.0, 0.0, 0.1, 0.0)
    assert abs(est.body_x_up_angle() - 0.1) < 1e-6
    assert est.corrections == 0


def test_estimator_tilt_from_accel_and_correction_converges():
    est = AttitudeEstimator(correction_gain=2.0)
    tilt = math.radians(10.0)
    # rest, nose tilted 10 deg: up in body = (cos 10, 0, sin 10) (nose-down pitch puts up
    # on +z); the estimate must be 10 deg from vertical
    est.update(0.0, G0 * math.cos(tilt), 0.0, G0 * math.sin(tilt), 0.0, 0.0, 0.0)
    assert abs(est.body_x_up_angle() - tilt) < 1e-7
    # now the rocket is vertical (the sample says so) and the gyros are still:
    # the correction pulls the estimate back, exponentially at rate k
    for _ in range(5000):
        est.update(0.001, G0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert est.body_x_up_angle() < math.radians(0.01)


class SteppedClock:
    """The mock's own clock, moved by the test."""

    def __init__(self, t: float) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def test_free_running_mode_streams_at_its_rate_on_its_own_clock():
    # without lockstep the mock streams at rate_hz of its clock, stamped with the µs
    # since its boot. Stepped 1/1024 s a pass at 256 Hz it sends on every 4th pass:
    # 256 outputs in 1024 passes, the j-th stamped int(j * 3906.25) µs (all exact in
    # binary), never the lockstep flag; and one HEARTBEAT a second of that clock
    clock = SteppedClock(50.0)
    link = MavlinkLink("tcpin:127.0.0.1:0")
    cfg = MockFcConfig(lockstep=False, rate_hz=256.0)
    fc = MockFlightController(f"tcp:127.0.0.1:{link.conn.local_port}", cfg, clock=clock)
    got = []
    try:
        for k in range(1024):
            clock.t = 50.0 + k / 1024
            sent = fc.actuators_sent
            fc.step(0.0)
            if fc.actuators_sent > sent:  # read each as it comes (a backlog is a flood)
                deadline = time.monotonic() + 5.0  # a timeout only
                n = len(got)
                while len(got) == n and time.monotonic() < deadline:
                    got += link.poll(0.05)
        assert fc.actuators_sent == 256
        assert fc.counters.as_dict()["sent"]["HEARTBEAT"] == 1
        assert [a.time_usec for a in got] == [int(j * 3906.25) for j in range(256)]
        assert not any(a.lockstep for a in got)
    finally:
        fc.close()
        link.close()


def test_announce_lockstep_answers_once_before_its_first_heartbeat():
    # the one HIL_ACTUATOR_CONTROLS sent ahead (see MockFcConfig.announce_lockstep): on
    # the wire before the HEARTBEAT, time_usec 0, outputs zero, the lockstep flag; then
    # one answer per HIL_SENSOR as without it
    link = MavlinkLink("tcpin:127.0.0.1:0")
    peer = Peer(link.conn.local_port, MockFcConfig(arm_after_s=0.0, announce_lockstep=True))
    try:
        assert link.wait_for_peer(3.0)
        assert link.last_fc_time_usec == 0 and link.fc_lockstep_seen
        got = [_step(link, 4000 * (i + 1)) for i in range(10)]
        assert [a.time_usec for a in got] == [4000 * (i + 1) for i in range(10)]
        assert peer.fc.sensors_received == 10 and peer.fc.actuators_sent == 11
    finally:
        peer.close()
        link.close()
    # and the order on the wire: the announcement, then the HEARTBEAT
    from links.mavlink.wire import new_codec

    raw = MavlinkLink("tcpin:127.0.0.1:0")
    try:
        fc = MockFlightController(
            f"tcp:127.0.0.1:{raw.conn.local_port}", MockFcConfig(announce_lockstep=True)
        )
        fc.step(0.0)
        fc.close()
        data = b""
        deadline = time.monotonic() + 3.0
        while not raw.conn.connected and time.monotonic() < deadline:
            raw.conn.service()
        while len(data) < 2 and time.monotonic() < deadline:
            raw.conn.wait(0.05)
            data += raw.conn.read() or b""
    finally:
        raw.close()
    msgs = new_codec(0, 0).parse_buffer(data) or []
    assert [m.get_type() for m in msgs][:2] == ["HIL_ACTUATOR_CONTROLS", "HEARTBEAT"]
    first = msgs[0]
    assert first.time_usec == 0 and first.flags == 1 and list(first.controls) == [0.0] * 16


def test_cli_mock_fc_runs_and_prints_status(capsys):
    from hil.cli import main

    link = MavlinkLink("tcpin:127.0.0.1:0")
    port = link.conn.local_port
    rc = {}
    th = threading.Thread(
        target=lambda: rc.setdefault(
            "rc",
            main(["mock-fc", f"tcp:127.0.0.1:{port}", "--duration", "0.6", "--arm-after", "0"]),
        )
    )
    th.start()
    try:
        assert link.wait_for_peer(3.0)
        assert _step(link, 1000).time_usec == 1000
    finally:
        th.join(5)
        link.close()
    assert rc["rc"] == 0
    out = capsys.readouterr().out
    assert f"mock-fc tcp:127.0.0.1:{port}: up ARMED" in out
    assert main(["mock-fc", "tcp:127.0.0.1:1", "--fins", "0:zero"]) == 2


def test_a_fast_lockstep_peer_is_never_taken_for_a_flood():
    # the bucket gets no tokens from time at all (frames_per_s 0): only the
    # FRAMES_PER_SENSOR each HIL_SENSOR adds. A peer answering every exchange as fast as the
    # sockets go, with a STATUSTEXT late in the run (its apogee, as above), is read whole:
    # the flood budget must not skim it
    cfg = MockFcConfig(arm_after_s=0.0, drogue_channel=7, apogee_hysteresis_m=5.0)
    link = MavlinkLink("tcpin:127.0.0.1:0", frames_per_s=0.0)
    peer = Peer(link.conn.local_port, cfg)
    try:
        assert link.wait_for_peer(3.0)
        for i in range(650):
            t = i / 50.0
            h = 100.0 * t - 0.5 * G0 * t * t
            _step(link, 1_000_000 + i * 20_000, baro=BaroSample(t, 0.0, 15.0, 100.0 + h))
        assert peer.fc.apogee.detected
        assert any(s.text == "apogee detected" for s in link.statustexts)
        assert link.stats()["flood_dropped_frames"] == 0
    finally:
        peer.close()
        link.close()


def test_hold_for_gcs_sends_no_heartbeat_until_a_ground_station_reaches_its_port(capsys):
    # its clock stepped a second at a time: a HEARTBEAT is due at every step, and none goes
    # out (on either link) until a datagram has come to the ground-station port
    import socket

    from hil.cli import main
    from links.mavlink.wire import mavlink, new_codec

    now = [100.0]
    link = MavlinkLink("tcpin:127.0.0.1:0")
    cfg = MockFcConfig(gcs_url="udpin:127.0.0.1:0", hold_for_gcs=True)
    fc = MockFlightController(f"tcp:127.0.0.1:{link.conn.local_port}", cfg, clock=lambda: now[0])
    gs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gs.bind(("127.0.0.1", 0))
    gs.settimeout(3.0)  # a timeout only
    try:
        for _ in range(5):
            now[0] += 1.0
            fc.step(0.0)
        assert fc.counters.sent.get("HEARTBEAT", 0) == 0 and not fc.gcs.connected
        hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(new_codec(255, 190))
        gs.sendto(hb, ("127.0.0.1", fc.gcs.local_port))
        deadline = time.monotonic() + 3.0  # a timeout only: until the datagram is read
        while not fc.gcs.connected and time.monotonic() < deadline:
            now[0] += 1.0
            fc.step(0.01)
        assert fc.gcs.connected and fc.counters.sent["HEARTBEAT"] == 1
        got = new_codec(0, 0).parse_buffer(gs.recv(4096)) or []
        assert [m.get_type() for m in got] == ["HEARTBEAT"]  # the same one, on its port
        assert link.wait_for_peer(3.0)
    finally:
        gs.close()
        fc.close()
        link.close()
    # and without a port to wait on, the flag is refused in one line
    assert main(["mock-fc", "tcp:127.0.0.1:1", "--hold-for-gcs"]) == 2
    err = capsys.readouterr().err
    assert "--hold-for-gcs" in err and "--telemetry-port" in err and "Traceback" not in err


def test_waiting_for_a_simulator_says_what_for_and_retries_visibly():
    import itertools
    import socket

    import pytest

    from hil.errors import UserError

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # bound, never listening: every connect is refused
    ticks = itertools.count()
    notes: list[str] = []
    with pytest.raises(UserError):
        MockFlightController(
            f"tcp:127.0.0.1:{port}",
            connect_timeout_s=12.0,
            clock=lambda: float(next(ticks)),  # a second a reading: the 12 s pass at once
            on_wait=notes.append,
        )
    assert notes[0].startswith(f"waiting for a simulator to listen at tcp:127.0.0.1:{port}")
    assert "retrying every" in notes[0]
    assert len(notes) >= 2 and all(n.startswith("still waiting") for n in notes[1:])

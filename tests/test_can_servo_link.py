"""CanServoLink against loopback servo nodes on python-can's virtual bus, on a sim clock."""

from __future__ import annotations

import itertools
import math

import can
import numpy as np
import pytest
from can.interfaces.virtual import VirtualBus
from dronecan.transport import Frame, Transfer

from dynamics.actuators import ServoParams
from links.can import codec
from links.can.capture import BusCapture, read_capture
from links.can.config import CanConfig, CanServo
from links.can.health import (
    BUS_OFF,
    BUS_STATE,
    ERROR_FRAMES,
    FEEDBACK_NOISY,
    FEEDBACK_STALE,
    NODE_HEALTH,
    NODE_ID_COLLISION,
    NODE_OFFLINE,
    SECOND_COMMANDER,
    TRACKING,
    TX_ERROR,
    ServoFaultAbort,
)
from links.can.servo_link import HOLD_LAST, MEASURED, MODEL, CanServoLink
from links.mocks.mock_servos import MockServoNodes

DEG = math.pi / 180.0
DT = 0.001
# an ideal servo (no deadband, no backlash) so steady state equals the command exactly
IDEAL = ServoParams(deadband_deg=0.0, backlash_deg=0.0)
_chan = itertools.count()


def f16_tol(x: float) -> float:
    return abs(x) * 2.0**-11 + 1e-7


class Bench:
    """A link and mock nodes on a fresh virtual channel, stepped together at 1 kHz."""

    def __init__(self, servos, bus_cls=VirtualBus, capture_path=None, mock_kw=None, **cfg_kw):
        self.channel = f"servo_link_test_{next(_chan)}"
        self.cfg = CanConfig(interface="virtual", channel=self.channel, servos=servos, **cfg_kw)
        self.t = 0.0
        self.link_bus = bus_cls(channel=self.channel)
        self.mock_bus = VirtualBus(channel=self.channel)
        self.capture = BusCapture(capture_path, lambda: self.t) if capture_path else None
        self.link = CanServoLink(self.cfg, self.link_bus, lambda: self.t, self.capture)
        self.mock = MockServoNodes(
            self.mock_bus,
            [(s.node_id, s.actuator_id, IDEAL) for s in servos],
            **(mock_kw or {}),
        )
        self.readings = []

    def run(self, duration, defl=None):
        k_end = round((self.t + duration) / DT)
        k = round(self.t / DT)
        while k < k_end:
            k += 1
            self.t = k * DT
            if defl is not None:
                self.link.command(self.t, defl)
            self.mock.step(self.t)
            self.readings.append((self.t, self.link.poll(self.t)))
        return self.readings[-1][1]

    def events(self, kind, servo=None):
        return [
            e for e in self.link.events if e.kind == kind and (servo is None or e.servo == servo)
        ]

    def close(self):
        self.link.close()
        if self.capture:
            self.capture.close()
        self.link_bus.shutdown()
        self.mock_bus.shutdown()


def four_fins(**kw):
    return tuple(CanServo("tail", i, 21 + i, i, **kw) for i in range(4))


@pytest.fixture
def bench():
    benches = []

    def make(*a, **kw):
        b = Bench(*a, **kw)
        benches.append(b)
        return b

    yield make
    for b in benches:
        b.close()


def test_flies_on_measured_positions_with_sign(bench):
    servos = (CanServo("tail", 0, 21, 0), CanServo("tail", 1, 22, 1, sign=-1))
    b = bench(servos)
    r = b.run(0.6, [4.0 * DEG, 4.0 * DEG])
    # a sign -1 servo is sent the opposite angle; the reading undoes it
    assert b.mock.position(0) == pytest.approx(4.0 * DEG, abs=1e-3)
    assert b.mock.position(1) == pytest.approx(-4.0 * DEG, abs=1e-3)
    for i, sign in enumerate((1, -1)):
        assert r[i].source == MEASURED
        truth = sign * b.mock.position(i)
        # reading is the float16 of the servo's position from its last Status (<= 10 ms old)
        assert r[i].deflection == pytest.approx(truth, abs=f16_tol(truth) + 1e-4)
        assert r[i].age_s <= 0.0101
    assert not b.link.events


def test_trim_scale_and_travel_limits_on_the_wire(bench):
    servos = (CanServo("tail", 0, 21, 0, trim_deg=2.0, scale=2.0, min_deg=-10.0, max_deg=10.0),)
    b = bench(servos)
    b.run(0.05, [3.0 * DEG])
    # servo = sign * scale * deflection + trim = 2 * 3 + 2 = 8 deg
    assert b.mock.command_of(0) == pytest.approx(8.0 * DEG, abs=f16_tol(8 * DEG))
    r = b.run(0.5, [3.0 * DEG])
    assert r[0].deflection == pytest.approx(3.0 * DEG, abs=1e-3)
    b.run(0.05, [30.0 * DEG])  # 2 * 30 + 2 = 62 deg, clipped to the 10 deg travel
    assert b.mock.command_of(0) == pytest.approx(10.0 * DEG, abs=f16_tol(10 * DEG))


def test_unitless_commands_scale_by_max_deflection(bench):
    servos = (CanServo("tail", 0, 21, 0, max_deflection_deg=20.0),)
    b = bench(servos, command_type="unitless", mock_kw={"unitless_full_scale_deg": 20.0})
    r = b.run(0.5, [5.0 * DEG])
    # 5 deg / 20 deg = 0.25 on the wire (exact in float16), 0.25 * 20 deg at the servo
    assert b.mock.command_of(0) == pytest.approx(5.0 * DEG, abs=1e-12)
    assert r[0].deflection == pytest.approx(5.0 * DEG, abs=1e-3)


def test_command_rate_limited(bench):
    b = bench(four_fins(), command_rate_hz=100.0)
    b.run(1.0, [0.0] * 4)
    # ticks at 1..1000 ms, one ArrayCommand every 10 ms: 10, 20, ... 1000 ms and the first at 1
    assert b.mock.commands_received == 100
    assert b.mock.commanders == {100}


def test_ramp_from_measured_position_when_first_enabled(bench):
    b = bench((CanServo("tail", 0, 21, 0),), command_rate_hz=100.0, ramp_rate_deg_s=30.0)
    b.mock.reset(0, 10.0 * DEG)
    b.run(0.05)  # Status arrives: the link knows the fin sits at 10 deg
    sent = []
    for _ in range(400):
        b.run(DT, [0.0])
        sent.append(b.mock.command_of(0))
    # 30 deg/s at 100 Hz: 0.3 deg less per command from the measured start, which is the
    # float16 of 10 deg from the Status; the first command is start - 0.3 deg
    start = float(np.float16(10.0 * DEG))
    distinct = [v for k, v in enumerate(sent) if k == 0 or v != sent[k - 1]]
    expected = [max(0.0, start - 0.3 * DEG * (n + 1)) for n in range(34)]
    assert len(distinct) == len(expected)
    for got, exp in zip(distinct, expected, strict=True):
        assert got == pytest.approx(exp, abs=f16_tol(exp) + 1e-9)


FAILURE_CASES = {
    # failure: (expected fault kind, detection bound after injection, s, inject kwargs)
    # silent: Status age passes 0.1 s after the last one (<= 10 ms before injection)
    "silent": (FEEDBACK_STALE, 0.1 + 0.002, {}),
    # offline: no Status either; NodeStatus silence (3 s) is checked separately
    "offline": (FEEDBACK_STALE, 0.1 + 0.002, {}),
    # intermittent 0.5 s period, 50 %: first gap at 0.25 s into the period, then 0.1 s
    "intermittent": (FEEDBACK_STALE, 0.25 + 0.1 + 0.002, {"period": 0.5, "duty": 0.5}),
    # the command steps 8 deg: error > 3 deg at once, tracking fault 0.3 s later
    "stuck": (TRACKING, 0.3 + 0.02, {}),
    # wrong sign: error passes 3 deg within ~10 ms of the step at 400 deg/s
    "wrong-sign": (TRACKING, 0.3 + 0.05, {}),
    # 1 % of 400 deg/s = 4 deg/s: still 8 - 1.3 deg off after 0.33 s
    "slow": (TRACKING, 0.3 + 0.05, {"factor": 0.01}),
    # sigma 2 deg: |second difference| median ~ 0.67 * sqrt(6) * 2 = 3.3 deg > 0.5 deg once
    # 13 of the 25-sample window (10 ms apart) are noisy
    "noisy": (FEEDBACK_NOISY, 0.14, {"sigma": 2.0 * DEG}),
}


@pytest.mark.parametrize("policy", ["hold-last", "model", "abort"])
@pytest.mark.parametrize("failure", list(FAILURE_CASES))
def test_failure_detected_within_timeout_and_handled_by_policy(bench, failure, policy):
    kind, bound, kw = FAILURE_CASES[failure]
    b = bench(four_fins(), on_fault=policy, feedback_timeout_s=0.1, tracking_timeout_s=0.3)
    b.run(0.5, [0.0] * 4)
    assert not b.link.events
    t_inj = b.t
    b.mock.inject(2, failure, **kw)
    cmd = [0.0, 0.0, 8.0 * DEG, 0.0]
    if policy == "abort":
        with pytest.raises(ServoFaultAbort) as info:
            b.run(bound + 0.05, cmd)
        ev = info.value.event
        assert ev.kind == kind and ev.servo == "tail[2]"
        assert t_inj < ev.t <= t_inj + bound
        return
    b.run(bound + 0.05, cmd)
    ev = b.events(kind, "tail[2]")
    assert ev, b.link.events
    assert t_inj < ev[0].t <= t_inj + bound
    t_fault = ev[0].t
    before = [r for t, r in b.readings if t < t_fault][-1][2]
    after = [r for t, r in b.readings if t >= t_fault][0][2]
    if policy == "hold-last":
        assert after.source == HOLD_LAST
        assert after.deflection == before.deflection  # held, not re-measured
    else:
        assert after.source == MODEL
        assert after.deflection == pytest.approx(8.0 * DEG, abs=1e-12)
    # the other fins keep flying on their measurements
    assert all(b.readings[-1][1][i].source == MEASURED for i in (0, 1, 3))


def test_offline_node_reported_after_three_seconds_of_silence(bench):
    b = bench(four_fins())
    b.run(1.5, [0.0] * 4)
    t_inj = b.t
    b.mock.inject(1, "offline")
    b.run(4.5, [0.0] * 4)
    ev = b.events(NODE_OFFLINE, "tail[1]")
    # the last NodeStatus came at most 1 s before the injection; offline 3 s after it
    assert ev and t_inj + 2.0 < ev[0].t <= t_inj + 3.0 + 0.002
    assert not b.events(NODE_OFFLINE, "tail[0]")


def test_node_health_error_faults_the_servo_and_recovers(bench):
    b = bench(four_fins())
    b.run(0.5, [0.0] * 4)
    b.mock.set_node_health(23, codec.HEALTH_ERROR)
    b.run(1.1, [0.0] * 4)  # the next NodeStatus is at most 1 s away
    assert b.events(NODE_HEALTH, "tail[2]")
    assert b.readings[-1][1][2].source == HOLD_LAST
    b.mock.set_node_health(23, codec.HEALTH_OK)
    b.run(1.1, [0.0] * 4)
    assert b.readings[-1][1][2].source == MEASURED
    assert any(e.kind == "recovered" and e.detail == NODE_HEALTH for e in b.link.events)


def test_error_frames_counted_and_reported(bench):
    b = bench(four_fins())
    b.run(0.1, [0.0] * 4)
    b.mock.error_burst(5)
    b.run(0.01, [0.0] * 4)
    assert b.link.error_frames == 5
    ev = b.events(ERROR_FRAMES)
    assert len(ev) == 1 and ev[0].t == pytest.approx(0.101)


class StateBus(VirtualBus):
    """A virtual bus whose controller state can be set, as a hardware driver reports it."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self._st = can.BusState.ACTIVE

    @property
    def state(self):
        return self._st

    @state.setter
    def state(self, value):
        self._st = value


def test_bus_off_and_error_passive(bench):
    b = bench(four_fins(), bus_cls=StateBus, on_fault="model")
    b.run(0.2, [1.0 * DEG] * 4)
    b.link_bus.state = can.BusState.PASSIVE
    b.run(0.01, [1.0 * DEG] * 4)
    assert [e.detail for e in b.events(BUS_STATE)] == ["ACTIVE -> PASSIVE"]
    assert all(r.source == MEASURED for r in b.readings[-1][1])
    b.link_bus.state = can.BusState.ERROR
    b.run(0.01, [1.0 * DEG] * 4)
    assert b.events(BUS_STATE)[-1].detail == "PASSIVE -> ERROR"
    assert len(b.events(BUS_OFF)) == 4
    assert all(r.source == MODEL for r in b.readings[-1][1])


class FullQueueBus(VirtualBus):
    """A bus whose transmit queue is full, as SocketCAN reports with ENOBUFS."""

    def send(self, msg, timeout=None):
        raise can.CanOperationError("Transmit buffer full")


def test_transmit_queue_full_reported_not_raised(bench):
    b = bench(four_fins(), bus_cls=FullQueueBus)
    b.run(2.5, [0.0] * 4)
    assert b.link.tx_errors > 0
    ev = b.events(TX_ERROR)
    # one event a second at most: t = 0.001, 1.001, 2.001
    assert [round(e.t, 3) for e in ev] == [0.001, 1.001, 2.001]
    assert "Transmit buffer full" in ev[0].detail


def test_node_id_collision_and_second_commander(bench):
    b = bench(four_fins())
    other = VirtualBus(channel=b.channel)
    try:
        b.run(0.1, [0.0] * 4)
        for m in codec.encode_node_status(5, 0, 0, source_node=100, transfer_id=0):
            other.send(m)
        cmds = [codec.ActuatorCommand(1, codec.COMMAND_TYPE_UNITLESS, 0.1)]
        for m in codec.encode_array_command(cmds, source_node=50, transfer_id=0):
            other.send(m)
        b.run(0.01, [0.0] * 4)
    finally:
        other.shutdown()
    col = b.events(NODE_ID_COLLISION)
    assert len(col) == 1 and "100" in col[0].detail
    sec = b.events(SECOND_COMMANDER)
    assert len(sec) == 1 and "node 50" in sec[0].detail and "[1]" in sec[0].detail


def test_fc_drives_follows_a_third_party_commander_and_sends_nothing(bench):
    servos = (CanServo("tail", 0, 21, 0, max_deflection_deg=20.0), CanServo("tail", 1, 22, 1))
    b = bench(servos, mode="fc-drives", mock_kw={"unitless_full_scale_deg": 20.0})
    fc = VirtualBus(channel=b.channel)
    spy = VirtualBus(channel=b.channel)
    tids = codec.TransferIds()
    try:
        for k in range(600):
            if k % 20 == 0:  # the flight computer at 50 Hz, UNITLESS like PX4
                cmds = [
                    codec.ActuatorCommand(0, codec.COMMAND_TYPE_UNITLESS, 0.25),
                    codec.ActuatorCommand(1, codec.COMMAND_TYPE_POSITION, -3.0 * DEG),
                ]
                for m in codec.encode_array_command(cmds, 10, tids.next(1010)):
                    fc.send(m)
            b.run(DT)
        r = b.readings[-1][1]
        sources = set()
        while (m := spy.recv(timeout=0.0)) is not None:
            sources.add(m.arbitration_id & 0x7F)
    finally:
        fc.shutdown()
        spy.shutdown()
    assert b.link.command(b.t, [0.0, 0.0]) is False
    # 0.25 of 20 deg = 5 deg; the second fin -3 deg in radians
    assert r[0].commanded == pytest.approx(5.0 * DEG, abs=1e-12)
    assert r[1].commanded == pytest.approx(-3.0 * DEG, abs=f16_tol(3 * DEG))
    assert r[0].deflection == pytest.approx(5.0 * DEG, abs=1e-3)
    assert r[1].deflection == pytest.approx(-3.0 * DEG, abs=1e-3)
    assert all(x.source == MEASURED for x in r)
    assert 100 not in sources and sources == {10, 21, 22}
    assert b.events("commander")[0].detail == "node 10 drives [0, 1]"


def test_neutral_on_interrupt_is_in_the_capture(bench, tmp_path):
    path = tmp_path / "bus.log"
    b = bench(four_fins(trim_deg=1.0), capture_path=path)
    with pytest.raises(KeyboardInterrupt):
        try:
            b.run(0.3, [5.0 * DEG] * 4)
            raise KeyboardInterrupt  # Ctrl-C in the middle of a run
        finally:
            b.link.close()
            b.capture.close()
    msgs = [m for m in read_capture(path) if (m.arbitration_id >> 8) & 0xFFFF == 1010]
    # the last ArrayCommand on the bus, decoded by dronecan from the capture's frames
    tail = msgs[-3:]
    tr = Transfer()
    tr.from_frames([Frame(m.arbitration_id, bytes(m.data)) for m in tail])
    assert tr.source_node_id == 100
    got = [(c.actuator_id, c.command_type, c.command_value) for c in tr.payload.commands]
    # neutral = zero deflection = the servo at its 1 deg trim
    assert got == [(i, 1, float(np.float16(1.0 * DEG))) for i in range(4)]
    assert tail[-1].timestamp == pytest.approx(b.t, abs=1e-6)
    # before it, the fins were at 5 deg + 1 deg trim
    tr2 = Transfer()
    tr2.from_frames([Frame(m.arbitration_id, bytes(m.data)) for m in msgs[-6:-3]])
    assert tr2.payload.commands[0].command_value == float(np.float16(6.0 * DEG))


def test_our_node_status_published_at_1hz(bench):
    b = bench(four_fins())
    spy = VirtualBus(channel=b.channel)
    try:
        b.run(2.5, [0.0] * 4)
        dec = codec.Decoder()
        ours = []
        while (m := spy.recv(timeout=0.0)) is not None:
            d = dec.feed(m)
            if isinstance(d, codec.NodeStatusMsg) and d.source_node == 100:
                ours.append(d)
    finally:
        spy.shutdown()
    # at 0.001, 1.001, 2.001 s, uptime counted from the first
    assert [d.uptime_sec for d in ours] == [0, 1, 2]
    assert all(d.health == codec.HEALTH_OK and d.mode == codec.MODE_OPERATIONAL for d in ours)


def test_deferred_sends_go_out_after_the_tick_with_the_same_bytes(bench):
    # two links on their own channels, one sending as it commands, one queueing its frames
    # for after the tick (real time with the servos elsewhere): each tick's frames are the
    # same, the deferred ones are on the bus only once ``send_deferred`` ran
    now, later = bench(four_fins()), bench(four_fins())
    later.link.defer_sends = True
    spy_now = VirtualBus(channel=now.channel)
    spy_later = VirtualBus(channel=later.channel)
    try:
        for k in range(1, 25):
            t = k * DT
            defl = [0.01 * k, -0.02, 0.0, 0.03]
            now.link.command(t, defl)
            later.link.command(t, defl)
            sent = [(m.arbitration_id, bytes(m.data)) for m in iter(lambda: spy_now.recv(0), None)]
            assert spy_later.recv(0) is None  # nothing on the bus inside the tick
            later.link.send_deferred()
            got = [(m.arbitration_id, bytes(m.data)) for m in iter(lambda: spy_later.recv(0), None)]
            assert got == sent
        assert later.link.frames_sent == now.link.frames_sent > 0
        # what is queued when the link closes goes out before its neutral
        later.link.command(0.5, [0.1, 0.1, 0.1, 0.1])
        later.link.close()
        frames = list(iter(lambda: spy_later.recv(0), None))
        assert len(frames) == 2 * 3  # the queued ArrayCommand, then neutral: 3 frames each
    finally:
        spy_now.shutdown()
        spy_later.shutdown()

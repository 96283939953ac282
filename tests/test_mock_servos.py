"""Loopback servo nodes: what they put on the wire, and each injected failure."""

from __future__ import annotations

import itertools
import math
import statistics

import numpy as np
import pytest
from can.interfaces.virtual import VirtualBus

from dynamics.actuators import ServoParams
from hil.cli import main
from links.can import codec
from links.mocks.mock_servos import MockServoNodes

DEG = math.pi / 180.0
DT = 0.001
IDEAL = ServoParams(deadband_deg=0.0, backlash_deg=0.0)
_chan = itertools.count()


def f16(x: float) -> float:
    """What a command of x rad becomes on the wire."""
    return float(np.float16(x))


class Rig:
    """Mock nodes, a commander bus and a listener on one virtual channel."""

    def __init__(self, servos, **kw):
        ch = f"mock_servos_test_{next(_chan)}"
        self.node_bus = VirtualBus(channel=ch)
        self.cmd_bus = VirtualBus(channel=ch)
        self.mock = MockServoNodes(self.node_bus, servos, **kw)
        self.tids = codec.TransferIds()
        self.dec = codec.Decoder()
        self.t = 0.0
        self.rx = []  # (t, decoded) seen by the commander

    def command(self, values, ctype=codec.COMMAND_TYPE_POSITION):
        cmds = [codec.ActuatorCommand(a, ctype, v) for a, v in values]
        for m in codec.encode_array_command(cmds, 100, self.tids.next(1010)):
            self.cmd_bus.send(m)

    def run(self, duration):
        k = round(self.t / DT)
        for _ in range(round(duration / DT)):
            k += 1
            self.t = k * DT
            self.mock.step(self.t)
            while (m := self.cmd_bus.recv(timeout=0.0)) is not None:
                if m.is_error_frame:
                    self.rx.append((self.t, "error"))
                    continue
                d = self.dec.feed(m)
                if d is not None:
                    self.rx.append((self.t, d))

    def status(self, actuator_id, since=0.0):
        return [
            d
            for t, d in self.rx
            if t > since and isinstance(d, codec.ActuatorStatus) and d.actuator_id == actuator_id
        ]

    def node_status(self, node_id, since=0.0):
        return [
            d
            for t, d in self.rx
            if t > since and isinstance(d, codec.NodeStatusMsg) and d.source_node == node_id
        ]

    def close(self):
        self.node_bus.shutdown()
        self.cmd_bus.shutdown()


@pytest.fixture
def rig():
    rigs = []

    def make(*a, **kw):
        r = Rig(*a, **kw)
        rigs.append(r)
        return r

    yield make
    for r in rigs:
        r.close()


def test_obeys_position_and_reports_status_and_node_status(rig):
    r = rig([(21, 0, IDEAL), (21, 1, IDEAL)], status_rate_hz=50.0)
    r.command([(0, 5.0 * DEG), (1, -2.0 * DEG)])
    r.run(3.0)
    # an ideal second-order servo settles on its command (float16 on the wire)
    assert r.mock.position(0) == pytest.approx(f16(5.0 * DEG), abs=1e-9)
    assert r.mock.position(1) == pytest.approx(f16(-2.0 * DEG), abs=1e-9)
    st = r.status(0)
    # 50 Hz for 3 s starting at the first step: t = 0.001, 0.021, ... 2.981
    assert len(st) == 150
    assert st[-1].source_node == 21
    assert st[-1].position == pytest.approx(5.0 * DEG, abs=5.0 * DEG * 2.0**-11)
    assert math.isclose(st[-1].force, 0.0) and st[-1].power_rating_pct == 127
    ns = r.node_status(21)
    # 1 Hz: t = 0.001, 1.001, 2.001
    assert [d.uptime_sec for d in ns] == [0, 1, 2]
    assert all(d.health == 0 and d.mode == 0 for d in ns)
    # transfer IDs count up per data type from this node
    assert [d.transfer_id for d in st[:3]] == [0, 2, 4]  # two servos share node 21's counter


def test_unitless_command_scaled_by_full_scale(rig):
    r = rig([(21, 3, IDEAL)], unitless_full_scale_deg=20.0)
    r.command([(3, -0.5)], ctype=codec.COMMAND_TYPE_UNITLESS)
    r.run(1.0)
    assert r.mock.command_of(3) == pytest.approx(-10.0 * DEG, abs=1e-12)
    assert r.mock.position(3) == pytest.approx(-10.0 * DEG, abs=1e-6)


def test_stuck_holds_the_given_position(rig):
    r = rig([(21, 0, IDEAL)])
    r.mock.inject(0, "stuck", position=3.0 * DEG)
    r.command([(0, -8.0 * DEG)])
    r.run(0.5)
    assert r.mock.position(0) == 3.0 * DEG
    assert r.status(0)[-1].position == pytest.approx(3.0 * DEG, abs=3.0 * DEG * 2.0**-11)
    assert r.status(0)[-1].speed == 0.0


def test_slow_scales_the_rate_limit(rig):
    r = rig([(21, 0, IDEAL)])
    r.mock.inject(0, "slow", factor=0.1)
    r.command([(0, 20.0 * DEG)])
    r.run(0.1)
    # rate limited at 0.1 * 400 deg/s = 40 deg/s from the first millisecond: 4 deg in 0.1 s
    assert r.mock.position(0) == pytest.approx(4.0 * DEG, abs=0.05 * DEG)
    r.mock.clear(0)
    r.run(0.5)
    assert r.mock.position(0) == pytest.approx(20.0 * DEG, abs=1e-4)


def test_wrong_sign_turns_the_other_way(rig):
    r = rig([(21, 0, IDEAL)])
    r.mock.inject(0, "wrong-sign")
    r.command([(0, 6.0 * DEG)])
    r.run(1.0)
    assert r.mock.position(0) == pytest.approx(-f16(6.0 * DEG), abs=1e-9)


def test_noisy_feedback_has_the_asked_sigma(rig):
    r = rig([(21, 0, IDEAL)], status_rate_hz=200.0, seed=3)
    r.mock.inject(0, "noisy", sigma=1.0 * DEG)
    r.run(2.0)
    pos = [d.position for d in r.status(0)]
    assert len(pos) == 400
    # the servo rests at 0: the reported positions are the noise itself; the sample sigma of
    # 400 draws is within about 3.5 * sigma / sqrt(2 * 400) = 12 % of sigma
    assert statistics.pstdev(pos) == pytest.approx(1.0 * DEG, rel=0.12)
    assert abs(statistics.fmean(pos)) < 3.5 * DEG / math.sqrt(400)


def test_silent_sends_node_status_but_no_status(rig):
    r = rig([(21, 0, IDEAL)])
    r.run(0.5)
    r.mock.inject(0, "silent")
    r.command([(0, 2.0 * DEG)])
    r.run(2.0)
    assert not r.status(0, since=0.5)
    assert len(r.node_status(21, since=0.5)) == 2
    assert r.mock.position(0) == pytest.approx(f16(2.0 * DEG), abs=1e-9)  # it still moves


def test_offline_sends_nothing_and_ignores_commands(rig):
    r = rig([(21, 0, IDEAL), (22, 1, IDEAL)])
    r.run(0.5)
    r.mock.inject(0, "offline")
    r.command([(0, 2.0 * DEG), (1, 2.0 * DEG)])
    r.run(2.0)
    assert not r.status(0, since=0.5) and not r.node_status(21, since=0.5)
    assert r.mock.position(0) == 0.0
    assert r.status(1, since=0.5) and r.node_status(22, since=0.5)


def test_intermittent_drops_the_off_part_of_each_period(rig):
    r = rig([(21, 0, IDEAL)], status_rate_hz=100.0)
    r.mock.inject(0, "intermittent", period=0.2, duty=0.25)
    r.run(1.0)
    # Status only in the first 25 % of each 0.2 s: 5 of every 20 slots, over 5 periods
    times = [round(t, 3) for t, d in r.rx if isinstance(d, codec.ActuatorStatus)]
    assert len(times) == 25
    assert all(round((t - 0.001) * 1000) % 200 < 50 for t in times)


def test_hinge_moment_reported_as_force_and_power(rig):
    r = rig([(21, 0, ServoParams(stall_torque_nm=2.0))])
    r.mock.set_hinge_moment(0, -0.5)
    r.run(0.02)
    st = r.status(0)[-1]
    assert st.force == -0.5
    assert st.power_rating_pct == 25  # 0.5 of a 2 N m stall torque


def test_error_burst_puts_error_frames_on_the_bus(rig):
    r = rig([(21, 0, IDEAL)])
    r.mock.error_burst(4)
    r.run(0.001)
    assert sum(1 for _, d in r.rx if d == "error") == 4


def test_bad_failure_name_rejected(rig):
    r = rig([(21, 0, IDEAL)])
    with pytest.raises(ValueError, match="stuck"):
        r.mock.inject(0, "melted")


def test_mock_servos_command_runs_and_rejects_bad_failures(capsys):
    assert (
        main(["mock-servos", "--can", "virtual:cli_mock", "--servo", "21:0", "--duration", "0.05"])
        == 0
    )
    assert "serving 21:0" in capsys.readouterr().out
    rc = main(["mock-servos", "--can", "virtual:cli_mock", "--servo", "21:0", "--fail", "0:melted"])
    assert rc == 2
    assert "--fail" in capsys.readouterr().err


def test_servo_check_against_mock_servos(capsys):
    rc = main(
        ["servo-check", "--can", "virtual:cli_check", "--servo", "21:0,22:1:-1", "--with-mock"]
    )
    out = capsys.readouterr().out
    assert rc == 0, out
    lines = [ln for ln in out.splitlines() if ln.startswith("fin[")]
    assert len(lines) == 6  # two servos x (+5, -5, 0)
    assert all(ln.rstrip().endswith("ok") for ln in lines)
    assert "+5.00 deg" in lines[0] and "-5.00 deg" in lines[1]


def test_servo_check_help_gives_defaults_and_units(capsys):
    with pytest.raises(SystemExit):
        main(["servo-check", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "deg, comma-separated (default 5,-5,0)" in text
    assert "time at each angle, s (default 0.6)" in text
    assert "deg (default 1.0)" in text

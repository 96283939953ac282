"""Whole runs with the canard servos on a virtual CAN bus: a Session against the mock FC
over 127.0.0.1, loopback servo nodes hosted by the run (``--mock-servos``), lockstep."""

from __future__ import annotations

import argparse
import io
import itertools
import json
import math
from pathlib import Path

import can
import numpy as np
import pytest
from dronecan.transport import Frame, Transfer

from dynamics.aero.controls import fin_set_control_derivatives
from dynamics.aero.derivatives import aero_derivatives
from hil.config import load_rocket
from hil.session.can_servos import ServoAbort, open_can_servos
from hil.session.session import Session, SessionOptions, open_run_log
from links.can import codec
from links.mavlink.link import MavlinkLink
from links.mocks.fc_mixer import FinChannel
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import MockPeer, events, rocket_copy, state

DEG = math.pi / 180.0
OUR_NODE = 100
_chan = itertools.count()
CANARD_FC = MockFcConfig(
    fins=[FinChannel(k, k * 90.0, 1) for k in range(4)],
    placement="canard",
    kp=0.02,
    kq=0.3,  # pitch/yaw-rate damping so the canards really move in a short run
    kr=0.3,
    arm_after_s=0.0,
)
DISARMED_FC = MockFcConfig(arm_after_s=None)  # sends all-zero controls


def f16(x: float) -> float:
    """Half a float16 step at |x| plus a little: the wire rounding bound."""
    return codec.float16_resolution(x) + 1e-9


class AtTime:
    """Runs ``action(servos, t)`` once, at the first tick at or after ``at``, then every tick
    ``each(servos, t)``; everything else is the wrapped CanServos."""

    def __init__(self, inner, at=None, action=None, each=None):
        self.inner = inner
        self.at = at
        self.action = action
        self.each = each
        self.t_action = None

    def exchange(self, t, commands):
        if self.action is not None and self.t_action is None and t >= self.at - 1e-9:
            self.t_action = t
            self.action(self.inner, t)
        if self.each is not None:
            self.each(self.inner, t)
        return self.inner.exchange(t, commands)

    def __getattr__(self, name):
        return getattr(self.inner, name)


def can_run(tmp_path, *, mode="sim-drives", on_fault="hold-last", extra="", duration=1.5,
            fc=CANARD_FC, at=None, action=None, each=None):  # fmt: skip
    """One lockstep run; (summary, run folder, wrapper, ServoAbort or None)."""
    path = rocket_copy(
        tmp_path,
        "canard-controlled.toml",
        replace=(('on_fault = "hold-last"', f'on_fault = "{on_fault}"\n{extra}'),),
    )
    rocket = load_rocket(path)
    opts = SessionOptions(
        clock="lockstep",
        duration_s=duration,
        launch_on="now",
        log_dir=str(tmp_path / "runs"),
        status=False,
    )
    log = open_run_log(rocket, opts)
    args = argparse.Namespace(can=f"virtual:can_run_{next(_chan)}", can_mode=mode, mock_servos=True)
    servos = open_can_servos(rocket, args, log, opts.seed)
    wrapped = AtTime(servos, at, action, each)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    peer = MockPeer(link.conn.local_port, fc)
    abort = None
    try:
        assert link.wait_for_peer(5.0)
        session = Session(rocket, link, opts, servos=wrapped, out=io.StringIO(), log=log)
        try:
            summary = session.run()
        except ServoAbort as exc:
            abort = exc
            summary = json.loads((log.dir / "summary.json").read_text())
    finally:
        peer.close()
    return summary, Path(log.dir), wrapped, abort


def transfers(path: Path) -> list[tuple[float, Transfer]]:
    """Every complete transfer in a capture, (stamp of its last frame, Transfer).

    Frames are grouped per CAN ID by the tail byte (start bit 0x80, end bit 0x40) and
    decoded by dronecan's Transfer.from_frames alone: no code of ours on this path.
    """
    pending: dict[int, list[Frame]] = {}
    out = []
    for m in can.LogReader(str(path)):
        if m.is_error_frame or not m.is_extended_id or not m.data:
            continue
        tail = m.data[-1]
        f = Frame(m.arbitration_id, bytes(m.data), ts_monotonic=m.timestamp)
        if tail & 0x80:
            pending[m.arbitration_id] = [f]
        elif m.arbitration_id in pending:
            pending[m.arbitration_id].append(f)
        else:
            continue
        if tail & 0x40:
            tr = Transfer()
            tr.from_frames(pending.pop(m.arbitration_id))
            out.append((m.timestamp, tr))
    return out


def array_commands(path: Path) -> list[tuple[float, Transfer]]:
    return [(t, tr) for t, tr in transfers(path) if tr.data_type_id == codec.ARRAY_COMMAND_DTID]


def statuses(path: Path) -> list[tuple[float, Transfer]]:
    return [(t, tr) for t, tr in transfers(path) if tr.data_type_id == codec.STATUS_DTID]


def health(run_dir: Path) -> list[dict]:
    return [e for e in events(run_dir) if e["event"] == "servo_health"]


def row_at(st: dict, t: float) -> int:
    return int(np.argmin(np.abs(st["t_s"] - t)))


def test_sim_drives_sends_what_we_meant_and_flies_on_the_reported_positions(tmp_path):
    summary, run_dir, _, _ = can_run(tmp_path, duration=1.5)
    assert summary["ended"] == "completed"
    st = state(run_dir)
    cap = run_dir / "can.log"
    cmds = array_commands(cap)
    # 100 Hz over 1.5 s, plus the neutral at close
    assert len(cmds) >= 150
    moved = 0
    for t, tr in cmds[:-1]:
        assert tr.source_node_id == OUR_NODE and tr.transfer_priority == 6
        assert [c.actuator_id for c in tr.payload.commands] == [0, 1, 2, 3]
        assert all(c.command_type == codec.COMMAND_TYPE_POSITION for c in tr.payload.commands)
        # sent during tick k: stamped after tick k-1 ended and before tick k's row was logged
        k = int(np.searchsorted(st["mono_s"], t))
        assert k < len(st["mono_s"]) and (k == 0 or st["mono_s"][k - 1] < t <= st["mono_s"][k])
        for i, c in enumerate(tr.payload.commands):
            # sign 1, scale 1, trim 0, travel +-12 deg: servo angle = the commanded deflection
            want = min(12.0 * DEG, max(-12.0 * DEG, st[f"cmd_{i}"][k]))
            assert c.command_value == pytest.approx(want, abs=f16(want))
            moved += abs(want) > 0.05 * DEG
    assert moved > 20  # the rate-damping FC really moved the canards
    # defl_i of every logged tick is the latest Status of that servo received by then
    sts = statuses(cap)
    assert len(sts) > 4 * 100
    for i in range(4):
        mine = [(t, tr.payload.position) for t, tr in sts if tr.source_node_id == 21 + i]
        ts = np.array([t for t, _ in mine])
        pos = np.array([p for _, p in mine])
        k_first = int(np.searchsorted(st["mono_s"], ts[0]))
        idx = np.searchsorted(ts, st["mono_s"][k_first:], side="right") - 1
        np.testing.assert_allclose(st[f"defl_{i}"][k_first:], pos[idx], rtol=0, atol=1e-12)
    assert np.all(st["measured"] == 1.0)


def test_stuck_canard_rolls_the_rocket_by_the_closed_form_and_is_logged(tmp_path):
    stuck = 3.0 * DEG
    summary, run_dir, w, _ = can_run(
        tmp_path,
        duration=5.0,
        fc=DISARMED_FC,
        extra="tracking_error_deg = 2.0",
        at=1.0,
        action=lambda s, t: s.mock.inject(0, "stuck", position=stuck),
    )
    st = state(run_dir)
    t_inj = w.t_action
    # the fault: tracking (commanded 0, measured 3 deg > 2 deg) for tracking_timeout_s = 0.3,
    # from the first Status after the injection (same tick): not before 0.3 s, and within
    # 0.3 s + one 10 ms command period
    ev = [e for e in health(run_dir) if e["kind"] == "tracking" and e["servo"] == "canards[0]"]
    assert ev, health(run_dir)
    assert t_inj + 0.3 - 1e-9 <= ev[0]["t_s"] <= t_inj + 0.3 + 0.01
    sev = [e for e in summary["can"]["health_events"] if e["kind"] == "tracking"]
    assert sev and sev[0]["t_s"] == ev[0]["t_s"]
    # hold-last keeps flying on the last measurement, the stuck fin's 3 deg
    k = row_at(st, 4.0)
    assert st["defl_0"][k] == pytest.approx(stuck, abs=f16(stuck))
    assert st["cmd_0"][k] == 0.0
    # steady roll (I_x dp/dt = 0): C_l_delta_1 delta + C_l_p p d / (2V) = 0, so
    # p = -(C_l_delta_1 delta)(2V/d)/C_l_p, with C_l_delta_1 = C_l_delta_a / 4 for the canards
    # (eq 85 for one fin of four). Checked in the coast (burnout 3.2 s), where V changes by
    # under 1 % in a roll time constant (the run agrees to 0.6 %); 3 % covers that lag.
    rocket = load_rocket(tmp_path / "canard-controlled.toml")
    d = rocket.airframe.diameter
    for t in (3.8, 4.3, 4.8):
        k = row_at(st, t)
        mach, x_cg, v = st["mach"][k], st["x_cg"][k], st["airspeed"][k]
        cl_delta_1 = fin_set_control_derivatives(rocket.airframe, 0, mach, x_cg).Cl_delta_a / 4
        cl_p = aero_derivatives(rocket.airframe, mach, x_cg).Cl_p
        p_ss = -(cl_delta_1 * st["defl_0"][k]) * (2.0 * v / d) / cl_p
        assert p_ss > 0.0  # a fin stuck positive rolls the rocket positive
        assert st["p"][k] == pytest.approx(p_ss, rel=0.03)


def test_fc_drives_follows_a_third_party_commander_and_sends_nothing(tmp_path):
    goal = (4.0 * DEG, -2.0 * DEG, 1.0 * DEG, -3.0 * DEG)
    other = {}

    def commander(servos, t):
        # another node (50) sending ArrayCommand at 100 Hz of run time, on its own handle
        if "bus" not in other:
            other["bus"] = can.Bus(interface="virtual", channel=servos.config.channel)
            other["tids"] = codec.TransferIds()
            other["next"] = 0.0
        if t + 1e-9 < other["next"]:
            return
        other["next"] += 0.01
        cmds = [
            codec.ActuatorCommand(i, codec.COMMAND_TYPE_POSITION, g) for i, g in enumerate(goal)
        ]
        tid = other["tids"].next(codec.ARRAY_COMMAND_DTID)
        for m in codec.encode_array_command(cmds, 50, tid):
            other["bus"].send(m)

    try:
        summary, run_dir, _, _ = can_run(tmp_path, mode="fc-drives", duration=1.5, each=commander)
    finally:
        if "bus" in other:
            other["bus"].shutdown()
    assert summary["ended"] == "completed"
    st = state(run_dir)
    cap = run_dir / "can.log"
    senders = {tr.source_node_id for _, tr in array_commands(cap)}
    assert senders == {50}  # we listened only
    kinds = [(e["kind"], e["detail"]) for e in summary["can"]["health_events"]]
    assert ("commander", "node 50 drives [0, 1, 2, 3]") in kinds
    k = row_at(st, 1.4)
    for i, g in enumerate(goal):
        # the [servo] model settles (12 Hz, 0.7) within a few tenths of a second; its
        # deadband (0.1 deg) and backlash (0.2 deg) bound the steady error
        assert st[f"defl_{i}"][k] == pytest.approx(g, abs=0.35 * DEG)
    sts = [(t, tr.payload.position) for t, tr in statuses(cap) if tr.source_node_id == 21]
    last = [p for t, p in sts if t <= st["mono_s"][k]][-1]
    assert st["defl_0"][k] == last  # flown on the reported position
    assert np.all(st["measured"] == 1.0)


def test_silent_servo_hold_last_holds_the_last_measurement(tmp_path):
    summary, run_dir, w, _ = can_run(
        tmp_path, duration=1.6, at=0.8, action=lambda s, t: s.mock.inject(0, "silent")
    )
    st = state(run_dir)
    ev = [e for e in health(run_dir) if e["kind"] == "feedback-stale"]
    # the last Status came at most 10 ms before the injection; stale 0.1 s after it
    assert ev and w.t_action < ev[0]["t_s"] <= w.t_action + 0.1 + 0.001
    after = st["t_s"] >= ev[0]["t_s"]
    held = st["defl_0"][after]
    assert np.all(held == held[0])
    assert np.ptp(st["cmd_0"][after]) > 0.05 * DEG  # while the commands kept changing
    assert summary["can"]["faulted"] == [True, False, False, False]
    assert any(e["kind"] == "policy" and "hold-last" in e["detail"] for e in health(run_dir))


def test_silent_servo_model_flies_the_commands_through_the_servo_model(tmp_path):
    summary, run_dir, w, _ = can_run(
        tmp_path,
        on_fault="model",
        duration=1.6,
        at=0.8,
        action=lambda s, t: s.mock.inject(0, "silent"),
    )
    st = state(run_dir)
    ev = [e for e in health(run_dir) if e["kind"] == "feedback-stale"]
    assert ev and w.t_action < ev[0]["t_s"] <= w.t_action + 0.1 + 0.001
    after = np.nonzero(st["t_s"] >= ev[0]["t_s"] + 0.2)[0]
    # the model follows the commands with the [servo] lag (12 Hz, 0.7: ~20 ms): it moves
    # with them and stays within their recent range, not frozen
    assert np.ptp(st["defl_0"][after]) > 0.5 * np.ptp(st["cmd_0"][after]) > 0.0
    lag = 40  # ticks
    for k in after[::50]:
        window = st["cmd_0"][k - lag : k + 1]
        assert window.min() - 0.3 * DEG <= st["defl_0"][k] <= window.max() + 0.3 * DEG
    assert any(e["kind"] == "policy" and "model" in e["detail"] for e in health(run_dir))


def test_offline_servo_abort_ends_the_run_cleanly_with_neutral_sent(tmp_path):
    summary, run_dir, w, abort = can_run(
        tmp_path,
        on_fault="abort",
        duration=3.0,
        at=0.8,
        action=lambda s, t: s.mock.inject(2, "offline"),
    )
    assert abort is not None and abort.exit_code != 0
    assert "canards[2]" in str(abort) and "feedback-stale" in str(abort)
    assert summary["ended"].startswith("error: ServoAbort")
    ev = [e for e in summary["can"]["health_events"] if e["kind"] == "feedback-stale"]
    assert w.t_action < ev[0]["t_s"] <= w.t_action + 0.1 + 0.001
    st = state(run_dir)
    assert st["t_s"][-1] < ev[0]["t_s"] + 0.01  # it stopped there
    cmds = array_commands(run_dir / "can.log")
    t_last, last = cmds[-1]
    assert t_last >= ev[0]["t_s"]
    assert [c.command_value for c in last.payload.commands] == [0.0] * 4


def test_error_frame_burst_is_logged_with_its_time_and_the_flight_goes_on(tmp_path):
    summary, run_dir, w, _ = can_run(
        tmp_path, duration=1.0, at=0.5, action=lambda s, t: s.mock.error_burst(7)
    )
    assert summary["ended"] == "completed"
    assert summary["can"]["error_frames"] == 7
    ev = [e for e in health(run_dir) if e["kind"] == "error-frames"]
    # sent before this tick's poll: seen in the same tick
    assert len(ev) == 1 and ev[0]["t_s"] == pytest.approx(w.t_action, abs=1e-9)
    assert summary["can"]["faulted"] == [False] * 4

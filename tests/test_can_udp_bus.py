"""links.can.udp_bus against python-can's own udp_multicast bus, through real sockets.

Both run inside a network namespace this test makes (loopback alone, multicast routed
to it; never the host's network), in a child process that prints what each side got.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.hil_helpers import make_multicast_netns

ROOT = Path(__file__).resolve().parent.parent
GROUP = "239.74.163.9"


def _frames(bus, n_max=100, timeout=0.3):
    import time

    out, end = [], time.monotonic() + timeout
    while len(out) < n_max and time.monotonic() < end:
        m = bus.recv(timeout=0.02)
        if m is not None:
            out.append(m)
    return out


MARK = 0x1FFFFFFF  # a frame sent last as a barrier: when a bus has it, it has the rest


def _until_mark(bus, timeout=10.0) -> list:
    """The frames ``bus`` reads up to the marker (left out); the deadline is a timeout only."""
    import time

    out, end = [], time.monotonic() + timeout
    while time.monotonic() < end:
        m = bus.recv(timeout=0.05)
        if m is not None and m.arbitration_id == MARK:
            return out
        if m is not None:
            out.append(m)
    raise TimeoutError("the marker frame never came")


def _fields(m) -> list:
    return [
        m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.is_error_frame, m.dlc,
        bytes(m.data).hex(), m.is_fd, m.bitrate_switch, m.error_state_indicator, m.is_rx,
    ]  # fmt: skip


def _peer() -> dict:
    """Inside the namespace: ours and python-can's bus on one group, frames both ways."""
    import time

    import can

    from links.can.bus import drain
    from links.can.udp_bus import UdpMulticastBus

    ours = UdpMulticastBus(GROUP)
    no_fd = UdpMulticastBus(GROUP, fd=False)
    theirs = can.Bus(interface="udp_multicast", channel=GROUP)
    out: dict = {}
    try:
        sent = [
            can.Message(arbitration_id=0x060A0A0A + k, data=bytes([k, 1, 2, 0xC0 | k]))
            for k in range(3)
        ]
        mark = can.Message(arbitration_id=MARK, data=b"")
        for m in sent:
            ours.send(m)
        ours.send(mark)
        out["sent"] = [_fields(m) for m in sent]
        out["theirs_got"] = [_fields(m) for m in _until_mark(theirs)]
        out["no_fd_got"] = [_fields(m) for m in _until_mark(no_fd)]  # ours, another bus
        # the marker reached both other buses, so whatever reached ours is waiting on it:
        # our own frames, the marker among them, are not handed back
        out["ours_got_own"] = [_fields(m) for m in drain(ours, 100)]
        burst = [
            can.Message(arbitration_id=0x0103F315, data=bytes([k % 256] * 8)) for k in range(50)
        ]
        burst.append(can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\x01"))
        burst.append(can.Message(arbitration_id=0x55, is_fd=True, data=bytes(range(12))))
        for m in burst:
            theirs.send(m)
        theirs.send(mark)
        out["burst"] = [_fields(m) for m in burst]
        out["no_fd_got_burst"] = [_fields(m) for m in _until_mark(no_fd)]
        got = drain(ours, 5000)  # all waiting on it by now (the barrier above): one batch
        assert got and got[-1].arbitration_id == MARK, "the burst was not all waiting"
        got = got[:-1]
        out["ours_got"] = [_fields(m) for m in got]
        out["stamps_ok"] = all(abs(m.timestamp - time.time()) < 5.0 for m in got)
        t0 = time.monotonic()
        out["recv_empty"] = ours.recv(timeout=0.1) is None
        out["recv_waited_s"] = time.monotonic() - t0
        theirs.send(sent[0])
        m = ours.recv(timeout=1.0)
        out["recv_one"] = None if m is None else _fields(m)
    finally:
        for b in (ours, no_fd, theirs):
            b.shutdown()
    return out


@pytest.fixture(scope="module")
def peer() -> dict:
    name, why = make_multicast_netns()
    if name is None:
        pytest.skip(f"cannot make a network namespace here: {why}")
    try:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        done = subprocess.run(
            ["ip", "netns", "exec", name, sys.executable, __file__],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
    finally:
        subprocess.run(["ip", "netns", "del", name], check=False)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def _as_received(fields: list) -> list:
    return fields[:-1] + [True]  # a frame read off the bus is marked received


def test_python_can_reads_what_we_send_field_for_field(peer):
    assert peer["theirs_got"] == [_as_received(f) for f in peer["sent"]]


def test_our_own_frames_are_not_handed_back_to_us_but_reach_our_other_bus(peer):
    assert peer["ours_got_own"] == []
    assert peer["no_fd_got"] == [_as_received(f) for f in peer["sent"]]


def test_we_read_python_cans_frames_in_one_batch_in_order(peer):
    want = [_as_received(f) for f in peer["burst"]]
    assert peer["ours_got"] == want
    assert peer["stamps_ok"]
    # a bus without CAN FD leaves the FD frame out (python-can's rule)
    assert peer["no_fd_got_burst"] == [f for f in want if not f[6]]


def test_recv_waits_for_a_frame_and_times_out_empty(peer):
    assert peer["recv_empty"] and peer["recv_waited_s"] >= 0.09
    assert peer["recv_one"] == _as_received(peer["sent"][0])


if __name__ == "__main__":
    json.dump(_peer(), sys.stdout)

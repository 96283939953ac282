"""CAN capture: a run's frames in a candump .log / BLF, read back and replayed."""

from __future__ import annotations

import subprocess
import sys

import can
import pytest

from links.can import codec
from links.can.capture import BusCapture, read_capture


def _frames():
    cmds = [codec.ActuatorCommand(a, codec.COMMAND_TYPE_POSITION, 0.1 * a) for a in range(4)]
    return codec.encode_array_command(cmds, 100, 5) + codec.encode_status(2, 0.2, 21, 1)


@pytest.mark.parametrize("suffix", [".log", ".blf"])
def test_capture_reads_back_with_run_time_stamps(tmp_path, suffix):
    path = tmp_path / f"run{suffix}"
    t = [12.5]
    frames = _frames()
    with BusCapture(path, lambda: t[0]) as cap:
        for k, m in enumerate(frames):
            t[0] = 12.5 + 0.001 * k
            cap.record(m, is_rx=k >= 3)
        epoch = cap.epoch
    back = read_capture(path)
    assert len(back) == len(frames)
    for k, (a, b) in enumerate(zip(frames, back, strict=True)):
        assert b.arbitration_id == a.arbitration_id and b.is_extended_id
        assert bytes(b.data) == bytes(a.data)
        # BLF keeps calendar time: the run time base is offset by the capture's epoch
        assert b.timestamp - epoch == pytest.approx(12.5 + 0.001 * k, abs=1e-5)
    # the capture decodes back to the ArrayCommand and the Status
    dec = codec.Decoder()
    out = [d for d in (dec.feed(m) for m in back) if d is not None]
    assert isinstance(out[0], codec.ArrayCommandMsg) and len(out[0].commands) == 4
    assert isinstance(out[1], codec.ActuatorStatus) and out[1].actuator_id == 2


def test_capture_replays_onto_a_virtual_bus(tmp_path):
    path = tmp_path / "run.log"
    with BusCapture(path, lambda: 0.0) as cap:
        for m in _frames():
            cap.record(m)
    tx = can.Bus(interface="virtual", channel="capture_replay")
    rx = can.Bus(interface="virtual", channel="capture_replay")
    try:
        for m in can.MessageSync(can.LogReader(str(path)), timestamps=False):
            tx.send(m)
        dec = codec.Decoder()
        got = []
        while (m := rx.recv(timeout=0.0)) is not None:
            d = dec.feed(m)
            if d is not None:
                got.append(d)
    finally:
        tx.shutdown()
        rx.shutdown()
    assert [type(d) for d in got] == [codec.ArrayCommandMsg, codec.ActuatorStatus]
    assert got[0].source_node == 100 and got[1].source_node == 21


def test_can_player_accepts_the_capture(tmp_path):
    path = tmp_path / "run.log"
    with BusCapture(path, lambda: 1.0) as cap:
        for m in _frames():
            cap.record(m)
    r = subprocess.run(
        [sys.executable, "-m", "can.player", "-i", "virtual", "-c", "player_test", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_each_record_keeps_its_own_frame_kind(tmp_path, suffix):
    # one scratch message carries every record to the writer: nothing of one frame (its
    # ID kind, error flag, length) may leak into the next
    path = tmp_path / f"kinds{suffix}"
    frames = [
        can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False),
        can.Message(is_error_frame=True, arbitration_id=0, dlc=0, is_extended_id=False),
        can.Message(arbitration_id=0x1ABCDE01, data=bytes(range(8)), is_extended_id=True),
    ]
    with BusCapture(path, lambda: 1.0) as cap:
        for m in frames:
            cap.record(m)
    back = read_capture(path)
    # (the text formats read an error frame back with an extended ID, whatever it had)
    assert [(b.arbitration_id if not b.is_error_frame else 0,
             b.is_extended_id if not b.is_error_frame else None,
             b.is_error_frame, bytes(b.data)) for b in back] == [
        (0x123, False, False, b"\x01\x02"), (0, None, True, b""),
        (0x1ABCDE01, True, False, bytes(range(8))),
    ]  # fmt: skip


@pytest.mark.parametrize("suffix", [".log", ".csv"])
def test_a_deferred_capture_writes_the_same_file(tmp_path, suffix):
    # the same records, one capture writing each at once, one keeping them for
    # write_pending (after a real-time tick): the files are byte for byte the same, and
    # the frames handed over may change after record (a reused frame) without showing
    frames = _frames() + [can.Message(is_error_frame=True, arbitration_id=0, dlc=0)]
    t = [3.0]
    paths = (tmp_path / f"now{suffix}", tmp_path / f"later{suffix}")
    now, later = BusCapture(paths[0], lambda: t[0]), BusCapture(paths[1], lambda: t[0])
    later.defer = True
    for k, m in enumerate(frames):
        t[0] = 3.0 + 0.0007 * k
        now.record(m, is_rx=k % 2 == 0)
        later.record(m, is_rx=k % 2 == 0)
        if k == 3:
            later.write_pending()
    frames[-2].data = bytearray(8)  # after record: not what was captured
    later.record(frames[0], is_rx=False, t=9.5)
    now.record(frames[0], is_rx=False, t=9.5)
    now.close()
    later.close()  # writes what is still kept
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert len(read_capture(paths[1])) == len(frames) + 1

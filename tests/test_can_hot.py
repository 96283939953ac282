"""The hand-packed DroneCAN transfers (links.can.hot, through links.can.codec) held against
dronecan's own encoder and decoder, byte for byte, and through a python-can virtual bus."""

from __future__ import annotations

import itertools
import math
import random
import struct

import can
import numpy as np
import pytest
from dronecan import TYPENAMES, uavcan
from dronecan.transport import Frame, Transfer, TransferError, TransferManager
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from links.can import codec, hot

FAST = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
_chan = itertools.count()

# the edges: zeros, infinities, NaN (both signs), the largest float16 and past it, where
# it would round to inf, the subnormals and half the smallest, float16 ties, out of range
EDGES = [
    0.0, -0.0, math.inf, -math.inf, math.nan, -math.nan, 65504.0, -65504.0, 65519.0,
    65520.0, 1e9, -1e300, 2.0**-24, -(2.0**-24), 2.0**-25, 3 * 2.0**-26, 2.0**-26,
    6.097555160522461e-05, 6.103515625e-05, 1e-40, 0.4, -0.1234, 0.2618, 1.0 + 2.0**-11,
    -(1.0 + 3 * 2.0**-11), 2049.0, 4095.0, 0.29211425781250,
]  # fmt: skip
value = st.one_of(
    st.sampled_from(EDGES),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1.0, 1.0),
    st.floats(width=16),
    # exact float16 ties: the middle of two neighbours
    st.integers(0, 0x7BFE).map(
        lambda h: (struct.unpack("<e", struct.pack("<H", h))[0]
                   + struct.unpack("<e", struct.pack("<H", h + 1))[0]) / 2
    ),
)  # fmt: skip


def _frames(tr: Transfer) -> list[tuple[int, bytes]]:
    return [(f.message_id, bytes(f.bytes)) for f in tr.to_frames()]


def _ours(msgs) -> list[tuple[int, bytes]]:
    return [(m.arbitration_id, bytes(m.data)) for m in msgs]


def dronecan_status(act, pos, force, speed, power, src, tid, prio):
    msg = uavcan.equipment.actuator.Status(
        actuator_id=act, position=pos, force=force, speed=speed, power_rating_pct=power
    )
    return _frames(Transfer(transfer_id=tid, source_node_id=src, payload=msg,
                            transfer_priority=prio))  # fmt: skip


def dronecan_array(cmds, src, tid, prio):
    msg = uavcan.equipment.actuator.ArrayCommand()
    for a, t, v in cmds:
        msg.commands.append(
            uavcan.equipment.actuator.Command(actuator_id=a, command_type=t, command_value=v)
        )
    return _frames(Transfer(transfer_id=tid, source_node_id=src, payload=msg,
                            transfer_priority=prio))  # fmt: skip


def test_the_crc_seeds_are_dronecans():
    for name, dtid in (
        ("uavcan.equipment.actuator.ArrayCommand", hot.ARRAY_COMMAND_DTID),
        ("uavcan.equipment.actuator.Status", hot.STATUS_DTID),
        ("uavcan.protocol.NodeStatus", hot.NODE_STATUS_DTID),
    ):
        t = TYPENAMES[name]
        assert t.default_dtid == dtid
        assert hot.BASE_CRC[dtid] == t.base_crc


def test_edge_values_pack_as_dronecan_packs_them():
    for pos, force, speed in itertools.product(EDGES, repeat=3):
        if random.Random(hash((pos, force, speed))).random() > 0.05:
            continue  # a sample of the 22,000 triples, the same one every run
        ours = codec.encode_status(7, pos, 21, 5, force=force, speed=speed, power_rating_pct=99)
        assert _ours(ours) == dronecan_status(7, pos, force, speed, 99, 21, 5, 6), (pos, force)
    for v in EDGES:
        cmd = [codec.ActuatorCommand(3, codec.COMMAND_TYPE_POSITION, v)]
        assert _ours(codec.encode_array_command(cmd, 100, 9)) == dronecan_array(
            [(3, 1, v)], 100, 9, 6
        ), v


def test_ties_round_away_from_zero_as_dronecan_does():
    # 1 + 2^-11 is halfway between 1 and 1 + 2^-10: dronecan sends the larger, where
    # IEEE's ties-to-even (numpy, struct's e) would send 1.0
    assert float(np.float16(1.0 + 2.0**-11)) == 1.0
    assert hot.float16_value(1.0 + 2.0**-11) == 1.0 + 2.0**-10
    assert hot.float16_value(-(1.0 + 2.0**-11)) == -(1.0 + 2.0**-10)
    # not a tie: the nearest, below and above the middle
    assert hot.float16_value(1.0 + 2.0**-11 - 2.0**-20) == 1.0
    # half the smallest subnormal rounds up to it; a quarter to zero
    assert hot.float16_value(2.0**-25) == 2.0**-24 and hot.float16_value(2.0**-26) == 0.0
    # saturated, not infinite: inf and 1e9 go out as the largest float16
    assert hot.float16_value(math.inf) == 65504.0 and hot.float16_value(-1e9) == -65504.0
    assert hot.f16_bytes(math.nan) == b"\xff\x7f" and hot.f16_bytes(-math.nan) == b"\xff\xff"
    assert math.copysign(1.0, hot.float16_value(-0.0)) == -1.0


@FAST
@given(
    st.integers(-5, 300), value, value, value, st.integers(-3, 200),
    st.integers(1, 127), st.integers(0, 31), st.integers(0, 31),
)  # fmt: skip
def test_status_bytes_equal_dronecans(act, pos, force, speed, power, src, tid, prio):
    ours = codec.encode_status(act, pos, src, tid, force, speed, power, prio)
    assert _ours(ours) == dronecan_status(act, pos, force, speed, power, src, tid, prio)


@FAST
@given(
    st.lists(st.tuples(st.integers(-2, 260), st.integers(0, 4), value), min_size=1, max_size=15),
    st.integers(1, 127), st.integers(0, 31), st.integers(0, 31),
)  # fmt: skip
def test_array_command_bytes_equal_dronecans(cmds, src, tid, prio):
    ours = codec.encode_array_command([codec.ActuatorCommand(*c) for c in cmds], src, tid, prio)
    assert _ours(ours) == dronecan_array(cmds, src, tid, prio)
    # the reused frames of a pool carry the same bytes
    pool = codec.FramePool()
    for _ in range(2):
        again = codec.encode_array_command(
            [codec.ActuatorCommand(*c) for c in cmds], src, tid, prio, pool=pool
        )
        assert _ours(again) == _ours(ours)


@FAST
@given(
    st.integers(-1, 2**33), st.integers(-1, 5), st.integers(-1, 9), st.integers(-1, 2**17),
    st.integers(1, 127), st.integers(0, 31),
)  # fmt: skip
def test_node_status_bytes_equal_dronecans(uptime, health, mode, vendor, src, tid):
    msg = uavcan.protocol.NodeStatus(
        uptime_sec=int(uptime) & 0xFFFFFFFF, health=health, mode=mode, sub_mode=0,
        vendor_specific_status_code=vendor & 0xFFFF,
    )  # fmt: skip
    theirs = _frames(Transfer(transfer_id=tid, source_node_id=src, payload=msg,
                              transfer_priority=codec.NODE_STATUS_PRIORITY))  # fmt: skip
    assert _ours(codec.encode_node_status(uptime, health, mode, src, tid, vendor)) == theirs


# ---- decoding against dronecan's -------------------------------------------------------


class DronecanDecoder:
    """dronecan's TransferManager and Transfer.from_frames, read as our Decoder reads: the
    reference the hand decoder is held to. A hot transfer whose payload is short of its
    type's fields (dronecan then hands back None fields) is marked 'refused'."""

    def __init__(self) -> None:
        self.tm = TransferManager()

    def feed(self, msg: can.Message):
        if msg.is_error_frame or not msg.is_extended_id or not msg.data or msg.is_remote_frame:
            return None
        frames = self.tm.receive_frame(Frame(msg.arbitration_id, bytes(msg.data)))
        if frames is None:
            return None
        tr = Transfer()
        try:
            tr.from_frames(frames)
        except (TransferError, ValueError, IndexError, KeyError, TypeError):
            return "refused"
        if tr.service_not_message:
            return ("other", tr.source_node_id, tr.transfer_id, tr.data_type_id, True)
        p, src, tid = tr.payload, tr.source_node_id, tr.transfer_id
        n = sum(len(f.bytes) - 1 for f in frames) - (2 if len(frames) > 1 else 0)
        if tr.data_type_id == codec.STATUS_DTID:
            if n < 8:
                return "refused"
            return ("status", src, tid, p.actuator_id, p.position, p.force, p.speed,
                    p.power_rating_pct)  # fmt: skip
        if tr.data_type_id == codec.NODE_STATUS_DTID:
            if n < 7:
                return "refused"
            return ("node", src, tid, p.uptime_sec, p.health, p.mode,
                    p.vendor_specific_status_code)  # fmt: skip
        if tr.data_type_id == codec.ARRAY_COMMAND_DTID:
            if n % 4 or n > 60:
                return "refused"
            cmds = tuple((c.actuator_id, c.command_type, c.command_value) for c in p.commands)
            return ("array", src, tid, tr.transfer_priority, cmds)
        return ("other", src, tid, tr.data_type_id, False)


def _as_tuple(d):
    if d is None:
        return None
    if isinstance(d, codec.ActuatorStatus):
        return ("status", d.source_node, d.transfer_id, d.actuator_id, d.position, d.force,
                d.speed, d.power_rating_pct)  # fmt: skip
    if isinstance(d, codec.NodeStatusMsg):
        return ("node", d.source_node, d.transfer_id, d.uptime_sec, d.health, d.mode,
                d.vendor_code)  # fmt: skip
    if isinstance(d, codec.ArrayCommandMsg):
        cmds = tuple((c.actuator_id, c.command_type, c.value) for c in d.commands)
        return ("array", d.source_node, d.transfer_id, d.priority, cmds)
    return ("other", d.source_node, d.transfer_id, d.data_type_id, d.service)


def _same(a, b) -> bool:
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    return a == b


# DroneCAN-shaped frames of the hot types (and now and then another), a few nodes and
# transfer IDs so that frames of one transfer meet, tails that often open and close it
hot_frame = st.builds(
    lambda prio, dtid, src, payload, tail: can.Message(
        arbitration_id=(prio << 24) | (dtid << 8) | src,
        data=payload + bytes([tail]),
        is_extended_id=True,
    ),
    st.sampled_from([6, 6, 6, 20]),
    st.sampled_from([codec.STATUS_DTID, codec.ARRAY_COMMAND_DTID, codec.NODE_STATUS_DTID, 1]),
    st.sampled_from([21, 22, 100]),
    st.binary(max_size=7),
    st.one_of(
        st.integers(0, 3).map(lambda t: 0xC0 | t),
        st.integers(0, 3).map(lambda t: 0x80 | t),
        st.sampled_from([0x00, 0x20, 0x40, 0x60, 0x01, 0x21, 0x41, 0x61]),
        st.integers(0, 255),
    ),
)


def _valid_transfer(kind, values, src, tid):
    if kind == "status":
        return codec.encode_status(1, values[0], src, tid, values[1], values[2], 50)
    cmds = [codec.ActuatorCommand(i, 1, v) for i, v in enumerate(values)]
    return codec.encode_array_command(cmds, src, tid)


valid = st.builds(
    _valid_transfer,
    st.sampled_from(["status", "array"]),
    st.lists(value, min_size=3, max_size=15),
    st.sampled_from([21, 22, 100]),
    st.integers(0, 3),
)


@FAST
@given(st.lists(st.one_of(hot_frame.map(lambda m: [m]), valid), max_size=30))
def test_hand_decoder_takes_and_refuses_what_dronecan_does(chunks):
    ours, ref = codec.Decoder(), DronecanDecoder()
    for m in (m for chunk in chunks for m in chunk):
        bad = ours.bad_transfers
        got, want = ours.feed(m), ref.feed(m)
        if want == "refused":
            assert got is None and ours.bad_transfers == bad + 1
        else:
            assert _same(_as_tuple(got), want), (got, want)
            assert ours.bad_transfers == bad


def test_through_a_virtual_bus_both_ways():
    ch = f"can_hot_{next(_chan)}"
    a = can.Bus(interface="virtual", channel=ch)
    b = can.Bus(interface="virtual", channel=ch)
    try:
        rng = random.Random(7)
        ours, ref = codec.Decoder(), DronecanDecoder()
        for tid in range(64):
            vals = [rng.choice(EDGES) if rng.random() < 0.3 else rng.uniform(-0.5, 0.5)
                    for _ in range(4)]  # fmt: skip
            # ours out, dronecan's decoder in
            for m in codec.encode_array_command(
                [codec.ActuatorCommand(i, 1, v) for i, v in enumerate(vals)], 100, tid
            ):
                a.send(m)
            got = [ref.feed(b.recv(1.0)) for _ in range(3)][-1]
            want = tuple((i, 1, hot.float16_value(v)) for i, v in enumerate(vals))
            assert got[0] == "array" and _same(got[4], want)
            # dronecan's frames out, ours in
            for aid, data in dronecan_status(tid % 8, vals[0], vals[1], vals[2], 42, 21, tid, 6):
                a.send(can.Message(arbitration_id=aid, data=data, is_extended_id=True))
            d = [ours.feed(b.recv(1.0)) for _ in range(2)][-1]
            assert isinstance(d, codec.ActuatorStatus) and d.transfer_id == tid & 0x1F
            assert _same(
                (d.position, d.force, d.speed), tuple(hot.float16_value(v) for v in vals[:3])
            )
            assert d.power_rating_pct == 42 and d.actuator_id == tid % 8
    finally:
        a.shutdown()
        b.shutdown()


def test_open_transfers_and_their_length_are_bounded():
    r = hot.Reassembler()
    # a hostile node opens transfers and never ends them: the oldest are forgotten
    for src in range(1, 128):
        for tid in range(4):
            r.feed((6 << 24) | (1011 << 8) | src, bytes(7) + bytes([0x80 | tid]))
    assert len(r._open) <= hot.MAX_OPEN_TRANSFERS
    # a transfer that never ends is dropped and counted once it passes the longest
    aid = (6 << 24) | (1010 << 8) | 5
    r.feed(aid, bytes(7) + bytes([0x80]))
    toggle = 0x20
    for _ in range(20):
        r.feed(aid, bytes(7) + bytes([toggle]))
        toggle ^= 0x20
    assert r.bad == 1
    assert (aid | 0) not in r._open


def test_short_or_ragged_payloads_are_refused_and_counted():
    dec = codec.Decoder()
    for dtid, payload in (
        (codec.STATUS_DTID, bytes(7)),
        (codec.NODE_STATUS_DTID, bytes(6)),
        (codec.ARRAY_COMMAND_DTID, bytes(5)),
    ):
        m = can.Message(arbitration_id=(6 << 24) | (dtid << 8) | 21,
                        data=payload + b"\xc0", is_extended_id=True)  # fmt: skip
        assert dec.feed(m) is None
    assert dec.bad_transfers == 3
    # sixteen commands: one more than the type holds
    payload = b"".join(struct.pack("<BBe", i, 1, 0.0) for i in range(16))
    datas = hot.frame_datas(payload, codec.ARRAY_COMMAND_DTID, 0)
    out = [
        dec.feed(
            can.Message(arbitration_id=hot.message_id(1010, 9, 6), data=d, is_extended_id=True)
        )
        for d in datas
    ]
    assert out[-1] is None and dec.bad_transfers == 4


@pytest.mark.parametrize("n", [1, 2, 4, 15])
def test_frame_counts_and_tails(n):
    # 4 bytes a command and a 2-byte CRC past one frame, 7 payload bytes a frame
    msgs = codec.encode_array_command([codec.ActuatorCommand(i, 1, 0.1) for i in range(n)], 9, 3)
    size = 4 * n + (2 if 4 * n > 7 else 0)
    assert len(msgs) == -(-size // 7)
    tails = [m.data[-1] for m in msgs]
    assert tails[0] & 0x80 and tails[-1] & 0x40 and all(t & 0x1F == 3 for t in tails)
    assert [bool(t & 0x20) for t in tails] == [k % 2 == 1 for k in range(len(tails))]

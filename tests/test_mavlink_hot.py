"""The hand-packed lockstep messages (links.mavlink.hot) are pymavlink's bytes and fields.

Every frame packed here is compared byte for byte with pymavlink's ``pack`` of the same
message, and decoded by pymavlink's own parser to the same fields; every frame decoded
here is compared with pymavlink's ``decode``. Then the same through a real TCP socket:
what ``MavlinkLink.send_sensors`` puts on the wire is what the generic encoder made.
"""

import math
import socket
import struct

from hypothesis import given, settings
from hypothesis import strategies as st

from dynamics.samples import BaroSample, DiffPressureSample, ImuSample, MagSample
from links.mavlink import encode
from links.mavlink.counters import FieldClamps
from links.mavlink.hot import (
    HotMessage,
    decode_hot,
    finite_float32,
    pack_hil_actuator_controls,
    pack_hil_sensor,
    split_hot,
)
from links.mavlink.link import MavlinkLink
from links.mavlink.wire import mavlink, new_codec

F32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
SEQ = st.integers(0, 255)
ID8 = st.integers(1, 255)


def _codec(seq, sysid, compid):
    mav = new_codec(sysid, compid)
    mav.seq = seq
    return mav


def _parse_one(buf: bytes):
    msgs = new_codec(0, 0).parse_buffer(buf)
    assert msgs is not None and len(msgs) == 1
    return msgs[0]


@settings(max_examples=150, deadline=None)
@given(
    seq=SEQ,
    sysid=ID8,
    compid=ID8,
    time_usec=st.integers(0, 2**64 - 1),
    values=st.lists(F32 | st.just(0.0), min_size=13, max_size=13),
    fields=st.integers(0, 2**32 - 1) | st.sampled_from([0, 0x1FFF, 0x7, 0x1A00]),
    sensor_id=st.integers(0, 255) | st.just(0),
)
def test_hil_sensor_is_pymavlinks_frame(seq, sysid, compid, time_usec, values, fields, sensor_id):
    ours = pack_hil_sensor(seq, sysid, compid, time_usec, values, fields, sensor_id)
    ref = mavlink.MAVLink_hil_sensor_message(time_usec, *values, fields, sensor_id)
    assert ours == ref.pack(_codec(seq, sysid, compid))
    m = _parse_one(ours)
    assert m.get_type() == "HIL_SENSOR"
    assert (m.time_usec, m.fields_updated, m.id) == (time_usec, fields, sensor_id)
    got = [m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro, m.xmag, m.ymag, m.zmag]
    got += [m.abs_pressure, m.diff_pressure, m.pressure_alt, m.temperature]
    assert got == values  # float32 values survive the wire exactly
    assert (m.get_seq(), m.get_srcSystem(), m.get_srcComponent()) == (seq, sysid, compid)


def test_an_all_zero_payload_is_cut_to_one_byte_as_pymavlink_does():
    ours = pack_hil_sensor(7, 1, 220, 0, [0.0] * 13, 0, 0)
    assert ours[1] == 1  # payload length: MAVLink 2 drops trailing zeros, keeps one byte
    ref = mavlink.MAVLink_hil_sensor_message(0, *([0.0] * 13), 0, 0).pack(_codec(7, 1, 220))
    assert ours == ref


@settings(max_examples=150, deadline=None)
@given(
    seq=SEQ,
    sysid=ID8,
    compid=ID8,
    time_usec=st.integers(0, 2**64 - 1),
    controls=st.lists(F32 | st.just(0.0), min_size=16, max_size=16),
    mode=st.integers(0, 255),
    flags=st.integers(0, 2**64 - 1) | st.sampled_from([0, 1]),
)
def test_hil_actuator_controls_is_pymavlinks_frame(
    seq, sysid, compid, time_usec, controls, mode, flags
):
    ours = pack_hil_actuator_controls(seq, sysid, compid, time_usec, controls, mode, flags)
    ref = mavlink.MAVLink_hil_actuator_controls_message(time_usec, controls, mode, flags)
    assert ours == ref.pack(_codec(seq, sysid, compid))
    m = _parse_one(ours)
    assert (m.time_usec, m.controls, m.mode, m.flags) == (time_usec, controls, mode, flags)


def _same_fields(hot: HotMessage, ref) -> None:
    assert hot.get_msgId() == ref.get_msgId()
    assert hot.get_type() == ref.get_type()
    assert bytes(hot.get_msgbuf()) == bytes(ref.get_msgbuf())
    assert hot.get_srcSystem() == ref.get_srcSystem()
    assert hot.get_srcComponent() == ref.get_srcComponent()
    assert hot.get_seq() == ref.get_seq()
    for name in ref.get_fieldnames():
        assert getattr(hot, name) == getattr(ref, name), name


@settings(max_examples=100, deadline=None)
@given(
    seq=SEQ,
    time_usec=st.integers(0, 2**64 - 1),
    controls=st.lists(F32 | st.just(0.0), min_size=16, max_size=16),
    mode=st.integers(0, 255),
    flags=st.integers(0, 2**64 - 1),
    values=st.lists(F32 | st.just(0.0), min_size=13, max_size=13),
)
def test_decode_hot_gives_pymavlinks_message(seq, time_usec, controls, mode, flags, values):
    codec = new_codec(0, 0)
    frames = [
        mavlink.MAVLink_hil_actuator_controls_message(time_usec, controls, mode, flags).pack(
            _codec(seq, 1, 1)
        ),
        mavlink.MAVLink_hil_sensor_message(time_usec, *values, flags & 0xFFFFFFFF, mode).pack(
            _codec(seq, 3, 200)
        ),
    ]
    for frame in frames:
        hot = decode_hot(frame)
        assert hot is not None
        _same_fields(hot, codec.decode(bytearray(frame)))
        # and split off the front of a stream that goes on
        got = split_hot(frame + b"\xfd\x01")
        assert got is not None and got[1] == len(frame)
        _same_fields(got[0], codec.decode(bytearray(frame)))


def test_split_hot_leaves_everything_else_to_pymavlink():
    good = pack_hil_actuator_controls(1, 1, 1, 123, [0.5] * 16, 128, 1)
    bad_crc = good[:-1] + bytes(((good[-1] + 1) & 0xFF,))
    assert split_hot(bad_crc) is None
    assert split_hot(good[:-1]) is None  # the frame's last byte not read yet
    assert split_hot(b"\x00" + good) is None  # junk first
    signed = bytearray(good)
    signed[2] = 1  # incompat flags: signed
    assert split_hot(bytes(signed)) is None and decode_hot(bytes(signed)) is None
    heartbeat = mavlink.MAVLink_heartbeat_message(1, 2, 3, 4, 5, 3).pack(_codec(0, 1, 1))
    assert split_hot(heartbeat) is None and decode_hot(heartbeat) is None
    v1 = mavlink.MAVLink_hil_actuator_controls_message(1, [0.0] * 16, 0, 1)
    mav1 = _codec(0, 1, 1)
    assert decode_hot(v1.pack(mav1, force_mavlink1=True)) is None


def test_finite_float32_is_the_clamps_doing_nothing():
    assert finite_float32((0.0, 1.0, -3.4e38, 3.4e38))
    for bad in (math.nan, math.inf, -math.inf, 3.5e38, -1e300):
        assert not finite_float32((1.0, bad, 2.0))


def _samples(ax):
    return (
        ImuSample(0.0, ax, -0.25, 9.81, 0.01, -0.02, 0.03),
        BaroSample(0.0, 101325.0, 12.5, 15.0),
        MagSample(0.0, 0.2, -0.05, 0.4),
        DiffPressureSample(0.0, 321.0),
    )


def test_link_sends_the_generic_encoders_bytes_through_a_real_socket():
    # a nonfinite and an out-of-range value take the counted-clamp path: the same bytes
    # and the same counts as the generic encoder
    peer = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    link = MavlinkLink("tcpin:127.0.0.1:0")
    try:
        peer.connect(("127.0.0.1", link.conn.local_port))
        link.poll(0.2)  # accept
        expected = b""
        ref_codec = new_codec(1, 220)
        ref_clamps = FieldClamps()
        for k, ax in enumerate((1.5, math.nan, 1e39, -2.0)):
            imu, baro, mag, diff = _samples(ax)
            fields = encode.fields_updated(True, True, True, True, k % 2 == 0)
            link.send_sensors(1_000_000 + k * 4000, imu, baro, mag, diff, fields)
            msg = encode.hil_sensor(ref_clamps, 1_000_000 + k * 4000, imu, baro, mag, diff, fields)
            expected += msg.pack(ref_codec)
            ref_codec.seq = (ref_codec.seq + 1) & 0xFF
        peer.settimeout(2.0)
        got = b""
        while len(got) < len(expected):
            got += peer.recv(65536)
        assert got == expected
        assert link.counters.clamps.nan == ref_clamps.nan == {"HIL_SENSOR.xacc": 1}
        assert link.counters.clamps.clamped == ref_clamps.clamped == {"HIL_SENSOR.xacc": 1}
        assert link.counters.sent["HIL_SENSOR"] == 4
        msgs = new_codec(0, 0).parse_buffer(got)
        assert [m.xacc for m in msgs] == [
            1.5,
            0.0,
            struct.unpack("<f", struct.pack("<f", 3.4e38))[0],
            -2.0,
        ]
    finally:
        peer.close()
        link.close()


def test_link_takes_hand_decoded_answers_as_pymavlinks():
    # the answer comes from pymavlink on the peer's side; the link's hand decode must read
    # it as pymavlink would (time_usec, the 16 controls, mode, the lockstep flag)
    peer = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    link = MavlinkLink("tcpin:127.0.0.1:0")
    try:
        peer.connect(("127.0.0.1", link.conn.local_port))
        link.poll(0.2)
        controls = [0.1 * i - 0.7 for i in range(16)]
        msg = mavlink.MAVLink_hil_actuator_controls_message(4242, controls, 128, 1)
        peer.sendall(msg.pack(new_codec(1, 1)))
        got = link.poll(2.0)
        assert len(got) == 1
        f32 = [struct.unpack("<f", struct.pack("<f", c))[0] for c in controls]
        assert (got[0].time_usec, list(got[0].controls), got[0].mode) == (4242, f32, 128)
        assert got[0].lockstep
        assert link.counters.received == {"HIL_ACTUATOR_CONTROLS": 1}
    finally:
        peer.close()
        link.close()

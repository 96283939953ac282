"""Property-based fuzz of MAVLink parsing: the framer offline, then the link through real
127.0.0.1 sockets, pymavlink encoding the frames.

Streams of good frames (MAVLink 1 and 2 mixed; NaN, inf and huge values in
HIL_ACTUATOR_CONTROLS, COMMAND_LONG; any bytes in HEARTBEAT and STATUSTEXT) are damaged
with random bytes, bit flips, truncations and bad CRCs, and cut into random reads.
Properties: nothing raises, and every good frame the damage did not touch is found, in
order. ``-m soak`` runs the same properties with many more examples.
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from links.mavlink.counters import TABLE_KEYS
from links.mavlink.framer import Framer
from links.mavlink.link import MavlinkLink
from links.mavlink.wire import mavlink, new_codec

FAST = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SOAK = settings(max_examples=5000, deadline=None, suppress_health_check=list(HealthCheck))
FRAMES_FUZZED = [0]  # frames generated, damaged or not (for a soak's figure)

any_f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)
u8 = st.integers(0, 255)


def _controls():
    return st.builds(
        mavlink.MAVLink_hil_actuator_controls_message,
        st.integers(0, 2**64 - 1),
        st.lists(any_f32, min_size=16, max_size=16),
        u8,
        st.integers(0, 2**64 - 1),
    )


def _heartbeat():
    return st.builds(
        mavlink.MAVLink_heartbeat_message, u8, u8, u8, st.integers(0, 2**32 - 1), u8, u8
    )


def _command():
    return st.builds(
        mavlink.MAVLink_command_long_message,
        u8,
        u8,
        st.integers(0, 65535),
        u8,
        *([any_f32] * 7),
    )


def _statustext():
    return st.builds(mavlink.MAVLink_statustext_message, u8, st.binary(max_size=50))


MESSAGES = st.one_of(_controls(), _heartbeat(), _command(), _statustext())


@st.composite
def frame(draw) -> bytes:
    m = draw(MESSAGES)
    enc = new_codec(draw(u8), draw(u8))
    enc.seq = draw(u8)
    return bytes(m.pack(enc, force_mavlink1=draw(st.booleans())))


# what goes between or over the good frames; each item: (kind, data)
DAMAGE = st.one_of(
    st.tuples(st.just("junk"), st.binary(min_size=1, max_size=40)),
    st.tuples(st.just("stray"), st.sampled_from([b"\xfd", b"\xfe", b"\xfd\xfd", b"\xfe\xfd"])),
    st.tuples(st.just("flip"), st.tuples(st.integers(0, 300), st.integers(0, 7))),
    st.tuples(st.just("truncate"), st.integers(1, 20)),
    st.tuples(st.just("bad_crc"), st.integers(1, 255)),
)


@st.composite
def damaged_stream(draw) -> tuple[bytes, list[bytes]]:
    """(the stream, the good frames no damage touched, in order)."""
    parts: list[bytes] = []
    intact: list[bytes] = []
    n = draw(st.integers(1, 12))
    FRAMES_FUZZED[0] += n
    for _ in range(n):
        f = draw(frame())
        damage = draw(st.one_of(st.none(), DAMAGE))
        if damage is None:
            parts.append(f)
            intact.append(f)
            continue
        kind, d = damage
        if kind in ("junk", "stray"):
            parts += [d, f]
            intact.append(f)
        elif kind == "flip":
            b = bytearray(f)
            b[d[0] % len(b)] ^= 1 << d[1]
            parts.append(bytes(b))
        elif kind == "truncate":
            parts.append(f[: max(1, len(f) - d)])
        else:
            b = bytearray(f)
            b[-1] ^= d
            parts.append(bytes(b))
    return b"".join(parts), intact


def _is_subsequence(wanted: list[bytes], got: list[bytes]) -> bool:
    it = iter(got)
    return all(any(g == w for g in it) for w in wanted)


def _framer():
    counts = {"malformed": 0, "unknown": 0}

    def bad(_reason):
        counts["malformed"] += 1

    def unknown(_msgid, _raw):
        counts["unknown"] += 1

    return Framer(new_codec(1, 1), bad, unknown), counts


def _check_framer(case, cuts: list[int]) -> None:
    data, intact = case
    f, _counts = _framer()
    got = []
    pos = 0
    for c in sorted(set(x % (len(data) + 1) for x in cuts)) + [len(data)]:
        f.feed(data[pos:c])  # a TCP stream arrives in arbitrary pieces
        got += f.take()
        pos = c
    found = [bytes(m.get_msgbuf()) for m in got]
    assert _is_subsequence(intact, found)


@FAST
@given(damaged_stream(), st.lists(st.integers(0, 4000), max_size=6))
def test_framer_finds_every_untouched_frame_whatever_the_damage(case, cuts):
    _check_framer(case, cuts)


@pytest.mark.soak
@SOAK
@given(damaged_stream(), st.lists(st.integers(0, 4000), max_size=6))
def test_soak_framer(case, cuts):
    _check_framer(case, cuts)


@FAST
@given(st.binary(max_size=600))
def test_framer_never_raises_on_random_bytes(data):
    f, _ = _framer()
    f.feed(data)
    f.take()
    f.reset()
    assert f.pending == 0


@settings(max_examples=60, deadline=None)
@given(st.lists(frame(), min_size=1, max_size=20), st.sampled_from([b"\xfd", b"\xfe"]))
def test_one_stray_byte_before_n_good_frames_loses_at_most_one(frames, stray):
    # the measurement: pymavlink lost on average 3 of 10 frames after a stray
    # 0xFD (up to 6). Resynchronising from the byte after the false start loses none
    # here; the requirement is at most one
    f, counts = _framer()
    f.feed(stray + b"".join(frames))
    got = f.take()
    assert len(got) >= len(frames) - 1
    assert counts["malformed"] + counts["unknown"] >= 1  # and the stray byte was counted


def test_a_frame_a_byte_short_does_not_take_the_next_frames_marker():
    # found by the soak: a frame whose last CRC byte is 0xFD, cut short by that byte (a
    # serial link drops bytes), verifies with the next frame's 0xFD marker in its place.
    # The next frame, starting in those CRC bytes and verifying, is the one to keep
    enc = new_codec(1, 1)
    short = next(
        f
        for f in (
            mavlink.MAVLink_heartbeat_message(2, 12, 0, mode, 3, 3).pack(enc)
            for mode in range(100_000)
        )
        if f[-1] == 0xFD
    )[:-1]
    good = mavlink.MAVLink_hil_actuator_controls_message(5, [0.5] * 16, 128, 1).pack(enc)
    f, counts = _framer()
    f.feed(short + good)
    got = f.take()
    assert [bytes(m.get_msgbuf()) for m in got] == [bytes(good)]
    assert counts["malformed"] == 1
    # and when the read ends just after the borrowed byte, the short frame is taken as it
    # verifies, but the next frame is still found once the rest of it arrives
    data = short + good
    for cut in range(len(short) - 2, len(short) + 3):
        f, _ = _framer()
        f.feed(data[:cut])
        got = f.take()
        f.feed(data[cut:])
        got += f.take()
        assert bytes(good) in [bytes(m.get_msgbuf()) for m in got]


def test_framer_nan_inf_and_huge_fields_decode_as_sent():
    # the framer does not judge values: NaN, inf and 3.4e38 come out as the FC sent them,
    # for the link's value checks to count
    enc = new_codec(1, 1)
    values = [math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 0.0, 1.0, -1.0] * 2
    m = mavlink.MAVLink_hil_actuator_controls_message(2**64 - 1, values, 255, 2**64 - 1)
    f, _ = _framer()
    f.feed(m.pack(enc))
    (got,) = f.take()
    assert got.time_usec == 2**64 - 1
    assert [struct.pack("<f", x) for x in got.controls] == [struct.pack("<f", x) for x in values]


# -- the link over real sockets -------------------------------------------------------------


def _udp_link():
    link = MavlinkLink("udpin:127.0.0.1:0")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    return link, tx, ("127.0.0.1", link.conn.local_port)


def _poll_until(link, stop, timeout=2.0):
    out = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not stop(out):
        out += link.poll(0.01)
    return out


def test_link_over_udp_survives_damaged_datagrams_and_finds_intact_frames():
    link, tx, addr = _udp_link()
    try:

        @settings(max_examples=40, deadline=None)
        @given(damaged_stream())
        def one_datagram(case):
            data, intact = case
            marker = mavlink.MAVLink_hil_actuator_controls_message(7, [0.0] * 16, 0, 0).pack(
                new_codec(9, 9)
            )
            before = link.counters.received.get("HIL_ACTUATOR_CONTROLS", 0)
            want = sum(1 for f in intact if _msgid(f) == 93)
            tx.sendto(data, addr)
            tx.sendto(marker, addr)  # a datagram of its own: damage never reaches it
            got = _poll_until(link, lambda out: any(a.time_usec == 7 for a in out))
            assert any(a.time_usec == 7 for a in got)
            after = link.counters.received.get("HIL_ACTUATOR_CONTROLS", 0)
            assert after - before >= want + 1

        one_datagram()
        st_ = link.stats()
        assert len(st_["malformed_reasons"]) <= TABLE_KEYS
        assert len(st_["unknown_msgids"]) <= TABLE_KEYS
    finally:
        link.close()
        tx.close()


def _msgid(f: bytes) -> int:
    return f[5] if f[0] == 0xFE else f[7] | (f[8] << 8) | (f[9] << 16)


def test_summary_tables_stay_bounded_against_attacker_chosen_ids():
    # 1,031 keys in the issue: one per unknown message id an attacker chose. Now the top
    # entries plus "other", and every frame still counted
    link, tx, addr = _udp_link()
    try:
        enc = new_codec(1, 1)
        good = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(enc)
        n = 300
        frames = []
        for i in range(n):
            # a well-formed MAVLink 2 header with an id the dialect does not have
            msgid = 40000 + i
            hdr = bytes([0xFD, 1, 0, 0, 0, 1, 1, msgid & 0xFF, (msgid >> 8) & 0xFF, msgid >> 16])
            frames.append(hdr + b"\x00\x00\x00")
        for k in range(0, n, 30):  # 10 datagrams: the kernel keeps them all
            tx.sendto(b"".join(frames[k : k + 30]), addr)
        tx.sendto(good, addr)
        _poll_until(link, lambda out: link.peer_seen)
        st_ = link.stats()
        assert link.peer_seen
        assert len(st_["unknown_msgids"]) == TABLE_KEYS
        assert sum(st_["unknown_msgids"].values()) == n
        assert st_["unknown_msgids"]["other"] == n - (TABLE_KEYS - 1)
    finally:
        link.close()
        tx.close()


def test_a_flood_costs_at_most_the_budget_and_the_newest_answer_wins():
    # 20,000 frames in a burst over TCP: each poll decodes at most its budget, the rest is
    # counted as flood, and the last HIL_ACTUATOR_CONTROLS sent is the one handed over
    link = MavlinkLink("tcpin:127.0.0.1:0", frames_per_poll=32, frames_per_s=2000.0)
    peer = socket.create_connection(("127.0.0.1", link.conn.local_port))
    try:
        _poll_until(link, lambda out: link.conn.connected)
        enc = new_codec(1, 1)
        n = 20_000
        frames = []
        for i in range(n):
            if i % 3 == 0:
                m = mavlink.MAVLink_statustext_message(6, b"flood %d" % i)
            else:
                m = mavlink.MAVLink_hil_actuator_controls_message(i, [0.1] * 16, 0, 1)
            frames.append(m.pack(enc))
        last = max(i for i in range(n) if i % 3 != 0)
        peer.setblocking(True)
        writer = threading.Thread(target=peer.sendall, args=(b"".join(frames),), daemon=True)
        writer.start()
        got = []
        decoded = []
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not (got and got[-1].time_usec == last):
            before = sum(link.counters.received.values())
            got = link.poll(0.02) or got
            decoded.append(sum(link.counters.received.values()) - before)
        writer.join(5)
        assert got and got[-1].time_usec == last
        st_ = link.stats()
        # the budget, plus at most the salvaged newest answer, heartbeat and command
        assert max(decoded) <= 32 + 3
        assert st_["flood_dropped_frames"] > 0 and st_["flood_dropped_bytes"] > 0
        total = sum(st_["received"].values()) + st_["flood_dropped_frames"]
        assert total == n and st_["malformed"] == 0
    finally:
        link.close()
        peer.close()

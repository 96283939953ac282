"""The servo-rate DroneCAN transfers packed and unpacked by hand: ArrayCommand, actuator
Status and NodeStatus.

dronecan builds a tree of value objects and a string of bits for every transfer and
converts each float16 bit by bit (about 200 us for one Status here); these three go
out and come in hundreds of times a second. Here a transfer is one ``struct`` call, the
multi-frame CRC is ``binascii.crc_hqx`` (CRC-16-CCITT, polynomial 0x1021, seeded with the
data type's signature CRC) and the frames are cut with their tail bytes (start, end,
toggle, transfer ID) as dronecan's ``Transfer.to_frames`` cuts them.

float16 as dronecan sends it: the value saturated to +-65504 (inf too), rounded to
float32, then to float16 with ties away from zero (``struct``'s ``e`` rounds ties to
even: the value is moved away from zero by less than a float32 step first, which turns
ties into plain cases and leaves every other value where it rounds); NaN goes out as
0x7FFF with its sign. Decoding is ``struct``'s ``e``, exact for every bit pattern.
tests/test_can_hot.py holds the bytes against dronecan's own encoder and decoder.
"""

from __future__ import annotations

import struct
from binascii import crc_hqx

ARRAY_COMMAND_DTID = 1010
STATUS_DTID = 1011
NODE_STATUS_DTID = 341
# CRC-16-CCITT of each type's 64-bit data type signature: the seed of a multi-frame
# transfer's CRC (dronecan's ``base_crc``; a test holds them against dronecan's DSDL)
BASE_CRC = {ARRAY_COMMAND_DTID: 0x5E37, STATUS_DTID: 0x9A63, NODE_STATUS_DTID: 0xBE5F}
MAX_COMMANDS = 15
F16_MAX = 65504.0
_NUDGE = 1.0 + 2.0**-25  # less than a float32 step, relative: ties only change side
_F32 = {n: struct.Struct(f"<{n}f") for n in range(1, MAX_COMMANDS + 1)}
_CMD = {n: struct.Struct("<" + "BBe" * n) for n in range(1, MAX_COMMANDS + 1)}
_STATUS = struct.Struct("<BeeeB")
_NODE_STATUS = struct.Struct("<IBH")
_CRC = struct.Struct("<H")
_H = struct.Struct("<H")
_NAN_BITS = 0x7FFF


def _sat(x: float) -> float:
    return F16_MAX if x > F16_MAX else (-F16_MAX if x < -F16_MAX else x)


def _u(x: int, hi: int) -> int:
    """An unsigned field saturated to 0..hi, as dronecan casts (DSDL's default)."""
    x = int(x)
    return 0 if x < 0 else (hi if x > hi else x)


def float16_value(x: float) -> float:
    """The value a float16 field carries for ``x`` as dronecan sends it (NaN: NaN)."""
    return struct.unpack("<e", f16_bytes(x))[0]


def f16_bytes(x: float) -> bytes:
    """The two wire bytes of ``x`` in a float16 field, as dronecan packs them."""
    if x != x:
        return _H.pack(_NAN_BITS | (0x8000 if struct.pack("<d", x)[7] & 0x80 else 0))
    x32 = _F32[1].unpack(_F32[1].pack(_sat(x)))[0]
    return struct.pack("<e", x32 * _NUDGE)


def _wire_values(values) -> list:
    """Each value rounded as dronecan's float16 does, as a double ``struct``'s ``e``
    rounds the same way (NaN: None, to be patched in as 0x7FFF)."""
    n = len(values)
    sat = [(_sat(v) if v == v else 0.0) for v in values]
    x32 = _F32[n].unpack(_F32[n].pack(*sat))
    return [x * _NUDGE for x in x32]


def _nan_patch(payload: bytearray, values, offset: int, stride: int) -> None:
    for i, v in enumerate(values):
        if v != v:
            sign = 0x8000 if struct.pack("<d", v)[7] & 0x80 else 0
            _H.pack_into(payload, offset + i * stride, _NAN_BITS | sign)


def array_command_payload(commands) -> bytes:
    """The payload of an ArrayCommand of ``(actuator_id, command_type, value)``: 4 bytes a
    command, the array's length implicit (the last field: tail array optimisation)."""
    n = len(commands)
    if not 1 <= n <= MAX_COMMANDS:
        raise ValueError(f"an ArrayCommand holds 1..15 commands, got {n}")
    values = [c[2] for c in commands]
    wire = _wire_values(values)
    flat = []
    for (act, ctype, _), w in zip(commands, wire, strict=True):
        flat += (_u(act, 0xFF), _u(ctype, 0xFF), w)
    payload = _CMD[n].pack(*flat)
    if any(v != v for v in values):
        payload = bytearray(payload)
        _nan_patch(payload, values, 2, 4)
        payload = bytes(payload)
    return payload


def status_payload(
    actuator_id: int, position: float, force: float, speed: float, power_rating_pct: int
) -> bytes:
    """The 8-byte payload of an actuator Status (power: uint7, saturated to 0..127)."""
    vals = (position, force, speed)
    p, f, s = _wire_values(vals)
    payload = _STATUS.pack(_u(actuator_id, 0xFF), p, f, s, _u(power_rating_pct, 0x7F))
    if position != position or force != force or speed != speed:
        payload = bytearray(payload)
        _nan_patch(payload, vals, 1, 2)
        payload = bytes(payload)
    return payload


def node_status_payload(uptime_sec: int, health: int, mode: int, vendor_code: int) -> bytes:
    """The 7-byte payload of a NodeStatus (sub mode 0); fields saturated as dronecan does."""
    hm = (_u(health, 3) << 6) | (_u(mode, 7) << 3)
    return _NODE_STATUS.pack(_u(uptime_sec, 0xFFFFFFFF), hm, _u(vendor_code, 0xFFFF))


def frame_datas(payload: bytes, data_type_id: int, transfer_id: int) -> list[bytes]:
    """The data bytes of each frame of a transfer of ``payload`` (classic CAN, 8 bytes a
    frame): one frame up to 7 bytes; past that the CRC first, 7 bytes and a tail a frame."""
    tid = transfer_id & 0x1F
    if len(payload) <= 7:
        return [payload + bytes((0xC0 | tid,))]
    body = _CRC.pack(crc_hqx(payload, BASE_CRC[data_type_id])) + payload
    out = []
    n = len(body)
    toggle = 0
    for k in range(0, n, 7):
        tail = (0x80 if k == 0 else 0) | (0x40 if k + 7 >= n else 0) | toggle | tid
        out.append(body[k : k + 7] + bytes((tail,)))
        toggle ^= 0x20
    return out


def message_id(data_type_id: int, source_node: int, priority: int) -> int:
    """The 29-bit CAN ID of a message frame: priority, data type ID, source node."""
    return ((priority & 0x1F) << 24) | ((data_type_id & 0xFFFF) << 8) | (source_node & 0x7F)


# ---- decoding ------------------------------------------------------------------------

HOT_TYPES = frozenset(BASE_CRC)
MAX_TRANSFER_BYTES = 2 + 4 * MAX_COMMANDS  # the longest hot transfer: CRC + 15 commands
MAX_OPEN_TRANSFERS = 64  # transfers begun and not finished, kept; the oldest go first


def unpack_status(payload) -> tuple | None:
    """(actuator_id, position, force, speed, power) of a Status payload, None if short."""
    if len(payload) < 8:
        return None
    act, pos, frc, spd, pwr = _STATUS.unpack_from(payload, 0)
    return act, pos, frc, spd, pwr & 0x7F


def unpack_node_status(payload) -> tuple | None:
    """(uptime, health, mode, vendor code) of a NodeStatus payload, None if short."""
    if len(payload) < 7:
        return None
    up, hm, vendor = _NODE_STATUS.unpack_from(payload, 0)
    return up, hm >> 6, (hm >> 3) & 7, vendor


def unpack_array_command(payload) -> list[tuple[int, int, float]] | None:
    """(actuator_id, command_type, value) of each command, None if the payload is not a
    whole number of commands or holds more than 15."""
    n, rest = divmod(len(payload), 4)
    if rest or n > MAX_COMMANDS:
        return None
    if n == 0:
        return []
    flat = _CMD[n].unpack(payload)
    return [(flat[i], flat[i + 1], flat[i + 2]) for i in range(0, 3 * n, 3)]


class Reassembler:
    """Multi-frame transfers of the hot types put back together, as dronecan's
    ``TransferManager`` and ``Transfer.from_frames`` do: a transfer is keyed by CAN ID and
    transfer ID; a start-of-transfer frame (re)opens it, a frame of no open transfer is
    ignored, the end-of-transfer frame closes it. It is taken when its toggle bits
    alternated from 0 and, past one frame, its CRC holds. Bounded where dronecan is not:
    at most ``MAX_TRANSFER_BYTES`` a transfer and ``MAX_OPEN_TRANSFERS`` open at once.

    ``feed(can_id, data)`` returns the payload of a transfer the frame completes, else
    None; ``bad`` counts the transfers refused (toggle, CRC, too long)."""

    __slots__ = ("_open", "bad")

    def __init__(self) -> None:
        self._open: dict[int, list] = {}  # key -> [payload so far, next toggle, ok]
        self.bad = 0

    def feed(self, can_id: int, data) -> bytes | None:
        """Take one frame's data bytes (tail byte last)."""
        tail = data[-1]
        key = can_id | ((tail & 0x1F) << 29)
        opened = self._open
        if tail & 0x80:
            if tail & 0x40:  # a single-frame transfer
                opened.pop(key, None)
                if tail & 0x20:
                    self.bad += 1
                    return None
                return bytes(data[:-1])
            opened.pop(key, None)
            if len(opened) >= MAX_OPEN_TRANSFERS:
                del opened[next(iter(opened))]
            opened[key] = [bytearray(data[:-1]), 0x20, not tail & 0x20]
            return None
        st = opened.get(key)
        if st is None:
            return None
        buf = st[0]
        if (tail & 0x20) != st[1]:
            st[2] = False
        st[1] ^= 0x20
        buf += data[:-1]
        if len(buf) > MAX_TRANSFER_BYTES:
            del opened[key]
            self.bad += 1
            return None
        if not tail & 0x40:
            return None
        del opened[key]
        if not st[2] or len(buf) < 2:
            self.bad += 1
            return None
        payload = bytes(buf[2:])
        if buf[0] | (buf[1] << 8) != crc_hqx(payload, BASE_CRC[(can_id >> 8) & 0xFFFF]):
            self.bad += 1
            return None
        return payload

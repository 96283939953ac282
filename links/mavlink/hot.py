"""The two messages of every lockstep exchange, packed and unpacked by hand.

HIL_SENSOR goes out and HIL_ACTUATOR_CONTROLS comes back a few hundred times a second;
pymavlink's generic path builds a message object, a header object and several byte
buffers for each. Here each is one ``struct`` call and one CRC over the same bytes:
``pack_hil_sensor`` and ``pack_hil_actuator_controls`` return exactly the frame
pymavlink's ``pack`` does (MAVLink 2, unsigned, trailing zero bytes of the payload cut),
and ``decode_hot`` turns a verified unsigned MAVLink 2 frame of either message into a
``HotMessage`` with the fields, accessors and raw bytes of pymavlink's decoded message
(tests/test_mavlink_hot.py holds both against pymavlink).
"""

from __future__ import annotations

import struct

from links.mavlink.wire import mavlink

HIL_SENSOR_ID = mavlink.MAVLINK_MSG_ID_HIL_SENSOR
HIL_ACTUATOR_CONTROLS_ID = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
_SENSOR_CLS = mavlink.MAVLink_hil_sensor_message
_CONTROLS_CLS = mavlink.MAVLink_hil_actuator_controls_message
_SENSOR = _SENSOR_CLS.unpacker  # <QfffffffffffffIB: wire order
_CONTROLS = _CONTROLS_CLS.unpacker  # <QQ16fB
_SENSOR_EXTRA = bytes((_SENSOR_CLS.crc_extra,))
_CONTROLS_EXTRA = bytes((_CONTROLS_CLS.crc_extra,))
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_FLOAT32_MAX = 3.4e38  # what encode's clamps allow (float32's own limit is 3.4028e38)

_mcrf4xx = getattr(mavlink, "mcrf4xx", None)  # fastcrc, where pymavlink found it


def _crc(data: bytes, extra: bytes) -> int:
    if _mcrf4xx is not None:
        return _mcrf4xx(extra, _mcrf4xx(data, 0xFFFF))
    c = mavlink.x25crc(data)
    c.accumulate(extra)
    return c.crc


def _frame(msg_id: int, payload: bytes, extra: bytes, seq: int, sysid: int, compid: int) -> bytes:
    """A MAVLink 2 frame of ``payload`` as pymavlink packs it: trailing zeros cut (one
    byte kept), the CRC over header and payload with the message's CRC extra."""
    plen = len(payload)
    while plen > 1 and payload[plen - 1] == 0:
        plen -= 1
    head = _HEADER.pack(0xFD, plen, 0, 0, seq, sysid, compid, msg_id & 0xFFFF, msg_id >> 16)
    body = head + payload[:plen]
    return body + _CRC.pack(_crc(body[1:], extra))


def pack_hil_sensor(
    seq: int, sysid: int, compid: int, time_usec: int, values, fields_updated: int, sensor_id=0
) -> bytes:
    """HIL_SENSOR (107) as pymavlink packs it. ``values``: xacc, yacc, zacc, xgyro, ygyro,
    zgyro, xmag, ymag, zmag, abs_pressure, diff_pressure, pressure_alt, temperature."""
    payload = _SENSOR.pack(time_usec, *values, fields_updated, sensor_id)
    return _frame(HIL_SENSOR_ID, payload, _SENSOR_EXTRA, seq, sysid, compid)


def pack_hil_actuator_controls(
    seq: int, sysid: int, compid: int, time_usec: int, controls, mode: int, flags: int
) -> bytes:
    """HIL_ACTUATOR_CONTROLS (93) as pymavlink packs it (``controls``: 16 floats)."""
    payload = _CONTROLS.pack(time_usec, flags, *controls, mode)
    return _frame(HIL_ACTUATOR_CONTROLS_ID, payload, _CONTROLS_EXTRA, seq, sysid, compid)


def finite_float32(values) -> bool:
    """Every value a number within float32's range: nothing for the clamps to do."""
    total = sum(values)
    return total - total == 0.0 and max(values) <= _FLOAT32_MAX and min(values) >= -_FLOAT32_MAX


class HotMessage:
    """A decoded HIL_SENSOR or HIL_ACTUATOR_CONTROLS with the fields and accessors of
    pymavlink's message (``get_msgId``, ``get_type``, ``get_msgbuf``, ``get_srcSystem``,
    ``get_srcComponent``, ``get_seq``); fields are attributes named as pymavlink's."""

    def __init__(self, msg_id: int, mtype: str, buf: bytes, fields: dict) -> None:
        self._id = msg_id
        self._type = mtype
        self._buf = buf
        self.__dict__.update(fields)

    def get_msgId(self) -> int:  # noqa: N802 - pymavlink's name
        """The message id, as pymavlink's messages give it."""
        return self._id

    def get_type(self) -> str:
        """The message name, as pymavlink's messages give it."""
        return self._type

    def get_msgbuf(self) -> bytes:
        """The frame's bytes."""
        return self._buf

    def get_srcSystem(self) -> int:  # noqa: N802
        """The sender's system id."""
        return self._buf[5]

    def get_srcComponent(self) -> int:  # noqa: N802
        """The sender's component id."""
        return self._buf[6]

    def get_seq(self) -> int:
        """The frame's sequence number."""
        return self._buf[4]


_SENSOR_FIELDS = tuple(_SENSOR_CLS.ordered_fieldnames)
_HOT_SIZES = {HIL_SENSOR_ID: _SENSOR.size, HIL_ACTUATOR_CONTROLS_ID: _CONTROLS.size}
_HOT_EXTRAS = {HIL_SENSOR_ID: _SENSOR_EXTRA, HIL_ACTUATOR_CONTROLS_ID: _CONTROLS_EXTRA}


def decode_hot(frame: bytes) -> HotMessage | None:
    """A whole, CRC-verified, unsigned MAVLink 2 frame of one of the two hot messages,
    decoded; None for any other frame (decode it the generic way)."""
    if frame[0] != 0xFD or frame[2] != 0:
        return None
    msg_id = frame[7] | (frame[8] << 8) | (frame[9] << 16)
    size = _HOT_SIZES.get(msg_id)
    if size is None:
        return None
    payload = frame[10:-2]
    if len(payload) < size:
        payload = payload + bytes(size - len(payload))  # MAVLink 2 cut trailing zeros
    payload = payload[:size]
    if msg_id == HIL_ACTUATOR_CONTROLS_ID:
        t = _CONTROLS.unpack(payload)
        return HotMessage(
            msg_id,
            "HIL_ACTUATOR_CONTROLS",
            frame,
            {"time_usec": t[0], "flags": t[1], "controls": list(t[2:18]), "mode": t[18]},
        )
    t = _SENSOR.unpack(payload)
    return HotMessage(msg_id, "HIL_SENSOR", frame, dict(zip(_SENSOR_FIELDS, t, strict=True)))


def split_hot(data: bytes | bytearray) -> tuple[HotMessage, int] | None:
    """(the message, its length) when ``data`` begins with a whole unsigned MAVLink 2
    frame of a hot message whose CRC verifies; None otherwise (parse it the generic way)."""
    n = len(data)
    if n < 12 or data[0] != 0xFD or data[2] != 0:
        return None
    msg_id = data[7] | (data[8] << 8) | (data[9] << 16)
    size = _HOT_SIZES.get(msg_id)
    plen = data[1]
    if size is None or plen == 0 or plen > size:
        return None
    end = 12 + plen
    if end > n:
        return None
    frame = bytes(data[:end])
    if _CRC.unpack_from(frame, end - 2)[0] != _crc(frame[1 : end - 2], _HOT_EXTRAS[msg_id]):
        return None
    return decode_hot(frame), end

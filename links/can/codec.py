"""DroneCAN encode/decode for the fin servos: dronecan DSDL and framing, python-can messages.

ArrayCommand, Status and NodeStatus, the transfers of every tick, are packed and
unpacked by hand (``links.can.hot``: dronecan's bytes exactly, held by a test against
dronecan's own encoder and decoder); every other transfer goes through the ``dronecan``
package's framing (``TransferManager``, ``Transfer.from_frames``). Frames travel as
python-can messages. Values are float16 on the wire: 0.4 comes back as 0.39990234375.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import can
from dronecan.transport import Frame, Transfer, TransferError, TransferManager

from links.can import hot

ARRAY_COMMAND_DTID = hot.ARRAY_COMMAND_DTID
STATUS_DTID = hot.STATUS_DTID
NODE_STATUS_DTID = hot.NODE_STATUS_DTID

COMMAND_TYPE_UNITLESS = 0
COMMAND_TYPE_POSITION = 1
COMMAND_TYPE_FORCE = 2
COMMAND_TYPE_SPEED = 3
COMMAND_TYPE_PWM = 4

MAX_COMMANDS_PER_MESSAGE = 15
POWER_UNKNOWN = 127

HEALTH_OK = 0
HEALTH_WARNING = 1
HEALTH_ERROR = 2
HEALTH_CRITICAL = 3
HEALTH_NAMES = ("OK", "WARNING", "ERROR", "CRITICAL")

MODE_OPERATIONAL = 0
MODE_INITIALIZATION = 1
MODE_MAINTENANCE = 2
MODE_SOFTWARE_UPDATE = 3
MODE_OFFLINE = 7
MODE_NAMES = {
    0: "OPERATIONAL",
    1: "INITIALIZATION",
    2: "MAINTENANCE",
    3: "SOFTWARE_UPDATE",
    7: "OFFLINE",
}

DEFAULT_PRIORITY = 6  # what PX4 uses for ArrayCommand; 0 is highest, 31 lowest
NODE_STATUS_PRIORITY = 20

_NAN = float("nan")


@dataclass(frozen=True, slots=True)
class ActuatorCommand:
    """One entry of an ArrayCommand: actuator id, command type, value (rad for POSITION)."""

    actuator_id: int
    command_type: int
    value: float


@dataclass(frozen=True, slots=True)
class ArrayCommandMsg:
    """A decoded uavcan.equipment.actuator.ArrayCommand and who sent it."""

    source_node: int
    transfer_id: int
    priority: int
    commands: tuple[ActuatorCommand, ...]


@dataclass(frozen=True, slots=True)
class ActuatorStatus:
    """A decoded uavcan.equipment.actuator.Status; unknown values are NaN (power: 127)."""

    source_node: int
    transfer_id: int
    actuator_id: int
    position: float
    force: float
    speed: float
    power_rating_pct: int


@dataclass(frozen=True, slots=True)
class NodeStatusMsg:
    """A decoded uavcan.protocol.NodeStatus."""

    source_node: int
    transfer_id: int
    uptime_sec: int
    health: int
    mode: int
    vendor_code: int


@dataclass(frozen=True, slots=True)
class OtherTransfer:
    """A complete transfer of a type we do not interpret."""

    source_node: int
    transfer_id: int
    data_type_id: int
    service: bool


Decoded = ArrayCommandMsg | ActuatorStatus | NodeStatusMsg | OtherTransfer


def frame_to_message(frame: Frame, timestamp: float = 0.0) -> can.Message:
    """A dronecan frame as a python-can extended-ID message."""
    return can.Message(
        timestamp=timestamp,
        arbitration_id=frame.message_id,
        is_extended_id=True,
        data=bytes(frame.bytes),
    )


def message_to_frame(msg: can.Message) -> Frame:
    """A python-can message as a dronecan frame (monotonic stamp = the message timestamp)."""
    return Frame(msg.arbitration_id, bytes(msg.data), ts_monotonic=msg.timestamp)


def _to_messages(payload: object, source_node: int, transfer_id: int, priority: int) -> list:
    """A transfer of any DSDL value through dronecan's own framing (the types that are not
    on the hot path)."""
    tr = Transfer(
        transfer_id=transfer_id & 0x1F,
        source_node_id=source_node,
        payload=payload,
        transfer_priority=priority,
    )
    return [frame_to_message(f) for f in tr.to_frames()]


class FramePool:
    """python-can messages reused from one transfer to the next (the hot senders': the
    bus copies or packs a frame when it is sent, so nothing keeps the object)."""

    __slots__ = ("_msgs",)

    def __init__(self) -> None:
        self._msgs: list[can.Message] = []

    def messages(self, can_id: int, datas: Sequence[bytes]) -> list[can.Message]:
        """The frames of one transfer, in this pool's objects (valid until the next call)."""
        msgs = self._msgs
        while len(msgs) < len(datas):
            msgs.append(can.Message(is_extended_id=True, check=False))
        out = msgs[: len(datas)]
        for m, d in zip(out, datas, strict=False):
            m.arbitration_id = can_id
            m.data = bytearray(d)
            m.dlc = len(d)
            m.timestamp = 0.0
        return out


def _fresh(can_id: int, datas: Sequence[bytes]) -> list[can.Message]:
    return [can.Message(arbitration_id=can_id, is_extended_id=True, data=d) for d in datas]


def encode_array_command(
    commands: Sequence[ActuatorCommand],
    source_node: int,
    transfer_id: int,
    priority: int = DEFAULT_PRIORITY,
    pool: FramePool | None = None,
) -> list[can.Message]:
    """CAN frames of one ArrayCommand (at most 15 commands; 4 commands make 3 frames).
    Packed by hand (``links.can.hot``), dronecan's bytes exactly; ``pool``: reuse its
    message objects."""
    payload = hot.array_command_payload(
        [(c.actuator_id, c.command_type, c.value) for c in commands]
    )
    datas = hot.frame_datas(payload, ARRAY_COMMAND_DTID, transfer_id)
    can_id = hot.message_id(ARRAY_COMMAND_DTID, source_node, priority)
    return pool.messages(can_id, datas) if pool is not None else _fresh(can_id, datas)


def encode_status(
    actuator_id: int,
    position: float,
    source_node: int,
    transfer_id: int,
    force: float = _NAN,
    speed: float = _NAN,
    power_rating_pct: int = POWER_UNKNOWN,
    priority: int = DEFAULT_PRIORITY,
    pool: FramePool | None = None,
) -> list[can.Message]:
    """CAN frames of one actuator Status (two frames), packed by hand as dronecan packs it."""
    payload = hot.status_payload(actuator_id, position, force, speed, power_rating_pct)
    datas = hot.frame_datas(payload, STATUS_DTID, transfer_id)
    can_id = hot.message_id(STATUS_DTID, source_node, priority)
    return pool.messages(can_id, datas) if pool is not None else _fresh(can_id, datas)


def encode_node_status(
    uptime_sec: int,
    health: int,
    mode: int,
    source_node: int,
    transfer_id: int,
    vendor_code: int = 0,
    priority: int = NODE_STATUS_PRIORITY,
) -> list[can.Message]:
    """CAN frames of one NodeStatus (a single frame), packed by hand as dronecan packs it."""
    payload = hot.node_status_payload(
        int(uptime_sec) & 0xFFFFFFFF, health, mode, vendor_code & 0xFFFF
    )
    datas = hot.frame_datas(payload, NODE_STATUS_DTID, transfer_id)
    return _fresh(hot.message_id(NODE_STATUS_DTID, source_node, priority), datas)


class TransferIds:
    """Per data type 5-bit transfer ID counters of one sending node."""

    __slots__ = ("_next",)

    def __init__(self) -> None:
        self._next: dict[int, int] = {}

    def next(self, data_type_id: int) -> int:
        """The transfer ID to use now for ``data_type_id``; advances the counter."""
        tid = self._next.get(data_type_id, 0)
        self._next[data_type_id] = (tid + 1) & 0x1F
        return tid


def _interpret(tr: Transfer) -> Decoded:
    """A transfer dronecan put together: of a type not on the hot path (the hot types
    never come this way: their message frames go to ``hot.Reassembler``)."""
    return OtherTransfer(tr.source_node_id, tr.transfer_id, tr.data_type_id, tr.service_not_message)


class Decoder:
    """Reassembles DroneCAN transfers from python-can messages.

    ``feed`` returns the decoded transfer when a message completes one, else None.
    Error frames, standard-ID frames and malformed transfers return None; malformed ones
    are counted in ``bad_transfers``. ``last_transfer_id`` maps (source node, data type
    ID) to the latest transfer ID seen. ArrayCommand, Status and NodeStatus are put
    together and unpacked by hand (``links.hot.Reassembler``, dronecan's rules); every
    other transfer goes through dronecan's ``TransferManager``. A hot transfer whose
    payload is short of its type's fields (or not a whole number of commands, or more
    than 15) is refused and counted.
    """

    def __init__(self) -> None:
        self._tm = TransferManager()
        self._hot = hot.Reassembler()
        self.bad_transfers = 0
        self.last_transfer_id: dict[tuple[int, int], int] = {}

    def feed(self, msg: can.Message) -> Decoded | None:
        """Take one message; the decoded transfer if it completes one, else None."""
        if msg.is_error_frame or not msg.is_extended_id or not msg.data or msg.is_remote_frame:
            return None
        aid = msg.arbitration_id
        dtid = (aid >> 8) & 0xFFFF
        if aid & 0x80 or not aid & 0x7F or dtid not in hot.HOT_TYPES:
            return self._feed_other(msg)
        data = msg.data
        r = self._hot
        bad = r.bad
        payload = r.feed(aid, data)
        if payload is None:
            self.bad_transfers += r.bad - bad
            return None
        src = aid & 0x7F
        tid = data[-1] & 0x1F
        d = _interpret_hot(src, tid, dtid, (aid >> 24) & 0x1F, payload)
        if d is None:
            self.bad_transfers += 1
            return None
        self.last_transfer_id[(src, dtid)] = tid
        return d

    def _feed_other(self, msg: can.Message) -> Decoded | None:
        frames = self._tm.receive_frame(message_to_frame(msg))
        if frames is None:
            return None
        tr = Transfer()
        try:
            tr.from_frames(frames)
        except (TransferError, ValueError, IndexError, KeyError):
            self.bad_transfers += 1
            return None
        self.last_transfer_id[(tr.source_node_id, tr.data_type_id)] = tr.transfer_id
        return _interpret(tr)


def _interpret_hot(src: int, tid: int, dtid: int, priority: int, payload: bytes) -> Decoded | None:
    if dtid == STATUS_DTID:
        v = hot.unpack_status(payload)
        return None if v is None else ActuatorStatus(src, tid, *v)
    if dtid == NODE_STATUS_DTID:
        v = hot.unpack_node_status(payload)
        return None if v is None else NodeStatusMsg(src, tid, *v)
    cmds = hot.unpack_array_command(payload)
    if cmds is None:
        return None
    return ArrayCommandMsg(src, tid, priority, tuple(ActuatorCommand(*c) for c in cmds))


def float16_resolution(x: float) -> float:
    """Half of the float16 spacing at |x| (the worst rounding error), for tolerances."""
    ax = abs(x)
    if ax < 6.103515625e-05:  # subnormal range
        return 2.0**-25
    return 2.0 ** (math.floor(math.log2(ax)) - 11)

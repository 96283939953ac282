"""DroneCAN encode/decode for the fin servos: dronecan DSDL and framing, python-can messages.

Only the framing of the ``dronecan`` package is used (``Transfer.to_frames``,
``TransferManager``, ``Transfer.from_frames``); frames travel as python-can messages.
Values are float16 on the wire: 0.4 comes back as 0.39990234375.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import can
from dronecan import uavcan
from dronecan.transport import Frame, Transfer, TransferError, TransferManager

ARRAY_COMMAND_DTID = 1010
STATUS_DTID = 1011
NODE_STATUS_DTID = 341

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
    tr = Transfer(
        transfer_id=transfer_id & 0x1F,
        source_node_id=source_node,
        payload=payload,
        transfer_priority=priority,
    )
    return [frame_to_message(f) for f in tr.to_frames()]


def encode_array_command(
    commands: Sequence[ActuatorCommand],
    source_node: int,
    transfer_id: int,
    priority: int = DEFAULT_PRIORITY,
) -> list[can.Message]:
    """CAN frames of one ArrayCommand (at most 15 commands; 4 commands make 3 frames)."""
    if not 1 <= len(commands) <= MAX_COMMANDS_PER_MESSAGE:
        raise ValueError(f"an ArrayCommand holds 1..15 commands, got {len(commands)}")
    msg = uavcan.equipment.actuator.ArrayCommand()
    for c in commands:
        msg.commands.append(
            uavcan.equipment.actuator.Command(
                actuator_id=c.actuator_id, command_type=c.command_type, command_value=c.value
            )
        )
    return _to_messages(msg, source_node, transfer_id, priority)


def encode_status(
    actuator_id: int,
    position: float,
    source_node: int,
    transfer_id: int,
    force: float = _NAN,
    speed: float = _NAN,
    power_rating_pct: int = POWER_UNKNOWN,
    priority: int = DEFAULT_PRIORITY,
) -> list[can.Message]:
    """CAN frames of one actuator Status (two frames)."""
    msg = uavcan.equipment.actuator.Status(
        actuator_id=actuator_id,
        position=position,
        force=force,
        speed=speed,
        power_rating_pct=power_rating_pct,
    )
    return _to_messages(msg, source_node, transfer_id, priority)


def encode_node_status(
    uptime_sec: int,
    health: int,
    mode: int,
    source_node: int,
    transfer_id: int,
    vendor_code: int = 0,
    priority: int = NODE_STATUS_PRIORITY,
) -> list[can.Message]:
    """CAN frames of one NodeStatus (a single frame)."""
    msg = uavcan.protocol.NodeStatus(
        uptime_sec=int(uptime_sec) & 0xFFFFFFFF,
        health=health,
        mode=mode,
        sub_mode=0,
        vendor_specific_status_code=vendor_code & 0xFFFF,
    )
    return _to_messages(msg, source_node, transfer_id, priority)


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


def _f(x: float) -> float:
    return float(x) if x is not None else _NAN


def _interpret(tr: Transfer) -> Decoded:
    src = tr.source_node_id
    tid = tr.transfer_id
    if tr.service_not_message:
        return OtherTransfer(src, tid, tr.data_type_id, True)
    p = tr.payload
    dtid = tr.data_type_id
    if dtid == ARRAY_COMMAND_DTID:
        cmds = tuple(
            ActuatorCommand(int(c.actuator_id), int(c.command_type), _f(c.command_value))
            for c in p.commands
        )
        return ArrayCommandMsg(src, tid, tr.transfer_priority, cmds)
    if dtid == STATUS_DTID:
        return ActuatorStatus(
            src,
            tid,
            int(p.actuator_id),
            _f(p.position),
            _f(p.force),
            _f(p.speed),
            int(p.power_rating_pct),
        )
    if dtid == NODE_STATUS_DTID:
        return NodeStatusMsg(
            src,
            tid,
            int(p.uptime_sec),
            int(p.health),
            int(p.mode),
            int(p.vendor_specific_status_code),
        )
    return OtherTransfer(src, tid, dtid, False)


class Decoder:
    """Reassembles DroneCAN transfers from python-can messages.

    ``feed`` returns the decoded transfer when a message completes one, else None.
    Error frames, standard-ID frames and malformed transfers return None; malformed ones
    are counted in ``bad_transfers``. ``last_transfer_id`` maps (source node, data type
    ID) to the latest transfer ID seen.
    """

    def __init__(self) -> None:
        self._tm = TransferManager()
        self.bad_transfers = 0
        self.last_transfer_id: dict[tuple[int, int], int] = {}

    def feed(self, msg: can.Message) -> Decoded | None:
        """Take one message; the decoded transfer if it completes one, else None."""
        if msg.is_error_frame or not msg.is_extended_id or not msg.data or msg.is_remote_frame:
            return None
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


def float16_resolution(x: float) -> float:
    """Half of the float16 spacing at |x| (the worst rounding error), for tolerances."""
    ax = abs(x)
    if ax < 6.103515625e-05:  # subnormal range
        return 2.0**-25
    return 2.0 ** (math.floor(math.log2(ax)) - 11)

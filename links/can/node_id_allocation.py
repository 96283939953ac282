"""Dynamic node-ID allocation: the dronecan package's allocator, and a node that asks.

``AllocationServer`` is dronecan's ``CentralizedServer`` on a dronecan node of ours (node
ID ``node_id``) over python-can. ``NodeIdClient`` is a node without an ID: it sends
anonymous ``uavcan.protocol.dynamic_node_id.Allocation`` requests carrying its 16-byte
unique ID in three parts (6, 6, 4 bytes), each after the server echoed the ones before,
and takes the node ID of the server's final answer (UAVCAN v0 allocation protocol).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import can
from dronecan import uavcan
from dronecan.transport import Transfer, TransferError, TransferManager

from links.can.codec import frame_to_message, message_to_frame
from links.errors import UserError

ALLOCATION_DTID = 1
_PARTS = (6, 6, 4)
_RETRY_S = 1.0  # a request left unanswered this long starts over


class AllocationServer:
    """dronecan's centralized allocator on ``interface``/``channel`` as node ``node_id``.

    Call ``spin()`` often (it handles whatever is waiting); ``table()`` lists
    (unique ID bytes or None, node ID) entries.
    """

    def __init__(
        self,
        interface: str,
        channel: str,
        node_id: int = 100,
        node_id_range: tuple[int, int] = (1, 125),
        bitrate: int = 1_000_000,
    ):
        import dronecan
        from dronecan.app.dynamic_node_id import CentralizedServer
        from dronecan.app.node_monitor import NodeMonitor

        try:
            with warnings.catch_warnings():  # dronecan passes python-can the old "bustype"
                warnings.simplefilter("ignore", DeprecationWarning)
                self.node = dronecan.make_node(
                    channel, bustype=interface, bitrate=bitrate, node_id=node_id
                )
        except Exception as exc:  # noqa: BLE001 - any driver failure is the user's bus
            raise UserError(
                f"node-ID allocator: cannot open CAN {interface}:{channel}: {exc}"
            ) from exc
        bus = getattr(self.node.can_driver, "_bus", None)
        if bus is not None and type(bus).flush_tx_buffer is can.BusABC.flush_tx_buffer:
            # dronecan's python-can driver flushes after every frame; buses without a
            # transmit queue (virtual) raise NotImplementedError there instead of a no-op
            bus.flush_tx_buffer = lambda: None
        self.monitor = NodeMonitor(self.node)
        self.server = CentralizedServer(
            self.node, self.monitor, dynamic_node_id_range=node_id_range
        )

    def spin(self) -> None:
        """Handle what is waiting, without blocking (dronecan's python-can driver passes
        its timeout to python-can in milliseconds, so only 0 means what it says)."""
        self.node.spin(0)

    def table(self) -> list[tuple[bytes | None, int]]:
        """The allocations made: (unique ID, node ID)."""
        return [(uid, nid) for uid, nid in self.server.get_allocation_table()]

    def close(self) -> None:
        """Stop serving and close the node."""
        self.server.close()
        self.monitor.close()
        self.node.close()


class NodeIdClient:
    """A node with no ID asking for one on ``bus``; ``node_id`` is set once allocated.

    ``step(t)`` reads what is waiting and sends the next request when due; ``t`` is the
    caller's clock (s). ``preferred`` is the node ID asked for (0: any).
    """

    def __init__(
        self,
        bus: can.BusABC,
        unique_id: bytes,
        preferred: int = 0,
        on_allocated: Callable[[int], None] | None = None,
    ):
        if len(unique_id) != 16:
            raise ValueError("a DroneCAN unique ID has 16 bytes")
        self.bus = bus
        self.unique_id = bytes(unique_id)
        self.preferred = preferred
        self.on_allocated = on_allocated
        self.node_id: int | None = None
        self._tm = TransferManager()
        self._sent = 0  # bytes of the unique ID the server has confirmed
        self._due: float | None = None  # when to send the next request (None: now)
        self._t_request: float | None = None
        self._tid = 0
        self.requests = 0

    def step(self, t: float) -> int | None:
        """Advance to ``t``; the allocated node ID, or None while waiting."""
        while self.node_id is None and (msg := self.bus.recv(timeout=0.0)) is not None:
            self._on_message(t, msg)
        if self.node_id is not None:
            return self.node_id
        if self._t_request is not None and t - self._t_request > _RETRY_S:
            self._sent = 0
            self._due = t
        if self._due is None or t >= self._due:
            self._request(t)
        return self.node_id

    def _request(self, t: float) -> None:
        start = self._sent
        part = self.unique_id[start : start + _PARTS[min(2, start // 6)]]
        msg = uavcan.protocol.dynamic_node_id.Allocation(
            node_id=self.preferred, first_part_of_unique_id=start == 0, unique_id=list(part)
        )
        # anonymous transfers carry a discriminator instead of a source node ID
        disc = (int.from_bytes(part[:2].ljust(2, b"\0"), "little") + start) & 0x3FFF
        tr = Transfer(
            transfer_id=self._tid, source_node_id=0, payload=msg, discriminator=disc,
            transfer_priority=30,
        )  # fmt: skip
        self._tid = (self._tid + 1) & 0x1F
        for f in tr.to_frames():
            self.bus.send(frame_to_message(f, t))
        self.requests += 1
        self._t_request = t
        self._due = t + _RETRY_S * 2.0  # the next one only after an answer (or a restart)

    def _on_message(self, t: float, msg: can.Message) -> None:
        if msg.is_error_frame or not msg.is_extended_id or not msg.data:
            return
        frames = self._tm.receive_frame(message_to_frame(msg))
        if frames is None:
            return
        tr = Transfer()
        try:
            tr.from_frames(frames)
        except (TransferError, ValueError, IndexError, KeyError):
            return
        if tr.service_not_message or tr.data_type_id != ALLOCATION_DTID or not tr.source_node_id:
            return
        have = bytes(tr.payload.unique_id)
        if not have or not self.unique_id.startswith(have):
            self._sent = 0  # answered someone else, or our request was lost: start over
            return
        if len(have) == 16:
            if tr.payload.node_id:
                self.node_id = int(tr.payload.node_id)
                if self.on_allocated is not None:
                    self.on_allocated(self.node_id)
            return
        self._sent = len(have)
        self._due = t  # the next part at once

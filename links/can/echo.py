"""Our own frames coming back: some interfaces loop every frame sent to every receiver.

python-can marks a looped-back frame with ``is_rx = False`` where the interface knows
(SocketCAN, ``virtual`` with ``receive_own_messages``); ``udp_multicast``, the loopback
bus across processes, hands it back as received. Without telling the two apart our own
NodeStatus would read as another node with our node ID. A frame is our echo when its
identifier and bytes match one we sent recently and have not yet seen back.
"""

from __future__ import annotations

import can

_KEEP = 256  # frames sent and not yet seen back; older ones are forgotten


class SentFrames:
    """The recent frames we sent, to recognise them when the bus hands them back."""

    def __init__(self) -> None:
        self._pending: dict[tuple[int, bytes], int] = {}  # insertion-ordered: oldest first

    def remember(self, msg: can.Message) -> None:
        """Note a frame we sent, so its echo is not taken for a servo's."""
        key = (msg.arbitration_id, bytes(msg.data))
        pending = self._pending
        pending[key] = pending.pop(key, 0) + 1
        if len(pending) > _KEEP:
            del pending[next(iter(pending))]

    def is_echo(self, msg: can.Message) -> bool:
        """True (once per frame sent) for a received frame that is one of ours."""
        if not msg.is_rx:
            return True
        key = (msg.arbitration_id, bytes(msg.data))
        n = self._pending.get(key)
        if n is None:
            return False
        if n == 1:
            del self._pending[key]
        else:
            self._pending[key] = n - 1
        return True

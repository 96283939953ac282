"""A ground-station port bridged to the flight controller, frame for frame, byte-exact.

On a real board in HITL the simulator holds the USB port, so QGroundControl or MAVProxy
reaches the flight controller through us: every good frame from the FC except its HIL
traffic goes out of the ground-station port unchanged (header, sequence, signature), and
every good frame from the ground station goes to the FC unchanged. Our own HIL_SENSOR and
HIL_GPS never reach the ground station (they are not FC frames).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from links.mavlink.connection import Connection
from links.mavlink.wire import mavlink, new_codec

# FC frames the simulator consumes and a ground station has no use for, at 250 Hz or more
NOT_FORWARDED_FROM_FC = frozenset({mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS})

_READS_PER_POLL = 64


class GcsForwarder:
    """The ground-station side of the bridge; ``MavlinkLink`` owns and drives it.

    ``to_gcs(buf)`` sends one FC frame to the ground station; ``take()`` returns the whole
    frames that arrived from it (malformed ones counted and dropped).
    """

    def __init__(self, url: str, *, clock: Callable[[], float] = time.monotonic) -> None:
        self.conn = Connection(url, clock=clock, role="ground-station link (--gcs)")
        self._parser = new_codec(0, 0)  # parses only; never sends
        self.frames_to_gcs = 0
        self.bytes_to_gcs = 0
        self.frames_from_gcs = 0
        self.bytes_from_gcs = 0
        self.not_forwarded = 0  # FC HIL frames kept back
        self.dropped_to_gcs = 0  # no ground station connected yet (udpin, tcpin)
        self.malformed_from_gcs = 0

    def to_gcs(self, buf: bytes | bytearray) -> None:
        """Send one FC frame, as received, to the ground station."""
        if self.conn.write(bytes(buf)):
            self.frames_to_gcs += 1
            self.bytes_to_gcs += len(buf)
        else:
            self.dropped_to_gcs += 1

    def take(self) -> list[bytes]:
        """Whole frames the ground station sent since the last call, byte-exact."""
        out: list[bytes] = []
        for _ in range(_READS_PER_POLL):
            data = self.conn.read()
            if not data:
                break
            msgs = self._parser.parse_buffer(data)
            if not msgs:
                continue
            for m in msgs:
                if m.get_msgId() == mavlink.MAVLINK_MSG_ID_BAD_DATA:
                    self.malformed_from_gcs += 1
                    continue
                buf = bytes(m.get_msgbuf())
                if self.conn.last_source is not None:
                    self.conn.adopt_peer(self.conn.last_source)  # a restarted GCS, new port
                self.frames_from_gcs += 1
                self.bytes_from_gcs += len(buf)
                out.append(buf)
        return out

    def stats(self) -> dict:
        """Counters for the run summary."""
        return {
            "url": self.conn.url.text,
            "frames_to_gcs": self.frames_to_gcs,
            "bytes_to_gcs": self.bytes_to_gcs,
            "frames_from_gcs": self.frames_from_gcs,
            "bytes_from_gcs": self.bytes_from_gcs,
            "fc_hil_frames_not_forwarded": self.not_forwarded,
            "dropped_no_gcs": self.dropped_to_gcs,
            "malformed_from_gcs": self.malformed_from_gcs,
            "reconnects": self.conn.reconnects,
        }

    def close(self) -> None:
        """Close the ground-station port."""
        self.conn.close()

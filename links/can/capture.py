"""Record the CAN traffic of a run to a standard python-can log (candump ``.log``, ``.blf``, ...).

Frames are stamped with the run's monotonic clock (SocketCAN stamps wall-clock), so the
capture lines up with the tlog. BLF stores calendar time, so there a stamp is
``epoch + run time`` with ``epoch`` the wall-clock second the capture opened (the
``epoch`` attribute; 0 for the text formats). The file reads back with ``can.LogReader``
and replays with ``python -m can.player``.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from pathlib import Path

import can

_FORMAT_AT_ONCE = (
    can.CanutilsLogWriter,
    can.ASCWriter,
    can.BLFWriter,
    can.CSVWriter,
    can.TRCWriter,
)


class BusCapture:
    """Write every frame given to ``record`` to ``path`` (format from its suffix).

    ``clock`` returns the run's time base in seconds; ``channel`` names the bus in the
    log (candump needs a name such as ``can0``).
    """

    def __init__(self, path: str | Path, clock: Callable[[], float], channel: str = "can0"):
        self.path = Path(path)
        self._clock = clock
        self._channel = channel
        self.epoch = float(int(time.time())) if self.path.suffix.lower() == ".blf" else 0.0
        self._writer = can.Logger(str(self.path))
        if isinstance(self._writer, can.CanutilsLogWriter):
            self._writer.channel = channel
        # these writers format or pack a frame as they are handed it: one scratch message
        # serves every record (others, SQLite's, keep the object: they get a copy)
        self._scratch = (
            can.Message(check=False) if isinstance(self._writer, _FORMAT_AT_ONCE) else None
        )
        self.count = 0
        # True: ``record`` keeps the frame's fields and stamp, ``write_pending`` (or a flush)
        # formats them, in the same order with the same stamps (a real-time loop does
        # that after its tick)
        self.defer = False
        self._pending: list[tuple] = []
        self._carrier = can.Message(check=False)  # hands a kept record to ``_write``
        self._closed = False

    def record(self, msg: can.Message, is_rx: bool = True, t: float | None = None) -> None:
        """Log ``msg`` stamped at ``t`` (default: the clock now); the caller's copy is untouched."""
        if self._closed:
            return
        stamp = self.epoch + (self._clock() if t is None else t)
        if self.defer:
            self._pending.append(
                (
                    msg.arbitration_id,
                    msg.is_extended_id,
                    msg.is_remote_frame,
                    msg.is_error_frame,
                    msg.is_fd,
                    msg.bitrate_switch,
                    msg.error_state_indicator,
                    msg.dlc,
                    bytes(msg.data),
                    stamp,
                    is_rx,
                )
            )
            return
        self._write(msg, stamp, is_rx)

    def write_pending(self) -> None:
        """Format and write the frames ``record`` kept (``defer``), oldest first."""
        pending = self._pending
        if not pending:
            return
        m = self._carrier
        for aid, ext, rtr, err, fd, brs, esi, dlc, data, stamp, is_rx in pending:
            m.arbitration_id, m.is_extended_id, m.is_remote_frame = aid, ext, rtr
            m.is_error_frame, m.is_fd, m.bitrate_switch = err, fd, brs
            m.error_state_indicator, m.dlc, m.data = esi, dlc, data
            self._write(m, stamp, is_rx)
        del pending[:]

    def _write(self, msg: can.Message, stamp: float, is_rx: bool) -> None:
        m = self._scratch
        if m is None:
            m = copy.copy(msg)
        else:
            m.arbitration_id = msg.arbitration_id
            m.is_extended_id = msg.is_extended_id
            m.is_remote_frame = msg.is_remote_frame
            m.is_error_frame = msg.is_error_frame
            m.is_fd = msg.is_fd
            m.bitrate_switch = msg.bitrate_switch
            m.error_state_indicator = msg.error_state_indicator
            m.dlc = msg.dlc
            m.data = msg.data
        m.timestamp = stamp
        m.is_rx = is_rx
        m.channel = self._channel
        self._writer.on_message_received(m)
        self.count += 1

    def flush(self) -> None:
        """Push the capture to its file."""
        if not self._closed:
            self.write_pending()
            flush = getattr(self._writer, "flush", None) or getattr(
                getattr(self._writer, "file", None), "flush", None
            )
            if flush is not None:
                flush()

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if not self._closed:
            self.write_pending()
            self._closed = True
            self._writer.stop()

    def __enter__(self) -> BusCapture:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_capture(path: str | Path) -> list[can.Message]:
    """All frames of a capture file, in order."""
    return list(can.LogReader(str(path)))

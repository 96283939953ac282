"""A .tlog checked before pymavlink reads it. pymavlink scans what is not a frame byte by
byte (50 MB of zeros took it 45 s; a 50 GB sparse file would never end), so the file is
first walked record by record (an 8-byte time stamp, then a MAVLink 1 or 2 frame, its
length from its header) on a memory map, and refused in one line when it holds more than
``MAX_JUNK_BYTES`` that are not records, or is larger than its run says it can be."""

from __future__ import annotations

import mmap
from pathlib import Path

from hil.errors import UserError
from hil.runs.plain_file import regular_file

RECORD_MAX_BYTES = 8 + 280  # the stamp and the longest MAVLink 2 frame (signed)
MAX_JUNK_BYTES = 1 << 20  # bytes that are no record, in all (pymavlink: about 1 s a MiB)
SLACK_FRAMES = 1000  # frames a link may log after the summary counted them (its close)


def check_tlog(path: Path, logged_frames: int | None = None) -> int:
    """The records in the tlog at ``path``; UserError when it is not a plain file, when it
    is larger than ``logged_frames`` records can be (the run summary's ``link.tlog_frames``)
    or when more than ``MAX_JUNK_BYTES`` of it are not records. A torn last record (a kill)
    is allowed."""
    size = regular_file(path)
    if size is None:
        raise UserError(f"{path}: no such tlog file")
    if logged_frames is not None:
        most = (logged_frames + SLACK_FRAMES) * RECORD_MAX_BYTES
        if size > most:
            raise UserError(
                f"{path}: {size} bytes, but the run logged {logged_frames} frames (at most "
                f"{most} bytes with a stamp each): the file disagrees with its run; not "
                "reading it"
            )
    if size == 0:
        return 0
    try:
        with path.open("rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            return _walk(path, mm, size)
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: unreadable: {exc}") from None


def _walk(path: Path, mm: mmap.mmap, size: int) -> int:
    pos = junk = frames = 0
    while size - pos >= 10:  # a stamp, a start marker and a length
        marker = mm[pos + 8]
        if marker == 0xFD:  # MAVLink 2: 10-byte header, payload, CRC, signature if flagged
            signed = size - pos > 10 and mm[pos + 10] & 1
            pos += 8 + 12 + mm[pos + 9] + (13 if signed else 0)
            frames += 1
            continue
        if marker == 0xFE:  # MAVLink 1: 6-byte header, payload, CRC
            pos += 8 + 8 + mm[pos + 9]
            frames += 1
            continue
        # not a record: the next one can start 8 bytes before the next start marker
        stop = min(size, pos + 9 + MAX_JUNK_BYTES - junk)
        found = [
            i for i in (mm.find(b"\xfd", pos + 9, stop), mm.find(b"\xfe", pos + 9, stop)) if i >= 0
        ]
        nxt = min(found) - 8 if found else stop
        junk += nxt - pos
        if junk > MAX_JUNK_BYTES or not found and stop < size:
            raise UserError(
                f"{path}: not a tlog: more than {MAX_JUNK_BYTES >> 20} MiB of it (from byte "
                f"{pos}) is not a time stamp and a MAVLink frame"
            )
        pos = nxt
    return frames

"""The few records of a tlog the scorecard decodes, picked by their frames' headers.

A lockstep run's tlog is mostly the exchange (a HIL_SENSOR and its HIL_ACTUATOR_CONTROLS
every sensor period); the flight computer's estimate is a few messages among them.
``pick`` walks the records (an 8-byte time stamp, then a MAVLink 1 or 2 frame) and keeps,
bytes for bytes, those whose message id is wanted, and the first of each (system,
component) for the ids wanted once, so that pymavlink decodes (and checks the CRC of)
only those. Anything that is not a record ends the walk with None: the caller reads the
whole tlog as before.
"""

from __future__ import annotations

from pathlib import Path


def pick(path: Path, wanted: set[int], first_of: set[int]) -> bytes | None:
    """The records of ``path`` to decode (see the module docstring), or None."""
    data = path.read_bytes()
    size = len(data)
    out = []
    seen: set[tuple[int, int, int]] = set()
    pos = 0
    while size - pos >= 10:
        marker = data[pos + 8]
        n = data[pos + 9]
        if marker == 0xFD:  # MAVLink 2: 10-byte header (msgid 3 bytes LE at 7..9)
            if size - pos < 18:
                break
            end = pos + 8 + 12 + n + (13 if data[pos + 10] & 1 else 0)
            sysid, compid = data[pos + 13], data[pos + 14]
            msgid = data[pos + 15] | data[pos + 16] << 8 | data[pos + 17] << 16
        elif marker == 0xFE:  # MAVLink 1: 6-byte header, msgid at 5
            if size - pos < 14:
                break
            end = pos + 8 + 8 + n
            sysid, compid, msgid = data[pos + 11], data[pos + 12], data[pos + 13]
        else:
            return None
        if msgid in wanted or (
            msgid in first_of and (key := (msgid, sysid, compid)) not in seen and not seen.add(key)
        ):
            out.append(data[pos:end])
        pos = end
    return b"".join(out)

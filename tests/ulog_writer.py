"""A minimal ULog writer for tests (the format is PX4's published spec): the 16-byte
header, a flag-bits message, format ('F'), subscription ('A'), data ('D') and logged
string ('L', PX4's console warnings) messages.
Every topic's first field is ``uint64_t timestamp`` (µs of the flight computer's clock).
"""

from __future__ import annotations

import struct
from pathlib import Path

MAGIC = b"ULog\x01\x12\x35"
_TYPES = {
    "uint64_t": "Q",
    "float": "f",
    "double": "d",
    "bool": "?",
    "uint8_t": "B",
    "int8_t": "b",
    "uint16_t": "H",
    "int16_t": "h",
    "uint32_t": "I",
    "int32_t": "i",
}


def _msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


class UlogWriter:
    """Collects topics and samples; ``write(path)`` lays them out in time order."""

    def __init__(self) -> None:
        self.topics: list[tuple[str, list[tuple[str, str]]]] = []
        self.samples: list[tuple[int, int, bytes]] = []  # (timestamp, msg_id, payload)
        self.logged: list[tuple[int, bytes]] = []  # (timestamp, 'L' payload)

    def topic(self, name: str, fields: list[tuple[str, str]]) -> int:
        """Declare a topic (after the timestamp): [(C type, field name)]; its id."""
        self.topics.append((name, fields))
        return len(self.topics) - 1

    def add(self, msg_id: int, timestamp_us: int, *values) -> None:
        fields = self.topics[msg_id][1]
        fmt = "<Q" + "".join(_field_fmt(t) for t, _ in fields)
        flat = []
        for v in values:
            flat.extend(v if isinstance(v, (list, tuple)) else [v])
        self.samples.append((timestamp_us, msg_id, struct.pack(fmt, timestamp_us, *flat)))

    def log(self, level: int, timestamp_us: int, text: str) -> None:
        """A logged string: ``level`` 0 (emergency) .. 7 (debug), stored as PX4 does, the
        ASCII digit."""
        payload = struct.pack("<BQ", ord("0") + level, timestamp_us) + text.encode()
        self.logged.append((timestamp_us, payload))

    def write(self, path: Path, start_us: int = 0) -> None:
        out = bytearray(MAGIC + b"\x01" + struct.pack("<Q", start_us))
        out += _msg(b"B", bytes(8) + bytes(8) + bytes(24))  # no flags, nothing appended
        for name, fields in self.topics:
            spec = "".join(f"{t} {n};" for t, n in [("uint64_t", "timestamp"), *fields])
            out += _msg(b"F", f"{name}:{spec}".encode())
        for i, (name, _) in enumerate(self.topics):
            out += _msg(b"A", struct.pack("<BH", 0, i) + name.encode())
        body = [(t, b"D", struct.pack("<H", i) + p) for t, i, p in self.samples]
        body += [(t, b"L", p) for t, p in self.logged]
        for _t, kind, payload in sorted(body, key=lambda s: s[0]):
            out += _msg(kind, payload)
        Path(path).write_bytes(bytes(out))


def _field_fmt(ctype: str) -> str:
    if "[" in ctype:
        base, n = ctype[:-1].split("[")
        return _TYPES[base] * int(n)
    return _TYPES[ctype]

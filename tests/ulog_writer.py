"""A minimal ULog writer for tests (the format is PX4's published spec): the 16-byte
header, a flag-bits message, format ('F'), subscription ('A') and data ('D') messages.
Every topic's first field is ``uint64_t timestamp`` (µs of the flight computer's clock).
"""

from __future__ import annotations

import struct
from pathlib import Path

MAGIC = b"ULog\x01\x12\x35"
_TYPES = {"uint64_t": "Q", "float": "f", "double": "d", "bool": "?", "uint8_t": "B", "int32_t": "i"}


def _msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


class UlogWriter:
    """Collects topics and samples; ``write(path)`` lays them out in time order."""

    def __init__(self) -> None:
        self.topics: list[tuple[str, list[tuple[str, str]]]] = []
        self.samples: list[tuple[int, int, bytes]] = []  # (timestamp, msg_id, payload)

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

    def write(self, path: Path, start_us: int = 0) -> None:
        out = bytearray(MAGIC + b"\x01" + struct.pack("<Q", start_us))
        out += _msg(b"B", bytes(8) + bytes(8) + bytes(24))  # no flags, nothing appended
        for name, fields in self.topics:
            spec = "".join(f"{t} {n};" for t, n in [("uint64_t", "timestamp"), *fields])
            out += _msg(b"F", f"{name}:{spec}".encode())
        for i, (name, _) in enumerate(self.topics):
            out += _msg(b"A", struct.pack("<BH", 0, i) + name.encode())
        for _t, i, payload in sorted(self.samples, key=lambda s: s[0]):
            out += _msg(b"D", struct.pack("<H", i) + payload)
        Path(path).write_bytes(bytes(out))


def _field_fmt(ctype: str) -> str:
    if "[" in ctype:
        base, n = ctype[:-1].split("[")
        return _TYPES[base] * int(n)
    return _TYPES[ctype]

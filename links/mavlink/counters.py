"""Link statistics: messages and bytes each way by type, malformed frames, clamps."""

from __future__ import annotations

TABLE_KEYS = 16  # a table keyed by what a peer chose keeps this many keys, "other" included
OTHER = "other"


class BoundedTally:
    """Counts per key, at most ``max_keys`` keys: once full, new keys count as "other".

    The keys of a malformed-frame table are chosen by whoever sends the bytes; without a
    bound one attacker makes a summary of a thousand keys.
    """

    def __init__(self, max_keys: int = TABLE_KEYS) -> None:
        self.max_keys = max_keys
        self.counts: dict = {}

    def add(self, key) -> None:
        """Count ``key`` once (past the key limit, as 'other')."""
        c = self.counts
        if key in c:
            c[key] += 1
        elif len(c) < self.max_keys - 1:
            c[key] = 1
        else:
            c[OTHER] = c.get(OTHER, 0) + 1

    def get(self, key, default: int = 0) -> int:
        """The count of ``key``."""
        return self.counts.get(key, default)

    def as_dict(self) -> dict[str, int]:
        """Most frequent first, "other" last; keys as strings."""
        items = sorted(
            ((k, v) for k, v in self.counts.items() if k != OTHER), key=lambda kv: -kv[1]
        )
        out = {str(k): v for k, v in items}
        if OTHER in self.counts:
            out[OTHER] = self.counts[OTHER]
        return out


class FieldClamps:
    """Counts, per ``MESSAGE.field``, values clamped to the wire width or NaN sent as 0."""

    def __init__(self) -> None:
        self.clamped: dict[str, int] = {}
        self.nan: dict[str, int] = {}

    def int_field(self, key: str, value: float, lo: int, hi: int) -> int:
        """``value`` rounded to an integer in [lo, hi]; NaN -> 0. Each change is counted."""
        if value != value:
            self.nan[key] = self.nan.get(key, 0) + 1
            return 0
        if value > hi:
            self.clamped[key] = self.clamped.get(key, 0) + 1
            return hi
        if value < lo:
            self.clamped[key] = self.clamped.get(key, 0) + 1
            return lo
        return int(round(value))

    def float_field(self, key: str, value: float) -> float:
        """``value`` as a finite float32; NaN -> 0, beyond float32 range -> its limit."""
        if value != value:
            self.nan[key] = self.nan.get(key, 0) + 1
            return 0.0
        if value > 3.4e38:
            self.clamped[key] = self.clamped.get(key, 0) + 1
            return 3.4e38
        if value < -3.4e38:
            self.clamped[key] = self.clamped.get(key, 0) + 1
            return -3.4e38
        return value

    @property
    def total(self) -> int:
        """Every field clamped or replaced for NaN."""
        return sum(self.clamped.values()) + sum(self.nan.values())


class LinkCounters:
    """What crossed a link: per-type message counts each way, bytes, faults."""

    def __init__(self) -> None:
        self.sent: dict[str, int] = {}
        self.received: dict[str, int] = {}
        self.ignored: dict[str, int] = {}
        self.bytes_sent = 0
        self.bytes_received = 0
        self.malformed = 0
        self.malformed_reasons = BoundedTally()
        self.unknown_ids = BoundedTally()
        self.flood_dropped_frames = 0  # over a poll's budget: read, counted, not decoded
        self.flood_dropped_bytes = 0
        self.clamps = FieldClamps()

    def count_sent(self, mtype: str, nbytes: int) -> None:
        """Count a frame sent."""
        self.sent[mtype] = self.sent.get(mtype, 0) + 1
        self.bytes_sent += nbytes

    def count_received(self, mtype: str) -> None:
        """Count a frame received."""
        self.received[mtype] = self.received.get(mtype, 0) + 1

    def count_ignored(self, mtype: str) -> None:
        """Count a frame received and not used."""
        self.ignored[mtype] = self.ignored.get(mtype, 0) + 1

    def count_malformed(self, reason: str) -> None:
        """Count a malformed frame and why."""
        self.malformed += 1
        # reasons carry numbers (CRC values, lengths); keep only the leading words
        key = " ".join(str(reason).split()[:3])
        self.malformed_reasons.add(key)

    def count_unknown(self, msgid: int) -> None:
        """Count a frame of a message ID the dialect does not know."""
        self.malformed += 1
        self.unknown_ids.add(msgid)

    def as_dict(self) -> dict:
        """A JSON-ready snapshot."""
        return {
            "sent": dict(self.sent),
            "received": dict(self.received),
            "ignored": dict(self.ignored),
            "bytes_sent": self.bytes_sent,
            "bytes_received": self.bytes_received,
            "malformed": self.malformed,
            "malformed_reasons": self.malformed_reasons.as_dict(),
            "unknown_msgids": self.unknown_ids.as_dict(),
            "flood_dropped_frames": self.flood_dropped_frames,
            "flood_dropped_bytes": self.flood_dropped_bytes,
            "clamps": dict(self.clamps.clamped),
            "nan_zeroed": dict(self.clamps.nan),
            "clamps_total": self.clamps.total,
        }

"""A resynchronising MAVLink 1/2 framer: a corrupted byte costs at most the frame it hits.

pymavlink's parser trusts a start marker: after a false one (a stray 0xFD) it takes the
declared length as a frame, fails its CRC and skips all of it, good frames included.
Here a candidate frame is only consumed once its CRC (X.25 with the message's
``crc_extra``) verifies; after a false start, an implausible header, a bad CRC or an
unknown message id the scan restarts at the byte after the start marker, so the good
frames behind a stray byte are all found. MAVLink 1 and 2 frames may be mixed.

Each damage is counted once: a run of bytes with no start marker, or a rejected
candidate frame (with its reason, or its id when the id is unknown); rejections inside
the declared length of a candidate already rejected are its echo and not counted again.
"""

from __future__ import annotations

from collections.abc import Callable

from links.mavlink.hot import decode_hot
from links.mavlink.wire import mavlink

V1 = 0xFE
V2 = 0xFD
_V1_HEADER = 6
_V2_HEADER = 10
_SIGNATURE = 13
_IFLAG_SIGNED = 0x01
MAX_BUFFER = 1 << 18  # bytes buffered at most (a read is up to 64 KiB; a frame up to 280 B)

_MSG_MAP = mavlink.mavlink_map
_X25 = mavlink.x25crc


def _crc_ok(buf: bytes | bytearray, start: int, crc_end: int, crc_extra: int) -> bool:
    crc = _X25(bytes(buf[start + 1 : crc_end]) + bytes((crc_extra,))).crc
    return buf[crc_end] | (buf[crc_end + 1] << 8) == crc


class Framer:
    """Cuts verified MAVLink frames out of a byte stream and decodes them.

    ``feed(data)`` appends bytes; ``take(limit)`` returns up to ``limit`` decoded
    messages (pymavlink objects) and keeps any partial frame for the next ``feed``.
    ``reset()`` forgets buffered bytes: call it at a datagram boundary, so a damaged
    datagram never eats into the next one. Rejections are reported to
    ``on_malformed(reason)`` and ``on_unknown(msgid, raw)``: ``raw`` is the candidate's
    declared bytes when they are all buffered (another dialect's frame, maybe: its CRC
    cannot be checked without that dialect), else None.
    """

    def __init__(
        self,
        codec: mavlink.MAVLink,
        on_malformed: Callable[[str], None],
        on_unknown: Callable[[int, bytes | None], None],
        max_buffer: int = MAX_BUFFER,
    ) -> None:
        self._codec = codec
        self._on_malformed = on_malformed
        self._on_unknown = on_unknown
        self._max_buffer = max_buffer
        self._buf = bytearray()
        self._base = 0  # stream offset of the buffer's first byte
        self._echo_end = 0  # stream offset before which a rejection echoes an earlier one
        self._tail_end = 0  # stream offset where the CRC of the last frame taken ends
        self.frames = 0  # verified frames decoded
        self.discarded_bytes = 0

    @property
    def pending(self) -> int:
        """Bytes buffered, not yet consumed."""
        return len(self._buf)

    def feed(self, data: bytes | bytearray) -> None:
        """Take received bytes (beyond the buffer bound, the overflow is discarded and counted)."""
        self._buf += data
        over = len(self._buf) - self._max_buffer
        if over > 0:
            self._discard(over, "buffer overflow")

    def reset(self) -> None:
        """Drop what is buffered (a datagram ended mid-frame): counted as malformed."""
        tail = max(0, min(len(self._buf), self._tail_end - self._base))
        self._consume(tail)  # a taken frame's CRC bytes: no damage
        if self._buf:
            self._discard(len(self._buf), "truncated frame")

    def take(self, limit: int | None = None) -> list[mavlink.MAVLink_message]:
        """Decoded messages from the buffer, at most ``limit`` of them."""
        out: list[mavlink.MAVLink_message] = []
        buf = self._buf
        pos = 0
        n = len(buf)
        while pos < n and (limit is None or len(out) < limit):
            b = buf[pos]
            if self._base + pos < self._tail_end:
                # the CRC bytes of a frame already taken, kept in case the next frame
                # starts there (see ``_tail_starts_frame``): only such a frame counts
                v = self._candidate(buf, pos) if b == V1 or b == V2 else "tail"
                if v is None and not self._complete_frame_after(buf, pos):
                    break
                if not (isinstance(v, tuple) and self._base + v[0] > self._tail_end):
                    pos += 1
                    continue
            elif b != V1 and b != V2:
                j = _next_marker(buf, pos + 1)
                self._reject(pos, j - pos, j - pos, "junk bytes")
                pos = j
                continue
            verdict = self._candidate(buf, pos)
            if verdict is None:  # incomplete and plausible: wait for more bytes
                if self._complete_frame_after(buf, pos):
                    self._reject(pos, 1, _declared(buf, pos), "false start")
                    pos += 1
                    continue
                break
            if isinstance(verdict, str):
                self._reject(pos, 1, _declared(buf, pos), verdict)
                pos += 1
                continue
            if isinstance(verdict, int):
                # a plausible header with a message id this dialect does not know
                self._reject(pos, 1, _declared(buf, pos), None, verdict)
                pos += 1
                continue
            end = verdict[0]
            if self._tail_starts_frame(buf, pos, end):
                self._reject(pos, 1, end - pos, "frame overlaps the next")
                pos += 1
                continue
            try:
                raw = bytes(buf[pos:end])
                m = decode_hot(raw)  # the lockstep messages, unpacked by hand
                if m is None:
                    m = self._codec.decode(bytearray(raw))
            except Exception:  # noqa: BLE001 - a frame pymavlink cannot unpack
                self._reject(pos, 1, end - pos, "undecodable frame")
                pos += 1
                continue
            self._echo_end = self._base + end
            self.frames += 1
            out.append(m)
            if end - pos > 2 and (V1 in buf[end - 2 : end] or V2 in buf[end - 2 : end]):
                # the next frame may start in these CRC bytes, its rest not read yet
                self._tail_end = self._base + end
                end -= 2
            pos = end
        self._consume(pos)
        return out

    # -- internals -------------------------------------------------------------------------

    def _consume(self, nbytes: int) -> None:
        del self._buf[:nbytes]
        self._base += nbytes

    def _reject(
        self, pos: int, nbytes: int, span: int, reason: str | None, msgid: int = -1
    ) -> None:
        """``nbytes`` at ``pos`` are not a frame; ``span``: how far the damage reaches."""
        self.discarded_bytes += nbytes
        at = self._base + pos
        if at < self._echo_end:
            return
        self._echo_end = at + max(span, nbytes)
        if reason is None:
            buf = self._buf
            raw = bytes(buf[pos : pos + span]) if pos + span <= len(buf) else None
            self._on_unknown(msgid, raw)
        else:
            self._on_malformed(reason)

    def _discard(self, nbytes: int, reason: str) -> None:
        self._reject(0, nbytes, nbytes, reason)
        self._consume(nbytes)

    def _candidate(self, buf: bytearray, pos: int):
        """A frame at ``pos``: (end,) if it verifies, None if it may still (bytes
        missing), a reason string if it cannot be a frame, an int msgid if unknown."""
        b = _bounds(buf, pos)
        if not isinstance(b, tuple):
            return b
        cls, crc_end, end = b
        if not _crc_ok(buf, pos, crc_end, cls.crc_extra):
            return "bad CRC"
        return (end,)

    def skim(self, wanted: frozenset[int], keep: Callable[[int, bytes], None]) -> int:
        """Under a flood: walk the frames left in the buffer by their headers alone (no
        CRC, no decoding), hand each frame of an id in ``wanted`` to ``keep(msgid, raw)``
        and drop the rest. Returns the frames walked. The buffer keeps only a trailing
        partial frame."""
        buf = self._buf
        n = len(buf)
        pos = 0
        walked = 0
        while pos < n:
            if buf[pos] != V1 and buf[pos] != V2:
                pos = _next_marker(buf, pos + 1)
                continue
            b = _bounds(buf, pos)
            if b is None:
                break
            if not isinstance(b, tuple):
                pos += 1
                continue
            walked += 1
            if b[0].id in wanted:
                keep(b[0].id, bytes(buf[pos : b[2]]))
            pos = b[2]
        self.discarded_bytes += pos
        self._consume(pos)
        return walked

    def decode_newest(self, raws: list[bytes]) -> tuple[int, mavlink.MAVLink_message] | None:
        """The last of ``raws`` (frames kept by ``skim``) whose CRC verifies, decoded, with
        its index in ``raws``."""
        for i in range(len(raws) - 1, -1, -1):
            raw = raws[i]
            b = _bounds(bytearray(raw), 0)
            if not isinstance(b, tuple) or b[2] != len(raw):
                continue
            if not _crc_ok(raw, 0, b[1], b[0].crc_extra):
                continue
            try:
                m = self._codec.decode(bytearray(raw))
            except Exception:  # noqa: BLE001
                continue
            self.frames += 1
            return i, m
        return None

    def _tail_starts_frame(self, buf: bytearray, pos: int, end: int) -> bool:
        """A verified frame starts in the CRC bytes of the one at ``pos`` and runs past
        it: that one is a frame short of a byte or two (a serial link drops bytes) whose
        CRC matched by borrowing the next frame's start, a 1-in-256 chance when one byte
        is borrowed. The next frame is the likelier real one."""
        for j in (end - 2, end - 1):
            if j > pos and (buf[j] == V1 or buf[j] == V2):
                v = self._candidate(buf, j)
                if isinstance(v, tuple) and v[0] > end:
                    return True
        return False

    def _complete_frame_after(self, buf: bytearray, pos: int) -> bool:
        """A verified frame starts after ``pos``: the incomplete candidate there is false
        (else a stray marker with a plausible header would hold good frames back)."""
        j = _next_marker(buf, pos + 1)
        while j < len(buf):
            v = self._candidate(buf, j)
            if isinstance(v, tuple):
                return True
            j = _next_marker(buf, j + 1)
        return False


def _bounds(buf: bytearray, pos: int):
    """The header at ``pos`` read without the CRC: (message class, CRC offset, end), None
    if bytes are missing, a reason if it cannot be a frame, an int msgid if unknown."""
    n = len(buf) - pos
    v2 = buf[pos] == V2
    if n < 2:
        return None
    plen = buf[pos + 1]
    if v2:
        if n >= 3 and buf[pos + 2] & ~_IFLAG_SIGNED:
            return "unsupported incompat flags"
        if n < _V2_HEADER:
            return None
        msgid = buf[pos + 7] | (buf[pos + 8] << 8) | (buf[pos + 9] << 16)
        hlen = _V2_HEADER
    else:
        if n < _V1_HEADER:
            return None
        msgid = buf[pos + 5]
        hlen = _V1_HEADER
    cls = _MSG_MAP.get(msgid)
    if cls is None:
        return msgid
    # a MAVLink 2 payload may be truncated (trailing zeros) but never longer
    if plen > cls.unpacker.size or (plen == 0 and v2):
        return "implausible length"
    sig = _SIGNATURE if v2 and buf[pos + 2] & _IFLAG_SIGNED else 0
    crc_end = pos + hlen + plen
    end = crc_end + 2 + sig
    if end > len(buf):
        return None
    return cls, crc_end, end


def _declared(buf: bytearray, pos: int) -> int:
    """The length a candidate at ``pos`` claims (at least 1)."""
    if pos + 1 >= len(buf):
        return 1
    if buf[pos] == V2:
        sig = _SIGNATURE if pos + 2 < len(buf) and buf[pos + 2] & _IFLAG_SIGNED else 0
        return _V2_HEADER + buf[pos + 1] + 2 + sig
    return _V1_HEADER + buf[pos + 1] + 2


def _next_marker(buf: bytearray, start: int) -> int:
    """Index of the next 0xFE or 0xFD at or after ``start`` (len(buf) if none)."""
    a = buf.find(V1, start)
    b = buf.find(V2, start)
    if a < 0:
        return len(buf) if b < 0 else b
    return a if b < 0 else min(a, b)

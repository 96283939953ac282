"""Checks on what the flight computer sends: every field is untrusted.

``InboundCheck`` validates the fields of the messages the simulator acts on or logs and
counts every rejected value under a key ``message.field.reason`` (``rejected``, for the
run summary). Nothing here raises on any value of any field.

- COMMAND_LONG: a non-finite param is counted (``command_long.param1.nonfinite``); the
  params are passed on unchanged (the event watch ignores what is not finite, the run log
  writes them as null with a flag).
- STATUSTEXT: the text is made printable (control and format characters shown as
  ``\\xNN``/``\\uNNNN`` escapes, so a hostile text cannot drive the operator's terminal),
  cut at the first NUL and at ``MAX_TEXT`` characters; bytes are decoded as UTF-8 with
  replacement; a severity above 7 (MAV_SEVERITY_DEBUG) is counted and shown as 7.

HIL_ACTUATOR_CONTROLS values are checked where they are used (``hil.session.actuator_map``).
"""

from __future__ import annotations

import math
import unicodedata
from collections.abc import Sequence

MAX_TEXT = 200  # characters kept of one STATUSTEXT after escaping (MAVLink 2: 50 a chunk)
MAX_SEVERITY = 7  # MAV_SEVERITY_DEBUG
_UNPRINTABLE = frozenset(("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"))


class InboundCheck:
    """Validates inbound fields and counts what it rejects (``rejected``: key -> count)."""

    def __init__(self) -> None:
        self.rejected: dict[str, int] = {}

    def count(self, key: str, n: int = 1) -> None:
        """Count ``n`` refusals of ``key`` (message.field.reason)."""
        self.rejected[key] = self.rejected.get(key, 0) + n

    def command_params(self, params: Sequence) -> tuple[float, ...]:
        """COMMAND_LONG param1..7 as floats (not a number: NaN); non-finite ones counted."""
        out = []
        for i, x in enumerate(params):
            try:
                v = float(x)
            except (TypeError, ValueError, OverflowError):
                self.count(f"command_long.param{i + 1}.type")
                out.append(math.nan)
                continue
            if not math.isfinite(v):
                self.count(f"command_long.param{i + 1}.nonfinite")
            out.append(v)
        return tuple(out)

    def statustext(self, severity, text) -> tuple[int, str]:
        """(severity 0..7, printable text) of a STATUSTEXT; problems counted."""
        sev = severity if isinstance(severity, int) and not isinstance(severity, bool) else -1
        if not 0 <= sev <= MAX_SEVERITY:
            self.count("statustext.severity.range")
            sev = MAX_SEVERITY
        clean, problems = printable_text(text, MAX_TEXT)
        for p in problems:
            self.count(f"statustext.text.{p}")
        return sev, clean

    def as_dict(self) -> dict[str, int]:
        """The refusals by key, for the summary."""
        return dict(sorted(self.rejected.items()))


def printable_text(text, limit: int = MAX_TEXT) -> tuple[str, list[str]]:
    """``text`` (str or bytes) as one printable line, and what was wrong with it.

    Problems: ``type`` (neither str nor bytes), ``undecodable`` (not UTF-8, or already
    holding U+FFFD), ``control`` (control/format/unassigned characters, escaped),
    ``too_long`` (cut at ``limit``).
    """
    problems: list[str] = []
    if isinstance(text, bytes | bytearray | memoryview):
        raw = bytes(text).split(b"\x00", 1)[0]
        try:
            s = raw.decode("utf-8")
        except UnicodeDecodeError:
            s = raw.decode("utf-8", "replace")
            problems.append("undecodable")
    elif isinstance(text, str):
        s = text.split("\x00", 1)[0]
    else:
        problems.append("type")
        s = repr(text)
    if "\ufffd" in s and "undecodable" not in problems:
        problems.append("undecodable")
    out = []
    control = False
    for ch in s:
        if unicodedata.category(ch) in _UNPRINTABLE:
            control = True
            o = ord(ch)
            out.append(f"\\x{o:02x}" if o < 0x100 else f"\\u{o:04x}" if o < 0x10000 else "?")
        else:
            out.append(ch)
    if control:
        problems.append("control")
    clean = "".join(out)
    if len(clean) > limit:
        problems.append("too_long")
        clean = clean[:limit]
    return clean, problems

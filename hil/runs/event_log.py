"""What goes into ``events.jsonl``: strict JSON, and a bounded rate per kind of event.

Strict JSON: every line parses with a strict parser (no NaN/Infinity tokens). A non-finite
number is written as ``null`` and its place is listed in the record's ``nonfinite`` key,
as a dotted path (``"params.0"``: the first item of ``params``); strings are made valid
UTF-8 and cut at ``MAX_STRING`` characters; other objects are written as their ``str``.

Rate: each kind of event (the ``event`` name, with the ``kind`` field when there is one,
e.g. ``servo_health:tracking``) may write ``BURST`` records at once and then ``RATE``
a second of run time (a token bucket); the rest are counted, not written. A
``suppressed`` record with the counts per kind is written at most once a second while
records are being dropped, and once more when the log closes.
"""

from __future__ import annotations

import json
import math

BURST = 50
RATE = 20.0  # records a second of run time per kind, after the burst
REPORT_S = 1.0  # a ``suppressed`` record at most this often
MAX_STRING = 2000
MAX_DEPTH = 16
NEVER_LIMITED = frozenset(("time_base", "start", "end", "launch", "suppressed"))


def json_safe(obj, nonfinite: list[str], path: str = "", depth: int = 0):
    """``obj`` with only JSON-safe values; the paths of non-finite numbers go to ``nonfinite``."""
    if obj is None or isinstance(obj, bool | int):
        return obj
    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        nonfinite.append(path or ".")
        return None
    if isinstance(obj, str):
        return _safe_str(obj)
    if isinstance(obj, bytes | bytearray):
        return _safe_str(bytes(obj).decode("utf-8", "backslashreplace"))
    if depth >= MAX_DEPTH:
        return _safe_str(str(obj))
    if isinstance(obj, dict):
        return {
            _safe_str(str(k)): json_safe(v, nonfinite, f"{path}.{k}" if path else str(k), depth + 1)
            for k, v in obj.items()
        }
    if isinstance(obj, list | tuple):
        return [
            json_safe(v, nonfinite, f"{path}.{i}" if path else str(i), depth + 1)
            for i, v in enumerate(obj)
        ]
    try:  # numpy scalars and the like
        f = float(obj)
    except (TypeError, ValueError, OverflowError):
        return _safe_str(str(obj))
    return json_safe(f, nonfinite, path, depth)


def _safe_str(s: str) -> str:
    if len(s) > MAX_STRING:
        s = s[:MAX_STRING] + "..."
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:  # lone surrogates: not valid UTF-8, refused by strict parsers
        s = s.encode("utf-8", "replace").decode("utf-8")
    return s


def dumps_strict(rec: dict) -> str:
    """One JSON line of ``rec`` (see the module docstring); never NaN or Infinity."""
    return strict_record(rec)[0]


def strict_record(rec: dict) -> tuple[str, int]:
    """(one JSON line of ``rec``, how many non-finite numbers it held)."""
    bad: list[str] = []
    safe = json_safe(rec, bad)
    if bad:
        safe["nonfinite"] = bad
    return json.dumps(safe, allow_nan=False), len(bad)


class EventLimiter:
    """Per-kind token buckets on run time; counts what it refuses (``suppressed``)."""

    def __init__(self, burst: int = BURST, rate: float = RATE) -> None:
        self.burst = burst
        self.rate = rate
        self._buckets: dict[str, list[float]] = {}  # kind -> [tokens, last t]
        self.suppressed: dict[str, int] = {}  # totals for the summary
        self.pending: dict[str, int] = {}  # since the last ``suppressed`` record
        self._t_report: float | None = None

    def allow(self, kind: str, t: float) -> bool:
        """True if a record of ``kind`` at run time ``t`` may be written."""
        if kind in NEVER_LIMITED:
            return True
        if not math.isfinite(t):
            t = 0.0
        b = self._buckets.get(kind)
        if b is None:
            self._buckets[kind] = [self.burst - 1.0, t]
            return True
        dt = t - b[1]
        if dt > 0.0:
            b[0] = min(float(self.burst), b[0] + dt * self.rate)
            b[1] = t
        if b[0] >= 1.0:
            b[0] -= 1.0
            return True
        self.suppressed[kind] = self.suppressed.get(kind, 0) + 1
        self.pending[kind] = self.pending.get(kind, 0) + 1
        return False

    def report_due(self, t: float) -> dict[str, int] | None:
        """The counts to report now in a ``suppressed`` record (and reset), or None."""
        if not self.pending:
            return None
        if self._t_report is not None and math.isfinite(t) and t - self._t_report < REPORT_S:
            return None
        return self.take_pending(t)

    def take_pending(self, t: float) -> dict[str, int] | None:
        """The suppressed counts not yet reported, or None."""
        if not self.pending:
            return None
        out = dict(sorted(self.pending.items()))
        self.pending.clear()
        self._t_report = t if math.isfinite(t) else self._t_report
        return out

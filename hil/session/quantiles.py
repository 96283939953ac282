"""A bounded summary of a stream of durations: exact count, min and max, and percentiles
from a log-spaced histogram (a streaming quantile estimator in fixed memory).

A bench session runs for hours; a list of every round trip or every tick's lateness grows
by a value each exchange or tick (32 bytes a float in a list: about 70 kB a second of
lockstep against the loopback flight computer). ``LogHistogram`` keeps the first
``EXACT_KEPT`` values as they are (a short run's percentiles are exact), then holds
``BINS`` counters whatever the count: bins ``RATIO`` wide on a log scale from ``FLOOR``
to ``CEIL`` (values at or below ``FLOOR``, zero and negatives included, share the first
bin; values above ``CEIL`` the last). A percentile is then the geometric middle of the
bin that holds its rank, clamped to the exact min and max. Memory: 32 kB of values or
20 kB of bins.

Error, against the value at the same rank of the sorted stream (``sorted(v)[int(p / 100 *
n)]``, what the summaries reported from their lists): none up to ``EXACT_KEPT`` values;
past them at most ``sqrt(RATIO) - 1`` = 0.5 % of it, or ``FLOOR`` (0.1 µs) for a value at
or below ``FLOOR``; p0 is the exact min and p100 the exact max. Above ``CEIL`` (about 2.8
hours) a value is reported as the max.
"""

from __future__ import annotations

import math
from array import array

RATIO = 1.01  # each bin's upper edge over its lower edge
FLOOR = 1e-7  # s: 0.1 µs
CEIL = 1e4  # s
_INV_LOG_RATIO = 1.0 / math.log(RATIO)
BINS = int(math.ceil(math.log(CEIL / FLOOR) * _INV_LOG_RATIO)) + 2  # + underflow, overflow
_SQRT_RATIO = math.sqrt(RATIO)
EXACT_KEPT = 4096  # values kept as they are before the bins take over


class LogHistogram:
    """Durations (s) in fixed memory: ``n``, ``min``, ``max`` exact, ``quantile(p)`` exact
    up to ``EXACT_KEPT`` values and within 0.5 % past them (see the module docstring)."""

    __slots__ = ("values", "bins", "n", "min", "max")

    def __init__(self) -> None:
        self.values: array | None = array("d")  # the first EXACT_KEPT, then None
        self.bins: array | None = None  # made when the values are full
        self.n = 0
        self.min: float | None = None
        self.max: float | None = None

    def __len__(self) -> int:
        return self.n

    def add(self, v: float) -> None:
        """Count one value (a NaN is not counted)."""
        if v != v:
            return
        self.n += 1
        if self.min is None or v < self.min:
            self.min = v
        if self.max is None or v > self.max:
            self.max = v
        values = self.values
        if values is not None:
            if len(values) < EXACT_KEPT:
                values.append(v)
                return
            self.bins = array("Q", bytes(8 * BINS))
            self.values = None
            for x in values:
                self._bin(x)
        self._bin(v)

    def _bin(self, v: float) -> None:
        if v <= FLOOR:
            i = 0
        elif v > CEIL:
            i = BINS - 1
        else:
            i = min(BINS - 2, int(math.log(v / FLOOR) * _INV_LOG_RATIO) + 1)
        self.bins[i] += 1

    def quantile(self, p: float) -> float | None:
        """The ``p``-th percentile (0..100) at the rank ``int(p / 100 * n)``; None if empty."""
        n = self.n
        if n == 0 or self.min is None or self.max is None:
            return None
        rank = min(n - 1, max(0, int(p / 100.0 * n)))
        if self.values is not None:
            return sorted(self.values)[rank]
        if rank == 0:
            return self.min
        if rank == n - 1:
            return self.max
        seen = 0
        i = 0
        for c in self.bins:
            seen += c
            if seen > rank:
                break
            i += 1
        if i == 0:
            v = self.min
        elif i == BINS - 1:
            v = self.max
        else:
            v = FLOOR * RATIO ** (i - 1) * _SQRT_RATIO
        return min(self.max, max(self.min, v))

"""When a sensor samples (its rate, with jitter) and when its sample arrives (latency).

``SampleClock`` fires at nominal instants ``t0 + k / rate`` each displaced by a Gaussian
jitter (clipped to +-0.4 period so samples never reorder); nominal instants are counted,
not accumulated, so the rate does not drift. In a fixed-step loop a sample is taken at the
first step at or after its jittered instant, so the jitter is seen quantised to the step.
``DelayLine`` holds samples until they are ``latency`` old.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Any

from dynamics.sensors.noise import NoiseStream

_EPS = 1e-9  # s: float slack when comparing loop times with due times


class SampleClock:
    """Says whether a sample is due at loop time ``t``."""

    __slots__ = ("period", "jitter_s", "_stream", "_t0", "_k", "_next")

    def __init__(self, rate_hz: float, jitter_s: float, stream: NoiseStream, t0: float = 0.0):
        if not rate_hz > 0.0:
            raise ValueError(f"sensor rate must be > 0 Hz, got {rate_hz!r}")
        if jitter_s < 0.0:
            raise ValueError(f"sensor jitter must be >= 0 s, got {jitter_s!r}")
        self.period = 1.0 / rate_hz
        self.jitter_s = jitter_s
        self._stream = stream
        self._t0 = t0
        self._k = 0
        self._next = t0

    @property
    def next_due(self) -> float:
        """The next sample instant, s."""
        return self._next

    def due(self, t: float) -> bool:
        """True once per sample instant, at the first call with ``t`` at or past it."""
        if t + _EPS < self._next:
            return False
        # Skip instants the loop has already passed (a loop slower than the sensor).
        k = max(self._k + 1, math.floor((t - self._t0) / self.period + _EPS) + 1)
        self._k = k
        nominal = self._t0 + k * self.period
        if self.jitter_s > 0.0:
            lim = 0.4 * self.period
            j = self.jitter_s * self._stream.normal()
            nominal += min(max(j, -lim), lim)
        self._next = nominal
        return True


class DelayLine:
    """FIFO of samples (anything with a ``.t``) released once ``latency_s`` old."""

    __slots__ = ("latency_s", "_q")

    def __init__(self, latency_s: float) -> None:
        if latency_s < 0.0:
            raise ValueError(f"sensor latency must be >= 0 s, got {latency_s!r}")
        self.latency_s = latency_s
        self._q: deque[Any] = deque()

    def push(self, sample: Any) -> None:
        """Queue a sample for release after the latency."""
        self._q.append(sample)

    def pop(self, t: float) -> Any | None:
        """The newest sample stamped at or before ``t - latency`` not yet returned, else None.

        Older released samples that were never returned are dropped (a loop slower than
        the sensor sees only the newest).
        """
        q = self._q
        out = None
        limit = t - self.latency_s + _EPS
        while q and q[0].t <= limit:
            out = q.popleft()
        return out

    def __len__(self) -> int:
        return len(self._q)


class SensorTiming:
    """A sensor's clock and delay line together, built from its rate, jitter and latency."""

    __slots__ = ("clock", "delay")

    def __init__(self, rate_hz: float, latency_s: float, jitter_s: float, stream: NoiseStream):
        self.clock = SampleClock(rate_hz, jitter_s, stream)
        self.delay = DelayLine(latency_s)


class TimedSensor:
    """Base of the sensor models: ``poll`` samples on the sensor's own clock and hands a
    sample over once its latency has elapsed. A subclass sets ``timing`` and defines
    ``sample(t, *inputs)``."""

    timing: SensorTiming

    def sample(self, t: float, *inputs, **options):
        """One sample at time ``t`` from the true ``inputs``."""
        raise NotImplementedError

    def due_at(self, t: float) -> bool:
        """Whether ``poll`` at loop time ``t`` takes a sample (asks, changes nothing)."""
        return t + _EPS >= self.timing.clock.next_due

    def poll(self, t: float, *inputs, **options):
        """Sample if due at loop time ``t`` (inputs as for ``sample``); return the sample
        whose latency has elapsed, or None."""
        timing = self.timing
        if timing.clock.due(t):
            timing.delay.push(self.sample(t, *inputs, **options))
        return timing.delay.pop(t)

    def poll_with(self, t: float, inputs: Callable[[], tuple]):
        """``poll`` with its inputs from ``inputs()``, called only when a sample is taken."""
        timing = self.timing
        if timing.clock.due(t):
            timing.delay.push(self.sample(t, *inputs()))
        return timing.delay.pop(t)

"""The chores a run does by the clock, besides ticking: pushing its logs to their files,
keeping the time-base floor file ahead of what was sent, and the status line.

A real-time run does them in the slack before a deadline, one at a time
(``ClockChores.run_one_due``); a lockstep or fast run after every tick, by sim time as
well (``ClockChores.after_tick``), since it outpaces the wall clock.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

TIME_FLOOR_FILE = ".time_usec_floor"
FLUSH_S = 0.5  # logs pushed to their files at least this often (wall clock)
FLOOR_S = 0.5  # the time-base floor file rewritten this often
STATUS_S = 1.0  # the status line printed this often
MAX_FLOOR_US = 2**62  # far beyond any clock (146,000 years), far below uint64's end
MAX_FLOOR_AHEAD_US = 366 * 86400 * 10**6  # a floor this far past the monotonic clock is corrupt
MAX_FLOOR_FILE_BYTES = 64


def time_base_us(floor_path: Path, dt_us: int) -> int:
    """The run's first time_usec (see ``time_base``)."""
    return time_base(floor_path, dt_us)[0]


def time_base(floor_path: Path, dt_us: int) -> tuple[int, str | None]:
    """(the run's first time_usec, what was wrong with the floor file or None).

    The first time_usec is this machine's monotonic clock (µs since it booted, like a
    flight controller's own boot clock, so PX4's time_boot_ms stays small and readable),
    but never below the last run's floor.

    A lockstep run gets ahead of the wall clock, so a new run against the same SITL
    would otherwise start behind where the last one ended; the floor file (written by
    each run in its log folder) keeps time_usec increasing across runs. A floor that is
    not a whole number, negative, beyond 2^62 or more than a year ahead of the clock is
    corrupt: it is ignored (and replaced by the run) and the problem returned.
    """
    base = int(time.monotonic() * 1e3) * 1000
    try:
        with open(floor_path, "rb") as f:
            raw = f.read(MAX_FLOOR_FILE_BYTES + 1)
    except FileNotFoundError:
        return base, None
    except OSError as exc:
        return base, f"cannot read {floor_path}: {exc.strerror}"
    try:
        text = raw.decode("ascii").strip()
        floor = int(text) if len(raw) <= MAX_FLOOR_FILE_BYTES else None
    except (UnicodeDecodeError, ValueError):
        floor = None
    if floor is None:
        shown = raw[:24].decode("ascii", "backslashreplace")
        return base, f"{floor_path}: not a time in µs ({shown!r}); ignored and replaced"
    if not 0 <= floor <= MAX_FLOOR_US or floor > base + MAX_FLOOR_AHEAD_US:
        return base, (
            f"{floor_path}: time floor {floor} µs is out of range (0 to 2^62, and at most a "
            f"year ahead of the clock at {base} µs); ignored and replaced"
        )
    return max(base, floor + dt_us), None


class TimeFloor:
    """The time-base floor file of a log folder, kept ahead of every time_usec sent."""

    def __init__(self, path: Path, dt_us: int) -> None:
        self.path = path
        self.dt_us = dt_us
        self.written_at = 0.0  # monotonic clock of the last write
        self.written_tick = 0  # the tick of the last write

    def write(self, value: int) -> None:
        """Replace the floor with ``value`` (µs), atomically; a read-only folder is no error."""
        try:
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(f"{value}\n")
            os.replace(tmp, self.path)
        except OSError:
            pass  # a read-only log folder only loses the guarantee across runs

    def keep_ahead(self, tick: int, time_usec: int) -> None:
        """Rewrite the floor if FLOOR_S has passed, so a run killed now is still behind it."""
        now = time.monotonic()
        if now - self.written_at < FLOOR_S:
            return
        # ahead by twice the sim time run since the last write, plus a second: a run
        # killed before the next write has still sent less than that
        ahead = 2 * (tick - self.written_tick) * self.dt_us + 1_000_000
        self.written_at = now
        self.written_tick = tick
        self.write(time_usec + ahead)


class ClockChores:
    """Flushing, the time floor and the status line of one run, each when it is due."""

    def __init__(
        self,
        flush: Callable[[], None],
        floor: TimeFloor,
        status_line: Callable[[float], None] | None,
        flush_every_ticks: int,
    ) -> None:
        self.flush = flush
        self.floor = floor
        self.status_line = status_line  # None: no status line (--quiet)
        self.flush_every_ticks = flush_every_ticks
        self.flushed_at = time.monotonic()
        self.status_at = 0.0  # perf_counter of the last status line

    def status(self) -> None:
        """Print the status line if STATUS_S has passed since the last one."""
        now = time.perf_counter()
        if self.status_line is None or now - self.status_at < STATUS_S:
            return
        self.status_at = now
        self.status_line(now)

    def run_one_due(self, now: float, grace: float, tick: int, time_usec: int) -> bool:
        """Run the first chore due ``grace`` s ago or more; True if one ran (real time)."""
        if now - self.flushed_at >= FLUSH_S + grace:
            self.flushed_at = now
            self.flush()
            return True
        if now - self.floor.written_at >= FLOOR_S + grace:
            self.floor.keep_ahead(tick, time_usec)
            return True
        if self.status_line is not None and time.perf_counter() - self.status_at >= (
            STATUS_S + grace
        ):
            self.status()
            return True
        return False

    def after_tick(self, tick: int, time_usec: int) -> None:
        """Lockstep and fast runs: the chores after every tick, by sim time too."""
        if tick % self.flush_every_ticks == 0:
            # a lockstep run outpaces the wall clock, and a run killed at sim time T
            # must leave logs readable to within a second of T
            self.flush()
        self.floor.keep_ahead(tick, time_usec)
        self.status()

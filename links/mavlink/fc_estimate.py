"""The flight computer's latest altitude estimate, from its telemetry, for the live display.

Fed every decoded message of the FC link and of its telemetry port. The height above its
origin is taken, in this preference, from LOCAL_POSITION_NED (-z), ALTITUDE
(altitude_local) or GLOBAL_POSITION_INT (relative_alt, mm): once a preferred source has
been seen the others are not mixed in. A value that is not finite or is beyond
``ALT_LIMIT_M`` is refused and counted, never shown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from links.mavlink.wire import mavlink

ALT_LIMIT_M = 1.0e6  # beyond this an altitude is not an estimate but a broken number
_SOURCES = {
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0,
    mavlink.MAVLINK_MSG_ID_ALTITUDE: 1,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 2,
}
WATCHED = frozenset(_SOURCES)


@dataclass(frozen=True, slots=True)
class AltitudeEstimate:
    """One altitude estimate: metres above the FC's origin (up), the FC's own time
    stamp in µs (time_boot_ms x 1000 when ``ms_clock``, else time_usec), and our clock
    when it arrived."""

    altitude_m: float
    fc_time_us: int
    received_at: float
    source: str
    ms_clock: bool


class EstimateWatch:
    """Keeps the newest altitude estimate (``latest``); counts what it refused."""

    def __init__(self) -> None:
        self.latest: AltitudeEstimate | None = None
        self._rank = len(_SOURCES)  # the best source seen so far
        self.taken = 0
        self.refused = 0

    def feed(self, m: mavlink.MAVLink_message, received_at: float) -> None:
        """Take ``m`` if it carries an altitude estimate (anything else is ignored)."""
        rank = _SOURCES.get(m.get_msgId())
        if rank is None or rank > self._rank:
            return
        try:
            if rank == 0:
                alt, t_us = -float(m.z), int(m.time_boot_ms) * 1000
            elif rank == 1:
                alt, t_us = float(m.altitude_local), int(m.time_usec)
            else:
                alt, t_us = float(m.relative_alt) * 1e-3, int(m.time_boot_ms) * 1000
        except (TypeError, ValueError, OverflowError):
            self.refused += 1
            return
        if not math.isfinite(alt) or abs(alt) > ALT_LIMIT_M:
            self.refused += 1
            return
        self._rank = rank
        self.taken += 1
        self.latest = AltitudeEstimate(alt, t_us, received_at, m.get_type(), rank != 1)

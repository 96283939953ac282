"""Session time of a flight computer's own time stamp in a lockstep run.

In lockstep the flight computer's clock is the HIL_SENSOR time_usec the run sent it, so
its stamps map to session time exactly: ``(time_usec - time_base_us) / 1e6``, or for a
``time_boot_ms`` stamp (a uint32 that wraps) the same in milliseconds.
"""

from __future__ import annotations

MS_WRAP = 2**32  # time_boot_ms is a uint32


def lockstep_session_time(stamp: int, time_base_us: int, ms_clock: bool) -> float:
    """Session time (s) of the FC stamp ``stamp``: time_boot_ms when ``ms_clock``, else
    time_usec; ``time_base_us`` is the run's (the time_usec of session time 0)."""
    if ms_clock:
        return ((stamp - time_base_us / 1000.0) % MS_WRAP) / 1000.0
    return (stamp - time_base_us) * 1e-6

"""The flight computer's own clock paired with the run's, for a real-time (not lockstep) run.

Every HIL_ACTUATOR_CONTROLS carries the FC's clock (time_usec: PX4's hrt_absolute_time,
the clock its ULog is stamped with) and the tlog stamps it with ours (the run's monotonic
clock) on arrival: ``rx = offset + (1 + drift) * fc + latency``, latency >= 0. The
least-delayed answers bound the map from below, so the map is fitted to the lower envelope:
the answers are cut into bins of ``BIN_S`` (of FC time), the one with the smallest
``rx - fc`` taken from each, and a line fitted through those (offset and drift; with fewer
than ``MIN_BINS`` bins, the smallest ``rx - fc`` as a constant offset). Our monotonic clock
then maps to session time through the state log's ``mono_s``.

The result is late by the smallest one-way latency of the link, which no timestamp shows;
it is at most the smallest round trip. The uncertainty stated is that bound (the median
round trip when only that is known) plus the envelope's scatter about the line (RMS).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.errors import UserError

BIN_S = 0.5
MIN_BINS = 4
MIN_ANSWERS = 10


@dataclass(frozen=True)
class ClockPairing:
    """FC time (µs) to our monotonic clock (s): ``mono = offset_s + (1 + drift) * fc_s``."""

    offset_s: float
    drift: float
    scatter_s: float  # RMS of the envelope about the line
    latency_bound_s: float  # the smallest round trip (or the median: see ``latency_source``)
    latency_source: str
    answers: int
    fc_span_s: tuple[float, float]  # FC time of the first and last answer

    @property
    def uncertainty_s(self) -> float:
        """How far an FC time put on our clock may be off (s): latency bound plus scatter."""
        return self.latency_bound_s + self.scatter_s

    def mono_of(self, fc_us: np.ndarray) -> np.ndarray:
        """Our monotonic clock (s) at FC times ``fc_us`` (µs)."""
        fc_s = np.asarray(fc_us, dtype=np.float64) * 1e-6
        return self.offset_s + (1.0 + self.drift) * fc_s

    def session_time(self, fc_us: np.ndarray, mono_s: np.ndarray, t_s: np.ndarray) -> np.ndarray:
        """Session time (s) of FC times ``fc_us`` (µs), through the state log's ``mono_s``
        and ``t_s``; outside the run infinitely far, so never scored."""
        return np.interp(self.mono_of(fc_us), mono_s, t_s, left=-np.inf, right=np.inf)

    def figures(self) -> dict:
        """The pairing's own figures, for an alignment's JSON."""
        return {
            "fc_clock_offset_s": self.offset_s,
            "fc_clock_drift_ppm": self.drift * 1e6,
            "pairing_answers": self.answers,
            "pairing_scatter_s": self.scatter_s,
            "latency_bound_s": self.latency_bound_s,
        }

    def detail(self) -> str:
        """How the pairing was made, in words, for the report."""
        return (
            f"FC clock paired with ours by {self.answers} HIL_ACTUATOR_CONTROLS time_usec in "
            f"the tlog (lower envelope of receive - FC time, {BIN_S:g} s bins): offset "
            f"{self.offset_s:.6f} s, drift {self.drift * 1e6:+.1f} ppm, scatter "
            f"{self.scatter_s * 1e3:.3f} ms; late by the link's one-way latency, at most the "
            f"{self.latency_source} round trip {self.latency_bound_s * 1e3:.3f} ms; then our "
            "clock to session time through the state log's mono_s"
        )


def pair_from_answers(
    rx_s: np.ndarray, fc_us: np.ndarray, latency_bound_s: float, latency_source: str
) -> ClockPairing:
    """The pairing from answers received at ``rx_s`` (our clock, s) stamped ``fc_us``."""
    rx = np.asarray(rx_s, dtype=np.float64)
    fc = np.asarray(fc_us, dtype=np.float64) * 1e-6
    keep = np.isfinite(rx) & np.isfinite(fc)
    rx, fc = rx[keep], fc[keep]
    if len(rx) < MIN_ANSWERS:
        raise UserError(
            f"only {len(rx)} HIL_ACTUATOR_CONTROLS in the tlog: too few to pair the flight "
            f"computer's clock with the run's (at least {MIN_ANSWERS})"
        )
    order = np.argsort(fc, kind="stable")
    rx, fc = rx[order], fc[order]
    gap = rx - fc
    bins = np.floor((fc - fc[0]) / BIN_S).astype(np.int64)
    edges = np.flatnonzero(np.diff(bins)) + 1
    env_fc, env_gap = [], []
    for idx in np.split(np.arange(len(fc)), edges):
        j = idx[np.argmin(gap[idx])]
        env_fc.append(fc[j])
        env_gap.append(gap[j])
    ef, eg = np.asarray(env_fc), np.asarray(env_gap)
    if len(ef) >= MIN_BINS:
        slope, icpt = np.polyfit(ef - ef[0], eg, 1)
        resid = eg - (icpt + slope * (ef - ef[0]))
        offset = icpt - slope * ef[0]
        drift = float(slope)
        scatter = float(np.sqrt(np.mean(resid * resid)))
    else:
        offset, drift, scatter = float(np.min(gap)), 0.0, 0.0
    lb = latency_bound_s
    if not math.isfinite(lb):
        # no round trip measured: the median delay above the envelope, a typical latency
        fit = offset + drift * fc
        lb, latency_source = float(np.median(gap - fit)), "(none measured; median excess delay)"
    return ClockPairing(
        float(offset),
        drift,
        scatter,
        lb,
        latency_source,
        int(len(rx)),
        (float(fc[0]), float(fc[-1])),
    )


def pair_from_tlog(tlog: Path, round_trip_ms: dict | None) -> ClockPairing:
    """The pairing from a run's tlog: the FC's HIL_ACTUATOR_CONTROLS (any sender but the
    run itself) with their receive stamps; ``round_trip_ms`` the run summary's."""
    from pymavlink import mavutil

    if not tlog.is_file():
        raise UserError(f"{tlog.parent}: no telemetry.tlog to pair the flight computer's clock")
    try:
        mlog = mavutil.mavlink_connection(str(tlog), robust_parsing=True)
    except OSError as exc:
        raise UserError(f"{tlog}: unreadable: {exc.strerror}") from None
    rx, fc, ours = [], [], set()
    try:
        while True:
            m = mlog.recv_match(type=["HIL_ACTUATOR_CONTROLS", "HIL_SENSOR"])
            if m is None:
                break
            src = (m.get_srcSystem(), m.get_srcComponent())
            if m.get_type() == "HIL_SENSOR":
                ours.add(src)
            elif src not in ours:
                rx.append(m._timestamp)
                fc.append(m.time_usec)
    finally:
        mlog.close()
    bound, source = round_trip_bound(round_trip_ms)
    return pair_from_answers(np.asarray(rx), np.asarray(fc), bound, source)


def round_trip_bound(round_trip_ms: dict | None) -> tuple[float, str]:
    """The one-way latency bound (s) from the run summary's ``round_trip_ms``: its
    smallest round trip, else its median; NaN when neither is there."""
    rt = round_trip_ms or {}
    if isinstance(rt.get("min"), (int, float)):
        return rt["min"] / 1000.0, "smallest"
    if isinstance(rt.get("p50"), (int, float)):
        return rt["p50"] / 1000.0, "median"
    return float("nan"), "(unknown)"

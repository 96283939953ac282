"""Servo and bus health: events, the per-servo fault watch, and the abort exception.

A servo is *faulted* while any of these holds: no Status yet ``feedback_timeout_s`` after
the watch started (``feedback-missing``); the last Status older than that
(``feedback-stale``); no NodeStatus for ``node_offline_s``, or its mode OFFLINE
(``node-offline``); NodeStatus health ERROR or CRITICAL (``node-health``); measured and
commanded apart by more than ``tracking_error`` for ``tracking_timeout_s`` (``tracking``:
stuck, slow, wrong sign); the median of the last 25 absolute second differences of the
Status positions above ``noise`` (``feedback-noisy``); the bus off (``bus-off``); a Status
with an impossible number (a position not finite or outside the travel, see
``links.can.value_check``) within the last ``INVALID_HOLD_S`` (``feedback-invalid``: such a
Status is never taken as the position). Each fault is logged when it appears and again
(``recovered``) when it clears.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from links.can.codec import HEALTH_ERROR, HEALTH_NAMES, MODE_NAMES, MODE_OFFLINE, MODE_OPERATIONAL

FEEDBACK_MISSING = "feedback-missing"
FEEDBACK_STALE = "feedback-stale"
FEEDBACK_NOISY = "feedback-noisy"
FEEDBACK_INVALID = "feedback-invalid"
TRACKING = "tracking"
NODE_OFFLINE = "node-offline"
NODE_HEALTH = "node-health"
BUS_OFF = "bus-off"
REVERSED = "reversed"  # the servo moves the other way (wrong sign, a miswired servo)
FAULT_KINDS = (
    FEEDBACK_MISSING,
    FEEDBACK_STALE,
    FEEDBACK_NOISY,
    FEEDBACK_INVALID,
    TRACKING,
    NODE_OFFLINE,
    NODE_HEALTH,
    BUS_OFF,
    REVERSED,
)
# events that do not by themselves fault a servo
RECOVERED = "recovered"
NODE_WARNING = "node-warning"
NODE_MODE = "node-mode"
NODE_RESTART = "node-restart"
ERROR_FRAMES = "error-frames"
BUS_STATE = "bus-state"
TX_ERROR = "tx-error"
NODE_ID_COLLISION = "node-id-collision"
SECOND_COMMANDER = "second-commander"
COMMANDER = "commander"
MAPPING = "mapping"
POLICY = "policy"

_REVERSE_MIN = math.radians(0.5)  # smaller commands are within backlash and deadband
_NOISE_WINDOW = 25  # long enough that a step transient (a few samples) cannot dominate
# a servo that reported an impossible value stays faulted this long after the last one:
# one bad frame is not followed by instant trust, and alternating frames do not flap
INVALID_HOLD_S = 0.5


@dataclass(frozen=True, slots=True)
class HealthEvent:
    """Something that happened on the bus or to one servo (``servo`` None: the bus)."""

    t: float
    servo: str | None
    kind: str
    detail: str = ""

    def __str__(self) -> str:
        who = self.servo if self.servo is not None else "bus"
        return f"t={self.t:.3f} s {who}: {self.kind}" + (f" ({self.detail})" if self.detail else "")


class ServoFaultAbort(RuntimeError):
    """A servo fault under ``on_fault = "abort"``: the run should stop cleanly."""

    def __init__(self, event: HealthEvent):
        self.event = event
        super().__init__(f"servo fault, run aborted: {event}")


class ServoWatch:
    """Fault detection for one servo, fed with its Status and NodeStatus as they arrive."""

    __slots__ = (
        "name",
        "feedback_timeout",
        "node_offline_s",
        "tracking_error",
        "tracking_timeout",
        "noise",
        "t_start",
        "t_status",
        "t_node",
        "health",
        "mode",
        "uptime",
        "position",
        "_track_since",
        "_reverse_since",
        "_p1",
        "_p2",
        "_d2",
        "_median",
        "active",
        "bus_off",
        "t_invalid",
        "invalid_detail",
        "invalid_count",
    )

    def __init__(
        self,
        name: str,
        feedback_timeout: float,
        node_offline_s: float = 3.0,
        tracking_error: float = math.radians(3.0),
        tracking_timeout: float = 0.3,
        noise: float = math.radians(0.5),
    ):
        self.name = name
        self.feedback_timeout = feedback_timeout
        self.node_offline_s = node_offline_s
        self.tracking_error = tracking_error
        self.tracking_timeout = tracking_timeout
        self.noise = noise
        self.t_start: float | None = None
        self.t_status: float | None = None
        self.t_node: float | None = None
        self.health: int | None = None
        self.mode: int | None = None
        self.uptime: int | None = None
        self.position = math.nan
        self._track_since: float | None = None
        self._reverse_since: float | None = None
        self._p1 = math.nan
        self._p2 = math.nan
        self._d2: deque[float] = deque(maxlen=_NOISE_WINDOW)
        self._median: float | None = None  # of ``_d2`` once it is full
        self.active: frozenset[str] = frozenset()
        self.bus_off = False
        self.t_invalid: float | None = None  # the last refused Status
        self.invalid_detail = ""
        self.invalid_count = 0

    def feedback_age(self, t: float) -> float:
        """Seconds since the last Status (inf before the first)."""
        return math.inf if self.t_status is None else t - self.t_status

    def on_status(self, t: float, position: float) -> None:
        """Take one position report at time ``t``."""
        if self.t_start is None:
            self.t_start = t
        self.t_status = t
        if math.isfinite(self._p1) and math.isfinite(self._p2):
            d2 = self._d2
            d2.append(abs(position - 2.0 * self._p1 + self._p2))
            if len(d2) == _NOISE_WINDOW:  # the window's median, once per Status
                self._median = sorted(d2)[_NOISE_WINDOW // 2]
        self._p2 = self._p1
        self._p1 = position
        self.position = position

    def on_invalid(self, t: float, detail: str) -> None:
        """A Status refused for an impossible value (never taken as the position)."""
        if self.t_start is None:
            self.t_start = t
        self.t_invalid = t
        self.invalid_detail = detail
        self.invalid_count += 1

    def on_node_status(self, t: float, health: int, mode: int, uptime: int, events: list) -> None:
        """Take one NodeStatus; health events go to ``events``."""
        if self.t_start is None:
            self.t_start = t
        if self.uptime is not None and uptime < self.uptime:
            events.append(
                HealthEvent(t, self.name, NODE_RESTART, f"uptime {self.uptime} -> {uptime} s")
            )
        if health != self.health and HEALTH_ERROR > health > 0:
            events.append(HealthEvent(t, self.name, NODE_WARNING, HEALTH_NAMES[health]))
        if mode != self.mode and mode not in (MODE_OPERATIONAL, MODE_OFFLINE):
            events.append(HealthEvent(t, self.name, NODE_MODE, MODE_NAMES.get(mode, str(mode))))
        self.t_node = t
        self.health = health
        self.mode = mode
        self.uptime = uptime

    def evaluate(self, t: float, commanded: float, events: list) -> bool:
        """Update the faults at ``t`` for the commanded servo angle (NaN: none); True if faulted."""
        if self.t_start is None:
            self.t_start = t
        faults = []  # in the order of FAULT_KINDS' checks; a set only when they change
        t_status = self.t_status
        fresh = False
        if t_status is None:
            if t - self.t_start > self.feedback_timeout:
                faults.append(FEEDBACK_MISSING)
        elif t - t_status > self.feedback_timeout:
            faults.append(FEEDBACK_STALE)
        else:
            fresh = True
        last_node = self.t_node if self.t_node is not None else self.t_start
        if t - last_node > self.node_offline_s or self.mode == MODE_OFFLINE:
            faults.append(NODE_OFFLINE)
        if self.health is not None and self.health >= HEALTH_ERROR:
            faults.append(NODE_HEALTH)
        if self.bus_off:
            faults.append(BUS_OFF)
        if self.t_invalid is not None and t - self.t_invalid < INVALID_HOLD_S:
            faults.append(FEEDBACK_INVALID)
        known = fresh and commanded - commanded == 0.0  # a finite command to compare with
        pos = self.position
        if known and abs(commanded - pos) > self.tracking_error:
            if self._track_since is None:
                self._track_since = t
            if t - self._track_since > self.tracking_timeout:
                faults.append(TRACKING)
        else:
            self._track_since = None
        # a reversed servo can stay inside the tracking band when commands are small: flag
        # a measured angle of the opposite sign and at least half the commanded size
        if (
            known
            and abs(commanded) > _REVERSE_MIN
            and commanded * pos < 0.0
            and abs(pos) > 0.5 * abs(commanded)
        ):
            if self._reverse_since is None:
                self._reverse_since = t
            if t - self._reverse_since > self.tracking_timeout:
                faults.append(REVERSED)
        else:
            self._reverse_since = None
        median = self._median
        if fresh and self.noise > 0.0 and median is not None and median > self.noise:
            faults.append(FEEDBACK_NOISY)
        if not faults and not self.active:
            return False
        new = frozenset(faults)
        if new != self.active:
            for kind in FAULT_KINDS:
                if kind in new and kind not in self.active:
                    events.append(HealthEvent(t, self.name, kind, self._detail(kind, t, commanded)))
                elif kind in self.active and kind not in new:
                    events.append(HealthEvent(t, self.name, RECOVERED, kind))
            self.active = new
        return bool(new)

    def _detail(self, kind: str, t: float, commanded: float) -> str:
        if kind == FEEDBACK_MISSING:
            return f"no Status in {t - self.t_start:.3f} s"
        if kind == FEEDBACK_STALE:
            return f"last Status {t - self.t_status:.3f} s ago"
        if kind == NODE_OFFLINE:
            if self.mode == MODE_OFFLINE:
                return "NodeStatus mode OFFLINE"
            return "no NodeStatus" + (
                "" if self.t_node is None else f" for {t - self.t_node:.1f} s"
            )
        if kind == NODE_HEALTH:
            return f"NodeStatus health {HEALTH_NAMES[min(self.health, 3)]}"
        if kind == TRACKING:
            return (
                f"commanded {math.degrees(commanded):.2f} deg, measured"
                f" {math.degrees(self.position):.2f} deg"
            )
        if kind == REVERSED:
            return (
                f"commanded {math.degrees(commanded):+.2f} deg, measured"
                f" {math.degrees(self.position):+.2f} deg: moving the other way"
            )
        if kind == FEEDBACK_INVALID:
            return self.invalid_detail
        if kind == FEEDBACK_NOISY:
            median = sorted(self._d2)[_NOISE_WINDOW // 2]
            return f"median second difference {math.degrees(median):.2f} deg"
        return ""

"""A mission's pending events, queued so that a tick touches only the events now due.

Each condition kind has its own order (``heapq``): session times ("after start + 0.5",
"after arm + 1" once armed), flight times ("t = 3.2", "after launch + 1", "after burnout
+ 0.5" once there was a burnout), and per quantity and comparison the threshold
("altitude > 1500": the lowest threshold first; "mach < 0.5": the highest first). A
tick pops what its clock or quantity has passed, never scanning the rest. What is due in
one tick fires in file order, as the events are written.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable

from hil.missions.mission_file import MissionEvent

# the flight events an "after <ref> + x" waits for before its time is known
FLIGHT_REFS = ("burnout", "apogee", "main", "rail_exit")


class EventQueue:
    """The events not yet fired, by when they can next be due."""

    def __init__(self, events: tuple[MissionEvent, ...]) -> None:
        self._session: list[tuple[float, int, MissionEvent]] = []  # session time
        self._flight: list[tuple[float, int, MissionEvent]] = []  # flight time
        self._waiting: dict[str, list[MissionEvent]] = {"arm": [], **{r: [] for r in FLIGHT_REFS}}
        # (quantity, op) -> heap of (key, index, event); the key is -value for < and <=
        self._compare: dict[tuple[str, str], list[tuple[float, int, MissionEvent]]] = {}
        for ev in events:
            c = ev.when
            if c.kind == "after" and c.ref == "start":
                self._session.append((c.value, ev.index, ev))
            elif c.kind == "time":
                self._flight.append((c.value, ev.index, ev))
            elif c.kind == "after" and c.ref == "launch":
                self._flight.append((0.0 + c.value, ev.index, ev))
            elif c.kind == "after":
                self._waiting[c.ref].append(ev)
            else:
                key = -c.value if c.op in ("<", "<=") else c.value
                self._compare.setdefault((c.ref, c.op), []).append((key, ev.index, ev))
        for heap in (self._session, self._flight, *self._compare.values()):
            heapq.heapify(heap)

    def due(
        self,
        t_session: float,
        armed_at: float | None,
        flight_t: float | None,
        ref: Callable[[str], float | None],
        quantity: Callable[[str], float],
    ) -> list[MissionEvent]:
        """Take the events due now, in file order. ``flight_t`` is None before launch (then
        only session-time events are due); ``ref(name)`` is a flight event's time (None
        until it happened), ``quantity(name)`` a per-tick quantity's value now."""
        if armed_at is not None and self._waiting["arm"]:
            for ev in self._waiting["arm"]:
                heapq.heappush(self._session, (armed_at + ev.when.value, ev.index, ev))
            self._waiting["arm"] = []
        out = _pop_until(self._session, t_session)
        if flight_t is not None:
            for name in FLIGHT_REFS:
                if self._waiting[name] and (at := ref(name)) is not None:
                    for ev in self._waiting[name]:
                        heapq.heappush(self._flight, (at + ev.when.value, ev.index, ev))
                    self._waiting[name] = []
            out += _pop_until(self._flight, flight_t)
            for (name, op), heap in self._compare.items():
                if heap:
                    out += _crossed(heap, op, quantity(name))
        out.sort(key=lambda ev: ev.index)
        return out


def _pop_until(heap: list, now: float) -> list[MissionEvent]:
    """The events whose time is at or before ``now``."""
    out = []
    while heap and now >= heap[0][0]:
        out.append(heapq.heappop(heap)[2])
    return out


def _crossed(heap: list, op: str, v: float) -> list[MissionEvent]:
    """The events whose comparison ``v op value`` holds (NaN holds none)."""
    out = []
    while heap:
        key = heap[0][0]
        value = -key if op in ("<", "<=") else key
        holds = {">": v > value, ">=": v >= value, "<": v < value, "<=": v <= value}[op]
        if not holds:
            break
        out.append(heapq.heappop(heap)[2])
    return out

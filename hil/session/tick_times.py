"""What each stage of a tick costs: the loop's own work, split by the tick's stages.

``Session.tick`` times every stage with ``time.perf_counter`` (about 0.1 us a reading,
the vDSO clock) and hands the durations to ``TickTimes.add``. A stage may split its own
time into parts with a ``parts()`` method giving ``(name, seconds)`` of its last run
(the servos stage: CAN out, the loopback servos, CAN in, servo health; the sensors stage:
the sensor models and the MAVLink send); what the parts leave of the stage's time is
shown under the stage's own name. Kept per part: the total and the largest, and the
total over the *slow* ticks, those whose own work took at least ``slow_s`` (default: the
period): the stages that make a tick late. The whole tick's work goes into a
``LogHistogram`` (p50, p99, max in fixed memory).

The *top* ticks are those at or above the p99 of the ticks so far (the threshold is
refreshed every ``TOP_EVERY`` ticks, from the histogram): what the p99 is made of. For
them each stage's mean is kept, and how often the stage was the tick's largest
(``top_largest``: the stage that dominated). ``cpu`` (optional, to ``add``) is the
tick's CPU time (``time.thread_time``): what the loop's thread itself ran, without the
time the hypervisor or a higher priority took from it (its mean and p99 in the summary).

This is the tick's wall time between the pacer's deadline and the next wait, not CPU
time: preemption or the hypervisor's steal during a tick shows here too (the run's
``realtime.machine`` says how much of that there was). A lockstep tick's "sensors out"
includes the wait for the flight computer's answer.
"""

from __future__ import annotations

from collections.abc import Sequence

from hil.session.quantiles import LogHistogram

TOP_EVERY = 1000  # ticks between refreshes of the top ticks' threshold (the p99)


class TickTimes:
    """Per-stage totals of the ticks so far (see the module docstring)."""

    def __init__(self, slow_s: float) -> None:
        self.slow_s = slow_s
        self.ticks = 0
        self.slow_ticks = 0
        self.work = LogHistogram()
        self.cpu = LogHistogram()
        self._cpu_sum = 0.0
        self.top_ticks = 0
        self._top_s = float("inf")  # no threshold before the first TOP_EVERY ticks
        self._names: list[str] = []
        self._index: dict[str, int] = {}
        self._sum: list[float] = []
        self._max: list[float] = []
        self._slow: list[float] = []
        self._top: list[float] = []
        self._top_largest: list[int] = []
        self._layout: tuple = ()
        self._scratch: list[float] = []

    def _slot(self, name: str) -> int:
        i = self._index.get(name)
        if i is None:
            i = self._index[name] = len(self._names)
            self._names.append(name)
            self._sum.append(0.0)
            self._max.append(0.0)
            self._slow.append(0.0)
            self._top.append(0.0)
            self._top_largest.append(0)
            self._scratch.append(0.0)
        return i

    def layout(self, stages: Sequence) -> tuple:
        """For each stage: (its slot, its ``parts`` method or None); rebuilt when the
        list of stages changes."""
        key = tuple(id(s) for s in stages)
        if self._layout and self._layout[0] == key:
            return self._layout[1]
        rows = []
        for s in stages:
            parts = getattr(s, "parts", None)
            rows.append((self._slot(s.name), parts))
            for name, _ in parts() if parts is not None else ():
                self._slot(name)  # listed just after their stage
        self._layout = (key, tuple(rows))
        return self._layout[1]

    def add(self, rows: tuple, durations: Sequence[float], cpu: float | None = None) -> None:
        """One tick: each stage's duration (s), in the order of ``layout``'s rows; ``cpu``
        the tick's CPU time (s), if measured."""
        scratch = self._scratch
        total = 0.0
        for (slot, parts), d in zip(rows, durations, strict=True):
            total += d
            if parts is not None:
                rest = d
                for name, p in parts():
                    j = self._index.get(name)
                    if j is None:
                        j = self._slot(name)
                        scratch = self._scratch
                    scratch[j] += p
                    rest -= p
                d = rest if rest > 0.0 else 0.0
            scratch[slot] += d
        self.ticks += 1
        self.work.add(total)
        if cpu is not None:
            self.cpu.add(cpu)
            self._cpu_sum += cpu
        if total >= self._top_s:
            self._add_top(scratch)
        if self.ticks % TOP_EVERY == 0:
            self._top_s = self.work.quantile(99)
        slow = total >= self.slow_s
        if slow:
            self.slow_ticks += 1
        sums, maxes, slows = self._sum, self._max, self._slow
        for i, v in enumerate(scratch):
            if v:
                sums[i] += v
                if v > maxes[i]:
                    maxes[i] = v
                if slow:
                    slows[i] += v
                scratch[i] = 0.0

    def _add_top(self, scratch: list[float]) -> None:
        """A top tick (see the module docstring): its split, and its largest stage."""
        self.top_ticks += 1
        top = self._top
        largest = 0
        for i, v in enumerate(scratch):
            top[i] += v
            if v > scratch[largest]:
                largest = i
        self._top_largest[largest] += 1

    def as_dict(self) -> dict:
        """The summary's ``tick_work``: the tick's own work (us: mean, p50, p99, max; its
        CPU time's mean and p99 when measured) and each stage's mean, largest, share, mean
        over the slow ticks and over the top ticks, and the top ticks it dominated, in
        running order."""
        n = self.ticks
        if not n:
            return {"ticks": 0}
        w = self.work
        total = sum(self._sum) or 1.0
        stages = []
        for i, name in enumerate(self._names):
            stages.append(
                {
                    "stage": name,
                    "mean_us": round(1e6 * self._sum[i] / n, 2),
                    "max_us": round(1e6 * self._max[i], 1),
                    "share_pct": round(100.0 * self._sum[i] / total, 1),
                    "slow_mean_us": (
                        round(1e6 * self._slow[i] / self.slow_ticks, 1) if self.slow_ticks else None
                    ),
                    "top_mean_us": (
                        round(1e6 * self._top[i] / self.top_ticks, 1) if self.top_ticks else None
                    ),
                    "top_largest": self._top_largest[i],
                }
            )
        cpu = self.cpu
        return {
            "ticks": n,
            "mean_us": round(1e6 * sum(self._sum) / n, 2),
            "p50_us": round(1e6 * w.quantile(50), 1),
            "p99_us": round(1e6 * w.quantile(99), 1),
            "max_us": round(1e6 * w.max, 1),
            "cpu_mean_us": round(1e6 * self._cpu_sum / cpu.n, 2) if cpu.n else None,
            "cpu_p99_us": round(1e6 * cpu.quantile(99), 1) if cpu.n else None,
            "slow_threshold_us": round(1e6 * self.slow_s, 1),
            "slow_ticks": self.slow_ticks,
            "top_threshold_us": round(1e6 * self._top_s, 1) if self.top_ticks else None,
            "top_ticks": self.top_ticks,
            "stages": stages,
        }


def heaviest(work: dict, n: int = 3, slow: bool = False) -> list[tuple[str, float]]:
    """The ``n`` stages that took the most time: (name, mean us a tick), over all ticks or
    (``slow``) over the slow ticks; stages under 1 us are left out."""
    key = "slow_mean_us" if slow else "mean_us"
    rows = [(s["stage"], s[key]) for s in work.get("stages", ()) if s.get(key)]
    rows = [r for r in rows if r[1] >= 1.0]
    rows.sort(key=lambda r: -r[1])
    return rows[:n]

"""Real-time pacing: a deadline scheduler (sleep, then spin the last fraction) with stats.

Where the stalls of a real-time run come from, and what is done about each:

- the kernel's timer slack (50 µs by default) and wake-up latency make ``sleep`` late:
  ``set_timer_slack`` asks Linux for 1 µs of slack (here: median overshoot 82 -> 27 µs),
  so the spin margin before each deadline goes to scheduling delay, not timer slack
  (a shorter margin measured worse on a loaded 2-core machine);
- the garbage collector stops the world for a collection whenever enough container
  objects have been allocated; ``QuietGc`` freezes everything built before the loop
  (numpy, scipy, the model) out of the collector's sight and runs small gen-0/1
  collections in the slack before a deadline instead;
- the periodic work of a run (flushes, the time-floor file, the status line) is handed to
  ``wait`` as ``idle`` and done in that slack, one piece per tick.

What is left on a busy machine is the scheduler: a tick preempted mid-step, or a sleep
woken milliseconds late because both cores are taken. Only priority helps there:
``acquire_realtime`` asks for SCHED_FIFO at a modest priority (below the kernel's
interrupt threads at 50, so the network still gets serviced), locks the process's memory
(no page fault mid-tick) and pins the loop's thread to the core it runs on, each where
the machine permits it, and says what it got.
"""

from __future__ import annotations

import ctypes
import gc
import os
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from hil.session.quantiles import LogHistogram

# real time counts as held when at most this share of ticks overran and the 99th
# percentile of lateness stays under this: a flight computer then sees its sensor data
# at the rate and phase it expects (a missed deadline delays a whole HIL_SENSOR)
HELD_MAX_OVERRUN_PCT = 1.0
HELD_MAX_P99_LATENESS_US = 1000.0
_PR_SET_TIMERSLACK = 29
_PR_GET_TIMERSLACK = 30


def set_timer_slack(ns: int) -> int | None:
    """Set this thread's Linux timer slack (how late the kernel may wake a sleep, in ns);
    returns the previous slack, or None where unsupported (then nothing changed)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        old = libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)
        if old < 0 or libc.prctl(_PR_SET_TIMERSLACK, ns, 0, 0, 0) != 0:
            return None
        return old
    except (OSError, AttributeError):
        return None


RT_PRIORITY = 20  # SCHED_FIFO 1..99: above every normal process, below IRQ threads (50)
_MCL_CURRENT, _MCL_FUTURE, _MCL_ONFAULT = 1, 2, 4


@dataclass
class RealtimeGrant:
    """What ``acquire_realtime`` got: FIFO priority, locked memory, the pinned core."""

    priority: int | None = None  # SCHED_FIFO priority, None: normal scheduling
    memory_locked: bool = False
    cpu: int | None = None  # the core the loop is pinned to, None: not pinned
    refused: list[str] = field(default_factory=list)  # what was not permitted, and why
    _old_policy: tuple[int, int] | None = None
    _old_affinity: set[int] | None = None

    def describe(self) -> str:
        """One line for the start of a run."""
        got = []
        if self.priority is not None:
            got.append(f"SCHED_FIFO priority {self.priority}")
        if self.memory_locked:
            got.append("memory locked")
        if self.cpu is not None:
            got.append(f"pinned to CPU {self.cpu}")
        text = "real time: " + (", ".join(got) if got else "normal scheduling")
        if self.refused:
            text += " (not permitted: " + "; ".join(self.refused) + ")"
        return text

    def as_dict(self) -> dict:
        """The grant for the summary."""
        return {
            "sched_fifo_priority": self.priority,
            "memory_locked": self.memory_locked,
            "cpu": self.cpu,
            "refused": list(self.refused),
        }

    def release(self) -> None:
        """Back to the scheduling, affinity and memory the thread had before."""
        if self._old_policy is not None:
            try:
                os.sched_setscheduler(0, self._old_policy[0], os.sched_param(self._old_policy[1]))
            except OSError:
                pass
            self._old_policy = None
        if self._old_affinity is not None:
            try:
                os.sched_setaffinity(0, self._old_affinity)
            except OSError:
                pass
            self._old_affinity = None
        if self.memory_locked:
            try:
                ctypes.CDLL(None, use_errno=True).munlockall()
            except (OSError, AttributeError):
                pass


def _current_cpu() -> int | None:
    try:
        cpu = ctypes.CDLL(None, use_errno=True).sched_getcpu()
    except (OSError, AttributeError):
        return None
    return cpu if cpu >= 0 else None


def _memlock_allowed() -> str | None:
    """None when locking all memory cannot run the process out of its lock limit."""
    import resource

    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if soft == resource.RLIM_INFINITY or os.geteuid() == 0:
        return None
    return f"memory lock limit {soft // 1024} KiB (ulimit -l unlimited allows it)"


def acquire_realtime(priority: int = RT_PRIORITY, pin: bool = True) -> RealtimeGrant:
    """Real-time scheduling for the calling thread where the machine permits it: SCHED_FIFO
    at ``priority``, all memory locked (mlockall), the thread pinned to its current core.
    Never raises: what is refused is listed in the grant (``describe()`` says it)."""
    grant = RealtimeGrant()
    if not sys.platform.startswith("linux"):
        grant.refused.append("real-time scheduling is Linux-only here")
        return grant
    try:
        old = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        grant.priority, grant._old_policy = priority, old
    except (OSError, AttributeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        grant.refused.append(f"SCHED_FIFO: {reason}")
    why = _memlock_allowed()
    if why is None:
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            # on fault: what is resident stays resident, and what the run touches from now
            # on is locked as it comes in, without faulting in every mapping up front
            # (numpy's BLAS buffers alone would add some 250 MB)
            flags = _MCL_CURRENT | _MCL_FUTURE
            if libc.mlockall(flags | _MCL_ONFAULT) == 0 or libc.mlockall(flags) == 0:
                grant.memory_locked = True
            else:
                grant.refused.append(f"mlockall: {os.strerror(ctypes.get_errno())}")
        except (OSError, AttributeError) as exc:
            grant.refused.append(f"mlockall: {exc}")
    else:
        grant.refused.append(f"mlockall: {why}")
    if pin:
        cpu = _current_cpu()
        try:
            old_aff = os.sched_getaffinity(0)
            if cpu is not None and cpu in old_aff and len(old_aff) > 1:
                os.sched_setaffinity(0, {cpu})
                grant.cpu, grant._old_affinity = cpu, old_aff
            elif cpu is not None and len(old_aff) == 1:
                grant.cpu = cpu  # already confined to one core
        except (OSError, AttributeError) as exc:
            grant.refused.append(f"CPU affinity: {exc}")
    return grant


class QuietGc:
    """The collector held off during a real-time loop, collected in slack time instead.

    ``start()`` collects once, freezes what survives (it is never scanned again) and
    disables automatic collection; ``collect_if_due()`` runs a gen-0 collection once
    ``gen0_threshold`` container objects have built up (every tenth one gen 1 too);
    ``stop()`` restores the collector as it was. Counts ``collections`` for the summary.
    """

    def __init__(self, gen0_threshold: int = 700) -> None:
        self.gen0_threshold = gen0_threshold
        self.collections = 0
        self._was_enabled = True
        self._active = False

    def start(self) -> None:
        """Freeze what exists out of the collector's sight; collect by hand."""
        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        self._active = True

    def collect_if_due(self, backlog: int = 1) -> bool:
        """One small collection once ``backlog`` thresholds' worth of container objects
        have been allocated; True if it ran."""
        if not self._active or gc.get_count()[0] < self.gen0_threshold * backlog:
            return False
        self.collections += 1
        gc.collect(1 if self.collections % 10 == 0 else 0)
        return True

    def stop(self) -> None:
        """Give the collector back its automatic collections."""
        if not self._active:
            return
        self._active = False
        gc.unfreeze()
        if self._was_enabled:
            gc.enable()


STALLS_KEPT = 1000  # stalls whose first tick and length are kept (the worst are reported)
LATENESS_KEPT = 1000  # the newest ticks' lateness kept as values (the rest: a histogram)


class MachineTime:
    """What the machine took from a real-time loop, read from Linux's own counters.

    ``start()`` and ``stop()`` bracket the loop; ``as_dict()`` gives ``run_delay_ms``
    (time the loop's thread was ready to run but waited for its CPU: other tasks of its
    priority or above), ``steal_ms`` (time the hypervisor ran something else on the
    machine's virtual CPUs, the loop's own CPU if pinned, else all of them; on a shared
    virtual machine a stall nobody inside it can prevent), ``involuntary_switches`` and
    ``major_faults`` (pages the loop waited for the disk to read: code or data touched
    for the first time, memory locking only keeps what was once read).
    Where a counter is not available its value is None.
    """

    def __init__(self) -> None:
        self.cpu: int | None = None
        self._t0: tuple | None = None
        self._t1: tuple | None = None

    def _read(self) -> tuple:
        run_delay = steal = switches = None
        try:
            with open("/proc/thread-self/schedstat") as fh:
                run_delay = int(fh.read().split()[1])  # ns
        except (OSError, IndexError, ValueError):
            pass
        try:
            name = "cpu" if self.cpu is None else f"cpu{self.cpu}"
            with open("/proc/stat") as fh:
                for line in fh:
                    parts = line.split()
                    if parts and parts[0] == name:
                        steal = int(parts[8])  # USER_HZ ticks
                        break
        except (OSError, IndexError, ValueError):
            pass
        try:
            with open("/proc/thread-self/status") as fh:
                for line in fh:
                    if line.startswith("nonvoluntary_ctxt_switches:"):
                        switches = int(line.split()[1])
        except (OSError, IndexError, ValueError):
            pass
        faults = None
        try:
            import resource

            faults = resource.getrusage(resource.RUSAGE_THREAD).ru_majflt
        except (ImportError, AttributeError, OSError, ValueError):
            pass
        return run_delay, steal, switches, faults

    def start(self, cpu: int | None = None) -> None:
        """Read the counters at the loop's start (``cpu``: the core it is pinned to)."""
        self.cpu = cpu
        self._t0 = self._read()

    def stop(self) -> None:
        """Read them at its end."""
        if self._t0 is not None:
            self._t1 = self._read()

    def as_dict(self) -> dict:
        """The differences over the loop (None where unknown)."""
        if self._t0 is None or self._t1 is None:
            return {
                "run_delay_ms": None,
                "steal_ms": None,
                "involuntary_switches": None,
                "major_faults": None,
            }
        (d0, s0, c0, f0), (d1, s1, c1, f1) = self._t0, self._t1
        hz = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        return {
            "run_delay_ms": None if d0 is None or d1 is None else (d1 - d0) / 1e6,
            "steal_ms": None if s0 is None or s1 is None else (s1 - s0) * 1e3 / hz,
            "steal_cpu": self.cpu,
            "involuntary_switches": None if c0 is None or c1 is None else c1 - c0,
            "major_faults": None if f0 is None or f1 is None else f1 - f0,
        }


class Pacer:
    """Holds tick k to the wall clock at ``t0 + k * period``; counts every overrun.

    ``wait(k, idle)`` first hands ``idle(deadline)`` the slack if at least ``IDLE_MIN_S``
    is left, then sleeps until ``SPIN_S`` before tick k's deadline and spins the rest
    (sleep alone overshoots by the scheduler's wake-up latency). Lateness is how far past
    its deadline a tick started; an overrun is a tick that started a whole period late.
    After a short stall the loop runs ticks back to back until it has caught up, each of
    them an overrun; ``stalls`` counts those runs of overruns and ``longest_stall_ticks``
    the longest.

    A tick later than ``max_catch_up_s`` (and than one period) re-bases the clock
    instead: its deadline becomes now, the ticks after it keep the period from there, and
    the deadlines the stall swallowed are not replayed back to back (after a SIGSTOP the
    flight computer would get seconds of sensor data in a burst). ``on_rebase(k, gap_s)``
    is told; ``clock_rebased``, ``rebased_s`` and ``missed_deadlines`` count them, and the
    missed deadlines count as overrun in ``overrun_pct``. None: always catch up.

    Lateness is kept in fixed memory (``hil.session.quantiles.LogHistogram``: percentiles within
    0.5 %); ``lateness`` holds only the last ``LATENESS_KEPT`` values, for a look.
    """

    SPIN_S = 0.0004
    IDLE_MIN_S = 0.0005

    def __init__(
        self,
        period: float,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
        max_catch_up_s: float | None = None,
        on_rebase: Callable[[int, float], object] | None = None,
    ) -> None:
        self.period = period
        self.clock = clock
        self.sleep = sleep
        self.max_catch_up_s = max_catch_up_s
        self.on_rebase = on_rebase
        self.t0: float | None = None
        self.lateness: deque[float] = deque(maxlen=LATENESS_KEPT)  # the newest, for a look
        self.late = LogHistogram()  # every tick's lateness, in fixed memory
        self.clock_rebased = 0
        self.rebased_s = 0.0  # the stalls' total length
        self.longest_rebase_s = 0.0
        self.missed_deadlines = 0  # deadlines a re-based stall swallowed (not replayed)
        self.overruns = 0
        self.stalls = 0
        self.longest_stall_ticks = 0
        self._run = 0  # overruns in a row so far
        self._stall_log: list[tuple[float, int, int]] = []  # (lateness, first tick, ticks)

    def start(self) -> None:
        """The first deadline is one tick from now."""
        self.t0 = self.clock()

    def rebase(self, k: int) -> None:
        """Tick ``k``'s deadline is now (the schedule moves, the counts stay): after the
        first tick, whose one-time costs (first frames, first log writes, the code's first
        run) are no missed deadline of the schedule."""
        self.t0 = self.clock() - k * self.period

    def wait(self, k: int, idle: Callable[[float], object] | None = None) -> float:
        """Wait for tick ``k``; returns its lateness (s)."""
        if self.t0 is None:
            self.start()
        deadline = self.t0 + k * self.period
        clock = self.clock
        if idle is not None and deadline - clock() > self.IDLE_MIN_S:
            idle(deadline)
        ahead = deadline - clock()
        if ahead > self.SPIN_S:
            self.sleep(ahead - self.SPIN_S)
        now = clock()
        while now < deadline:
            now = clock()
        late = now - deadline
        self.lateness.append(late)
        self.late.add(late)
        cap = self.max_catch_up_s
        if cap is not None and late > cap and late > self.period:
            self._rebase(k, now, late)
        if late > self.period:
            self.overruns += 1
            if self._run == 0:
                self.stalls += 1
                if len(self._stall_log) < STALLS_KEPT:
                    self._stall_log.append((late, k, 1))
            elif self._stall_log and self._stall_log[-1][1] == k - self._run:  # this stall's
                worst, first, _n = self._stall_log[-1]
                self._stall_log[-1] = (max(worst, late), first, self._run + 1)
            self._run += 1
            if self._run > self.longest_stall_ticks:
                self.longest_stall_ticks = self._run
        else:
            self._run = 0
        return late

    def _rebase(self, k: int, now: float, late: float) -> None:
        """Tick ``k`` starts now and the schedule goes on from it: a stall of ``late`` s is
        not caught up."""
        self.t0 = now - k * self.period
        missed = int(late / self.period)
        self.missed_deadlines += missed
        self.clock_rebased += 1
        self.rebased_s += late
        self.longest_rebase_s = max(self.longest_rebase_s, late)
        if self.on_rebase is not None:
            self.on_rebase(k, late)

    def worst_stalls(self, n: int = 5) -> list[dict]:
        """The ``n`` stalls with the largest lateness: first tick, ticks overrun, lateness."""
        worst = sorted(self._stall_log, key=lambda r: -r[0])[:n]
        return [{"tick": k, "ticks": m, "late_us": round(late * 1e6, 1)} for late, k, m in worst]

    def stats(self) -> dict:
        """Ticks, overruns (count and %; deadlines a re-based stall swallowed count as
        overrun), lateness percentiles in µs (within 0.5 %, see ``hil.session.quantiles``), and
        the clock's re-bases."""
        lat = self.late
        n = lat.n
        if not n:
            return {"ticks": 0, "overruns": 0, "stalls": 0, "held": None}

        def pct(p: float) -> float:
            return lat.quantile(p) * 1e6

        missed = self.missed_deadlines
        out = {
            "ticks": n,
            "overruns": self.overruns,
            "overrun_pct": 100.0 * (self.overruns + missed) / (n + missed),
            "stalls": self.stalls,
            "longest_stall_ticks": self.longest_stall_ticks,
            "lateness_us": {"p50": pct(50), "p90": pct(90), "p99": pct(99), "max": lat.max * 1e6},
            "worst_stalls": self.worst_stalls(),
            "max_catch_up_s": self.max_catch_up_s,
            "clock_rebased": self.clock_rebased,
            "rebased_s": self.rebased_s,
            "longest_rebase_s": self.longest_rebase_s,
            "missed_deadlines": missed,
        }
        out["held"] = realtime_held(out)
        out["thresholds"] = {
            "overrun_pct_max": HELD_MAX_OVERRUN_PCT,
            "p99_lateness_us_max": HELD_MAX_P99_LATENESS_US,
        }
        return out


def realtime_held(stats: dict) -> bool | None:
    """True when a run's pacing ``stats`` stayed within the thresholds above (overruns at
    most HELD_MAX_OVERRUN_PCT %, p99 lateness at most HELD_MAX_P99_LATENESS_US µs); None
    when no tick was paced."""
    if not stats.get("ticks"):
        return None
    return (
        stats["overrun_pct"] <= HELD_MAX_OVERRUN_PCT
        and stats["lateness_us"]["p99"] <= HELD_MAX_P99_LATENESS_US
    )


def own_work_verdict(stats: dict, work: dict | None) -> dict | None:
    """Whether the loop's own work, not the machine, made a run late: None when it cannot
    be told (no split of the tick's work), else {"own_work": bool, "stages": [(name, us a
    tick)], "late_ms": the stall time the overruns need, "machine_ms": steal plus run
    delay}.

    Overrun ticks come from stalls the loop then catches up, at the period less its own
    work a tick: ``n`` overruns need about ``n * (period - work)`` of stall. When the
    machine's steal and run delay come to less than half of that, they do not account
    for the late ticks: the loop's own work does (too slow on average, or slow ticks of
    their own). The stages named are those that took the most on the ticks whose own work
    took a whole period (all ticks when there were none).
    """
    if not work or not work.get("ticks") or not work.get("slow_threshold_us"):
        return None
    from hil.session.tick_times import heaviest

    period_us = work["slow_threshold_us"]
    overruns = stats.get("overruns", 0) + stats.get("missed_deadlines", 0)
    catch_up_us = max(period_us - work["mean_us"], 0.1 * period_us)
    late_ms = overruns * catch_up_us / 1e3
    took = stats.get("machine") or {}
    machine_ms = (took.get("steal_ms") or 0.0) + (took.get("run_delay_ms") or 0.0)
    slow = bool(work.get("slow_ticks"))
    return {
        "own_work": machine_ms < 0.5 * late_ms,
        "stages": heaviest(work, 3, slow=slow),
        "stages_of": "slow ticks" if slow else "all ticks",
        "late_ms": round(late_ms, 1),
        "machine_ms": round(machine_ms, 1),
    }


def not_held_warning(stats: dict, work: dict | None = None) -> str:
    """The end-of-run warning for a real-time run that did not hold real time; with the
    tick's split (``work``, the summary's ``tick_work``) it tells the loop's own work
    from the machine's (``own_work_verdict``)."""
    lat = stats["lateness_us"]
    took = stats.get("machine") or {}
    machine = ""
    if took.get("steal_ms") or took.get("run_delay_ms"):
        machine = (
            f"  The machine took {took.get('steal_ms') or 0:.0f} ms of steal time (the "
            f"hypervisor) and {took.get('run_delay_ms') or 0:.0f} ms of run delay (other "
            "tasks on the loop's CPU).\n"
        )
    rebased = ""
    if stats.get("clock_rebased"):
        rebased = (
            f"  The clock was re-based {stats['clock_rebased']} times after a stall longer "
            f"than [hil] max_catch_up_s ({stats['max_catch_up_s']:g} s; longest "
            f"{stats['longest_rebase_s']:.2f} s, {stats['rebased_s']:.2f} s in all): those "
            "ticks were not replayed fast, the flight computer saw the gap.\n"
        )
    head = (
        f"WARNING: real time was NOT held: {stats['overrun_pct']:.1f} % of "
        f"{stats['ticks']} ticks overran (limit {HELD_MAX_OVERRUN_PCT:g} %), lateness "
        f"p99 {lat['p99'] / 1e3:.2f} ms (limit {HELD_MAX_P99_LATENESS_US / 1e3:g} ms), worst "
        f"{lat['max'] / 1e3:.1f} ms.\n"
        "  The flight computer saw its sensor data late and bunched: treat timing-sensitive "
        "results of this run as suspect.\n" + rebased + machine
    )
    verdict = own_work_verdict(stats, work)
    if verdict is not None and verdict["own_work"]:
        names = ", ".join(f"{n} {us:.0f} us" for n, us in verdict["stages"]) or "none over 1 us"
        return head + (
            f"  The loop's own work is too slow, not the machine: {work['mean_us']:.0f} us a "
            f"tick on average, p99 {work['p99_us']:.0f} us, against a period of "
            f"{work['slow_threshold_us']:.0f} us ({work['slow_ticks']} ticks took a whole "
            f"period); the machine's steal and run delay ({verdict['machine_ms']:.0f} ms) "
            f"account for under half of the {verdict['late_ms']:.0f} ms of stalls those "
            f"overruns need. The stages that took the time ({verdict['stages_of']}, mean a "
            f"tick): {names} (the summary's tick_work). A quieter machine will not fix "
            "this: lower --rate, or make those stages cheaper."
        )
    return head + (
        "  Run on a quiet machine with fewer background jobs, and at real-time priority: "
        "chrt -f 50 rocket-hil run ... (the flight computer's process too)."
    )

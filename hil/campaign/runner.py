"""Fly a campaign's flights: in this process, or in a pool of worker processes.

A flight is ``fly_flight(campaign, i)``: its inputs from (seed, i), its rocket through the
loader, the offline flight of ``fly`` with no rows kept, and the numeric summary keys.
Every flight is independent, so the results do not depend on where or in which order
they run.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Iterator

from hil.campaign.result import Result, _blank, _take
from hil.campaign.sampling import SEED_KEY, flight_inputs, flight_rocket
from hil.campaign.spec import Campaign
from hil.errors import UserError
from hil.process.stop_signals import Stop


def fly_flight(campaign: Campaign, i: int) -> Result:
    """Fly flight ``i``; a flight that cannot be flown or ends early is ``failed`` with why."""
    from dynamics.offline import fly
    from dynamics.summary import FlightStats
    from hil.config.flight_setup import build_simulation

    out = _blank(i)
    inputs = flight_inputs(campaign, i)
    if campaign.fc is not None:
        from hil.campaign.fc_flight import fly_fc_flight

        return fly_fc_flight(campaign, i, inputs, out, _SLOT)
    if campaign.mission_path is not None:
        return _mission_flight(campaign, i, inputs, out)
    try:
        rocket = flight_rocket(campaign, i, inputs)
        sim = build_simulation(rocket, seed=int(inputs.get(SEED_KEY, rocket.environment.seed)))
        stats = FlightStats(sim)
        fly(sim, until=campaign.until, record=False, on_step=stats.update)
        summary = stats.result()
    except Exception as exc:  # a flight that breaks must not end the campaign
        out.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        return out
    _take(out, summary)
    if out["landing_north_m"] is not None and out["landing_east_m"] is not None:
        out["landing_distance_m"] = math.hypot(out["landing_north_m"], out["landing_east_m"])
    out["warnings"] = " | ".join(summary.get("warnings", []))
    why = _failure(summary, campaign.until)
    if why:
        out.update(status="failed", error=why)
    return out


def _mission_flight(campaign: Campaign, i: int, inputs: dict, out: Result) -> Result:
    """Flight ``i`` as the campaign's mission (its loopback flight computer, servos and
    faults, in its clock) with the flight's rocket, written as ``rocket.toml`` (and the
    mission as ``mission.toml``) into its own folder ``flight-NNNNN`` under the
    campaign's run folder. The mission's sensor
    noise and turbulence take the flight's seed. Expectations that fail do not fail the
    flight: they are counted (``out["expectations"]``: name -> passed)."""
    import io
    import shutil
    import tempfile
    from dataclasses import replace
    from pathlib import Path

    from hil.campaign.sampling import flight_data
    from hil.config.toml_write import dumps
    from hil.missions.mission_file import load_mission
    from hil.missions.mission_run import MissionRunner

    out["expectations"] = {}
    own = campaign.run_dir is None
    base = Path(tempfile.mkdtemp(prefix="rocket-hil-campaign-")) if own else Path(campaign.run_dir)
    folder = base / f"flight-{i:05d}"
    try:
        flight_rocket(campaign, i, inputs)  # a drawn value the rocket file refuses
        shutil.rmtree(folder, ignore_errors=True)  # a flight cut short flies again
        folder.mkdir(parents=True)
        rocket_file = folder / "rocket.toml"
        rocket_file.write_text(
            f"# flight {i} of campaign {Path(campaign.path).name}\n"
            + dumps(flight_data(campaign, inputs))
        )
        seed = int(inputs.get(SEED_KEY, 0)) % 2**31
        if campaign.mission_data is not None:
            # the mission as it travelled with the campaign, beside the flight's rocket: a
            # worker on another machine needs neither the mission file nor its rocket file
            mission_file = folder / "mission.toml"
            mission_file.write_text(
                f"# flight {i} of campaign {Path(campaign.path).name}\n"
                + dumps(campaign.mission_data)
            )
        else:
            mission_file = Path(campaign.mission_path)
        mission = replace(load_mission(mission_file), rocket=rocket_file, overrides={}, seed=seed)
        outcomes, summary = MissionRunner(mission, str(folder), out=io.StringIO()).run()
    except BaseException as exc:  # noqa: BLE001 (a flight that breaks must not end the campaign)
        if isinstance(exc, KeyboardInterrupt | SystemExit | Stop):
            raise
        out.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        return out
    finally:
        if own:
            shutil.rmtree(base, ignore_errors=True)
    _take(out, summary)
    out["expectations"] = {o.name: bool(o.passed) for o in outcomes}
    out["warnings"] = " | ".join(str(w) for w in summary.get("warnings", []) or [])
    ended = str(summary.get("ended", ""))
    if ended == "terminated" and summary.get("signal"):
        raise Stop(summary["signal"])  # the signal was for the campaign: it ends here
    if ended in ("interrupted", "terminated"):
        out.update(status="failed", error=f"the mission ended {ended}")
    return out


def _failure(summary: dict, until: str) -> str:
    for e in summary.get("events", []):
        if e["event"] in ("rail_stuck", "step_limit"):
            return f"{e['event']} at {e['t_s']:.1f} s ({e['detail']})"
    if summary.get("apogee_m") is None or summary.get("t_apogee_s") is None:
        return f"no apogee (the flight ended at {summary.get('t_end_s', 0.0):.1f} s)"
    if until == "ground" and summary.get("t_landing_s") is None:
        return f"did not land (the flight ended at {summary.get('t_end_s', 0.0):.1f} s)"
    return ""


# ------------------------------------------------------------------------ local pool

_CAMPAIGN: Campaign | None = None
# this process's slot: a flight computer's {instance} (and port_base + slot), one per
# worker, so the flight computers of parallel flights never share a port or a folder
_SLOT = 0


def _init(campaign: Campaign, slots=None) -> None:
    global _CAMPAIGN, _SLOT
    _CAMPAIGN = campaign
    if slots is not None:
        _SLOT = slots.get()
    import signal

    # Ctrl-C and a terminal's hangup reach the whole process group: the parent stops the
    # pool, the workers must not die mid-flight with a traceback each. A forked worker
    # has the parent's SIGTERM handler (raise Stop): a SIGTERM to a worker kills it
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _fly_chunk(indices: list[int]) -> list[Result]:
    assert _CAMPAIGN is not None
    return [fly_flight(_CAMPAIGN, i) for i in indices]


class WorkerLost(UserError):
    """A worker process died mid-flight (killed, out of memory): the campaign ends at once
    with what finished, instead of waiting for results that will never come."""

    exit_code = 1


def run_local(campaign: Campaign, indices: list[int], workers: int) -> Iterator[Result]:
    """Results of ``indices`` as they finish (any order), on ``workers`` processes (1: in
    this process)."""
    if workers <= 1 or len(indices) <= 1:
        for i in indices:
            yield fly_flight(campaign, i)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    # the flight's modules imported once here: forked workers share them
    import dynamics.offline  # noqa: F401
    import dynamics.summary  # noqa: F401
    import hil.config.flight_setup  # noqa: F401

    ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
    # a flight-computer flight lasts seconds: one at a time, so a slot never idles
    # while another works through a chunk
    top = 1 if campaign.fc is not None else 16
    chunk = max(1, min(top, len(indices) // (workers * 8)))
    chunks = list(batches(indices, chunk))
    # a process pool that notices a worker dying (multiprocessing.Pool would wait forever
    # for the results that worker held)
    n = min(workers, len(chunks))
    slots = ctx.Queue()
    for k in range(n):
        slots.put(k)
    pool = ProcessPoolExecutor(n, mp_context=ctx, initializer=_init, initargs=(campaign, slots))
    try:
        pending = {pool.submit(_fly_chunk, c) for c in chunks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            # the chunks that came back first: a worker's death fails only the chunks
            # still running or queued, and whatever finished is kept
            failed = [f for f in done if f.exception() is not None]
            for future in done:
                if future.exception() is None:
                    yield from future.result()
            for future in failed:
                future.result()  # raises its error
    except BrokenProcessPool:
        raise WorkerLost(
            "a worker process died while flying (killed, or out of memory?); the flights "
            "that finished are kept in --out DIR, and the same command resumes from them"
        ) from None
    finally:
        # the queued chunks are dropped, the running ones finish (a chunk is at most 16
        # flights); waiting here, not at interpreter exit, keeps the exit quiet
        pool.shutdown(wait=True, cancel_futures=True)


class Progress:
    """Flights done, failures and the time left, on stderr (rewritten in place on a
    terminal, a line every few seconds otherwise)."""

    def __init__(self, total: int, stream, done: int = 0) -> None:
        self.total, self.stream, self.start_done = total, stream, done
        self.done, self.failed = done, 0
        self.t0 = time.perf_counter()
        self.last = -math.inf
        self.tty = bool(getattr(stream, "isatty", lambda: False)())

    def update(self, result: Result) -> None:
        """Count one finished flight and redraw the bar when due."""
        self.done += 1
        self.failed += result["status"] != "ok"
        now = time.perf_counter()
        if now - self.last >= (0.25 if self.tty else 5.0):
            self.last = now
            self._show(now)

    def _show(self, now: float, end: str = "") -> None:
        elapsed = now - self.t0
        flown = self.done - self.start_done
        left = ""
        if 0 < flown and self.done < self.total:
            left = f", about {elapsed / flown * (self.total - self.done):.0f} s left"
        text = (
            f"campaign: {self.done}/{self.total} flights, {self.failed} failed, "
            f"{elapsed:.1f} s{left}"
        )
        if self.tty:
            print(f"\r{text:78s}", end=end, file=self.stream, flush=True)
        else:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        """Draw the bar's last state and end its line."""
        self._show(time.perf_counter(), end="\n")


def batches(indices: list[int], size: int) -> Iterable[list[int]]:
    """``indices`` in lists of at most ``size``."""
    for k in range(0, len(indices), size):
        yield indices[k : k + size]


Runner = Callable[[Campaign, list[int]], Iterator[Result]]

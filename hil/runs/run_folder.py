"""The run folder as one format: its writer (``RunLog``) and its reader (``load_run``,
``read_state``) side by side, with the state log's columns and their units.

A run folder holds ``config/`` (snapshot of the rocket and motor files), ``run.json``
(seed, version, options), ``state.f64`` with ``state.json`` (columns, dtype, units),
``events.jsonl`` and, once the run is over, ``summary.json``.

Everything is written as the run goes and flushed at least once a second, so a run
killed with SIGKILL leaves logs readable to within a second of the kill. The state log
``state.f64`` is raw little-endian float64 rows of the columns in ``state.json``; a
reader drops a torn last row (``read_state``). ``events.jsonl`` is strict JSON, one
record a line, rate-limited per kind (see ``hil.runs.event_log``); the summary's
``events_log`` says how many records were written and how many suppressed.

A folder that cannot be written (read-only, full, not a folder) is refused when the run
folder is made, before anything flies (``UserError``, exit 2). A write refused later (the
disk filled) raises ``WriteFailed`` once, naming the file and the errno: the run stops,
what was written stays readable, and ``close`` still writes the summary, which names the
file in ``write_failed``. The room for it is kept from the start: a small reserve file
(``SUMMARY_RESERVE``) is freed just before the summary is written.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import struct
import sys
import time
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path

from dynamics import state as sv
from hil import __version__
from hil.errors import UserError, WriteFailed
from hil.runs.event_log import EventLimiter, json_safe, strict_record
from hil.runs.plain_file import bounded_bytes, regular_file
from links.log_file import LogFile

STATE_BUFFER = 1 << 20  # bytes: 0.5 s of rows of ~40 columns, 160 KiB at 1 kHz, 800 at 5
SUMMARY_RESERVE = ".summary-reserve"  # freed for summary.json when the disk has filled
SUMMARY_RESERVE_BYTES = 64 * 1024  # a summary is a few kB (3.5 for a plain run)
# the 6DOF state, in the order of the state vector (see dynamics.state)
STATE_NAMES = sv.NAMES


def state_columns(n_fins: int) -> list[str]:
    """The state log's columns for a rocket with ``n_fins`` fins, in row order."""
    return (
        ["tick", "t_s", "t_flight_s", "phase", *STATE_NAMES]
        + [f"cmd_{i}" for i in range(n_fins)]
        + [f"defl_{i}" for i in range(n_fins)]
        + [
            "tvc_pitch",
            "tvc_yaw",
            "mach",
            "alpha",
            "beta",
            "airspeed",
            "mass",
            "x_cg",
            "thrust",
            "fx",
            "fy",
            "fz",
            "launched",
            "measured",
            "mono_s",  # the machine's monotonic clock at this tick: the tlog's and CAN log's base
        ]
    )


class RunLog:
    """Owns the run folder and its files; ``close`` writes the summary."""

    def __init__(
        self,
        base: str | Path,
        name: str,
        columns: list[str],
        meta: dict,
        configs: list[Path],
        clock=time.monotonic,
    ) -> None:
        self.dir = _new_run_dir(Path(base), name)
        self.clock = clock
        self.columns = columns
        self._fmt = struct.Struct("<" + "d" * len(columns))
        self.failed: WriteFailed | None = None  # the first write failure of the folder
        self.summary_error: str | None = None  # why summary.json could not be written
        try:
            self._reserve = _reserve(self.dir / SUMMARY_RESERVE, SUMMARY_RESERVE_BYTES)
            self._start(meta, configs)
            # a buffer larger than what half a second of rows fills: the file is written
            # at the flushes (in a real-time run's slack), never by a row mid-tick
            self._state = LogFile(self.dir / "state.f64", buffer_bytes=STATE_BUFFER)
            self._events = LogFile(self.dir / "events.jsonl")
        except OSError as exc:
            shutil.rmtree(self.dir, ignore_errors=True)
            raise UserError(
                f"cannot write in the log folder {Path(base)}: {_errno_text(exc)}; "
                "expected a folder with room to write the run's logs"
            ) from None
        self._last_flush = clock()
        self.rows = 0
        self.limiter = EventLimiter()
        self.events_written = 0
        self.events_nonfinite = 0  # records holding a non-finite value (written as null)
        self._t_last_event = 0.0

    def _start(self, meta: dict, configs: list[Path]) -> None:
        """The config snapshot, run.json and state.json."""
        cfg_dir = self.dir / "config"
        cfg_dir.mkdir()
        snapshot = []
        for c in configs:
            if c.is_file():
                dest = cfg_dir / c.name
                if dest.exists():
                    dest = cfg_dir / f"{c.parent.name}-{c.name}"
                shutil.copy2(c, dest)
                snapshot.append({"source": str(c), "copy": str(dest.relative_to(self.dir))})
        info = {
            "version": __version__,
            "python": sys.version.split()[0],
            "argv": sys.argv,
            "started_unix": time.time(),
            "configs": snapshot,
            **meta,
        }
        write_json(self.dir / "run.json", info)
        write_json(
            self.dir / "state.json",
            {"columns": self.columns, "dtype": "<f8", "units": column_units(self.columns)},
        )

    def row(self, values) -> None:
        """Append one state-log row (the values of ``columns``, in order)."""
        try:
            self._state.write(self._fmt.pack(*values))
        except WriteFailed as exc:  # the buffer was full: a flush
            self.failed = self.failed or exc
            raise
        self.rows += 1

    def event(self, t_session: float, name: str, **detail) -> bool:
        """Append one record; False if the rate limit for its kind suppressed it."""
        due = self.limiter.report_due(t_session)
        if due is not None:
            self._write(t_session, "suppressed", {"counts": due})
        self._t_last_event = t_session
        kind = detail.get("kind")
        key = f"{name}:{kind}" if isinstance(kind, str) else name
        if not self.limiter.allow(key, t_session):
            return False
        self._write(t_session, name, detail)
        return True

    def _write(self, t_session: float, name: str, detail: dict) -> None:
        rec = {"t_s": t_session, "wall": time.time(), "event": name, **detail}
        line, n_bad = strict_record(rec)
        if n_bad:
            self.events_nonfinite += 1
        self._guard(self._events.write, (line + "\n").encode("utf-8"))
        if self._events.failed is None:
            self.events_written += 1

    def events_stats(self) -> dict:
        """The summary's ``events_log`` table."""
        sup = self.limiter.suppressed
        return {
            "written": self.events_written,
            "suppressed": sum(sup.values()),
            "suppressed_by_kind": dict(sorted(sup.items())),
            "with_nonfinite": self.events_nonfinite,
        }

    def tick(self) -> None:
        """Flush if half a second has passed on the log's clock."""
        now = self.clock()
        if now - self._last_flush >= 0.5:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        """Push the state and event logs to their files."""
        self._guard(self._state.flush)
        self._guard(self._events.flush)

    def _guard(self, call, *args) -> None:
        """``call(*args)``; its file's first failure is the folder's (if first) and raised."""
        try:
            call(*args)
        except WriteFailed as exc:
            self.failed = self.failed or exc
            raise

    def path(self, name: str) -> Path:
        """The path of a file in the run folder."""
        return self.dir / name

    def close(self, summary: dict) -> None:
        """Write what is still pending, close the logs, write ``summary`` (given
        ``events_log``, in place). Never raises: a log that could not be written is named
        in ``summary["write_failed"]`` (the first failure, if the summary names none yet;
        a "completed" run then ``ended`` "write failed"); a summary that could not be
        written leaves its reason in ``summary_error``, and in the summary given."""
        last = self.limiter.take_pending(self._t_last_event)
        if last is not None:
            with suppress(WriteFailed):  # recorded in self.failed
                self._write(self._t_last_event, "suppressed", {"counts": last})
        summary["events_log"] = self.events_stats()
        for f in (self._state, self._events):
            with suppress(WriteFailed):  # recorded in self.failed
                self._guard(f.close)
        if self.failed is not None and "write_failed" not in summary:
            summary["write_failed"] = self.failed.as_dict()
            if summary.get("ended") == "completed":  # the last flush: the folder is not whole
                summary["ended"] = "write failed"
        _release(self._reserve)
        path = self.dir / "summary.json"
        try:
            write_json(path, summary)
        except OSError as exc:
            self.summary_error = f"cannot write {path}: {_errno_text(exc)}"
            summary["summary_error"] = self.summary_error


def _errno_text(exc: OSError) -> str:
    return f"[Errno {exc.errno}] {exc.strerror or exc}"


def _reserve(path: Path, size: int) -> Path:
    """A file of ``size`` bytes really written (not sparse): room kept for the summary."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o644)
    try:
        chunk = b"\0" * 65536
        left = size
        while left > 0:
            left -= os.write(fd, chunk[: min(left, len(chunk))])
    finally:
        os.close(fd)
    return path


def _release(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass  # already gone (a second close)


# the unit (or meaning, for codes and flags) of each state-log column
_UNITS = {
    "tick": "count (physics ticks since the session started)",
    "t_s": "s (session time since the first tick)",
    "t_flight_s": "s (flight time since launch)",
    "phase": "code: -1 pad, 0 rail, 1 free flight, 2 descent under a chute, 3 landed",
    "n": "m (north of the pad, NED)",
    "e": "m (east of the pad, NED)",
    "d": "m (down from the pad, NED; altitude above the pad is -d)",
    "u": "m/s (body-frame velocity, x forward)",
    "v": "m/s (body-frame velocity, y right)",
    "w": "m/s (body-frame velocity, z down)",
    "q0": "1 (attitude quaternion body to NED, scalar first)",
    "q1": "1 (attitude quaternion)",
    "q2": "1 (attitude quaternion)",
    "q3": "1 (attitude quaternion)",
    "p": "rad/s (body roll rate)",
    "q": "rad/s (body pitch rate)",
    "r": "rad/s (body yaw rate)",
    "tvc_pitch": "rad (thrust-vector deflection)",
    "tvc_yaw": "rad (thrust-vector deflection)",
    "mach": "1 (Mach number)",
    "alpha": "rad (angle of attack)",
    "beta": "rad (sideslip angle)",
    "airspeed": "m/s (true airspeed)",
    "mass": "kg",
    "x_cg": "m (CG station from the nose tip)",
    "thrust": "N",
    "fx": "N (non-gravitational force on the body: aerodynamic and thrust, body x)",
    "fy": "N (non-gravitational force, body y)",
    "fz": "N (non-gravitational force, body z)",
    "launched": "flag: 1 after the launch trigger",
    "measured": "flag: 1 when defl_* are servo-measured positions (CAN), 0 the servo model",
    "mono_s": "s (the machine's monotonic clock: the time base of the tlog and CAN log)",
}


def column_units(columns: list[str]) -> dict[str, str]:
    """The unit of every state-log column (fin columns by their prefix)."""
    out = {}
    for c in columns:
        if c.startswith("cmd_"):
            out[c] = "rad (fin deflection commanded, fins in rocket-file order)"
        elif c.startswith("defl_"):
            out[c] = "rad (fin deflection flown: measured or the servo model)"
        else:
            out[c] = _UNITS.get(c, "")
    return out


def write_json(path: Path, data: dict) -> None:
    """Write a run-folder JSON file atomically (non-finite numbers as null)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    # non-finite numbers as null: a NaN somewhere in a summary must not lose the summary
    text = json.dumps(json_safe(data, []), indent=2, allow_nan=False) + "\n"
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)  # a half-written copy (a full disk) is not left behind
        raise


def _new_run_dir(base: Path, name: str) -> Path:
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create the log folder {base}: {exc.strerror}") from None
    if not base.is_dir():
        raise UserError(f"the log folder {base} is not a folder")
    stamp = time.strftime("%Y%m%d-%H%M%S")
    safe = "".join(c if c.isalnum() or c in "-_" else "-" for c in name)[:40]
    for n in range(1000):
        d = (
            base / f"{stamp}-{safe}-{os.getpid()}"
            if n == 0
            else base / f"{stamp}-{safe}-{os.getpid()}-{n}"
        )
        try:
            d.mkdir()  # exclusive: two runs never share a folder
            return d
        except FileExistsError:
            continue
        except OSError as exc:  # read-only, no permission, no room for a folder
            raise UserError(
                f"cannot write in the log folder {base}: {_errno_text(exc)}; expected a "
                "folder this user can write to"
            ) from None
    raise UserError(f"cannot create a unique run folder in {base}")


# -- the reader ---------------------------------------------------------------------------
# Every file is checked before it is read: a plain file (not a FIFO or a device), no larger
# than what the rest of the folder says it can hold, and read in bounded chunks, so a
# sparse or lying file is refused in one line at once instead of filling the memory.
MAX_JSON_BYTES = 64 << 20  # run.json, state.json, summary.json
MAX_EVENTS_BYTES = 256 << 20  # events.jsonl (rate-limited: a long bench session writes MBs)
MAX_STATE_BYTES = 1 << 30  # state.f64: replay and scorecard hold it in memory
STATE_CHUNK_BYTES = 16 << 20  # read (and its tick column checked) this much at a time


def state_row_limit(
    run_dir: Path, columns: list[str], meta: dict | None, summary: dict | None
) -> tuple[int, str]:
    """(most rows the state log can hold, why): the summary's ``ticks`` (a tick logs one
    row; one more if the run was stopped between the row and the count), else the
    ``duration_s`` and ``rate_hz`` of run.json, else the reader's own limit."""
    row = 8 * len(columns)
    cap = (MAX_STATE_BYTES // row, f"the reader's limit of {MAX_STATE_BYTES >> 20} MiB")
    if summary is not None and "ticks" in summary:
        ticks = summary["ticks"]
        if isinstance(ticks, bool) or not isinstance(ticks, int) or ticks < 0:
            raise UserError(f"{run_dir}/summary.json: ticks = {ticks!r}; expected a count")
        return min((ticks + 1, f"summary.json's {ticks} ticks"), cap)
    meta = meta or {}
    dur, rate = meta.get("duration_s"), meta.get("rate_hz")
    if all(isinstance(x, int | float) and not isinstance(x, bool) for x in (dur, rate)):
        if math.isfinite(dur * rate) and dur > 0 and rate > 0:
            return min((math.ceil(dur * rate) + 2, f"run.json's {dur:g} s at {rate:g} Hz"), cap)
    return cap


def read_state(run_dir: str | Path):
    """(columns, rows as a numpy array) of a run's state log, torn last row dropped.

    UserError when the log cannot be this run's: larger than its ticks (summary.json), its
    duration (run.json) or the reader's limit, or a row whose ``tick`` is not its index.
    """
    run_dir = Path(run_dir)
    columns = read_json(run_dir / "state.json").get("columns")
    if not isinstance(columns, list) or not columns or not all(isinstance(c, str) for c in columns):
        raise UserError(f"{run_dir}/state.json: 'columns' is not a list of column names")
    meta = read_json(run_dir / "run.json") if (run_dir / "run.json").exists() else None
    summary = read_json(run_dir / "summary.json") if (run_dir / "summary.json").exists() else None
    return columns, _state_rows(run_dir, columns, meta, summary)


def _state_rows(run_dir: Path, columns: list[str], meta: dict | None, summary: dict | None):
    import numpy as np

    path = run_dir / "state.f64"
    size = regular_file(path)
    if size is None:
        raise UserError(f"{run_dir}: the state log (state.f64, state.json) is missing")
    row = 8 * len(columns)
    n = size // row
    limit, why = state_row_limit(run_dir, columns, meta, summary)
    if n > limit:
        raise UserError(
            f"{path}: {size} bytes ({n} rows of {len(columns)} columns), but {why} allow at "
            f"most {limit} rows ({limit * row} bytes): the file disagrees with its run; not "
            "reading it"
        )
    tick = columns.index("tick") if "tick" in columns else None
    data = np.empty((n, len(columns)), dtype="<f8")
    flat = data.reshape(-1).view(np.uint8)
    per = max(1, STATE_CHUNK_BYTES // row)
    try:
        with path.open("rb") as fh:
            for a in range(0, n, per):
                b = min(n, a + per)
                got = fh.readinto(memoryview(flat[a * row : b * row]))
                if got != (b - a) * row:
                    raise UserError(f"{path}: shorter than its size said (changed while read)")
                if tick is not None:
                    _check_ticks(path, data[a:b, tick], a)
    except OSError as exc:
        raise UserError(f"{path}: unreadable: {exc.strerror}") from None
    return data


def _check_ticks(path: Path, ticks, first: int) -> None:
    """Row i of a state log is tick i (the writer logs one row a tick, from tick 0)."""
    import numpy as np

    want = np.arange(first, first + len(ticks), dtype=float)
    bad = np.flatnonzero(ticks != want)
    if len(bad):
        i = int(bad[0])
        raise UserError(
            f"{path}: row {first + i} holds tick {float(ticks[i])!r}, expected {first + i}: not a "
            "state log this program wrote (each row is the next tick), or overwritten"
        )


@dataclass
class RunRecord:
    """A run folder read back: metadata, state log, events."""

    dir: Path
    meta: dict
    columns: list[str]
    rows: list[list[float]]
    events: list[dict]
    dt: float
    n_fins: int
    torn_bytes: int  # bytes of a torn last row (a run cut short), dropped
    summary: dict | None  # summary.json, None after a SIGKILL

    def col(self, name: str) -> int:
        """The index of column ``name``."""
        return self.columns.index(name)

    def cut_short(self) -> str | None:
        """Why the record stops before the run's end (no summary: killed; or a write that
        failed), None for a complete record."""
        if self.summary is None:
            return "no summary"
        failed = self.summary.get("write_failed")
        if isinstance(failed, dict):
            return f"write failed: {failed.get('error')}"
        return None


def load_run(run_dir: str | Path) -> RunRecord:
    """Read a run folder; UserError if it is not one, if a file in it is corrupt or
    disagrees with the rest (see ``read_state``), or if there is nothing to replay (a
    run refused or stopped before the rocket launched)."""
    d = Path(run_dir)
    if not d.is_dir():
        raise UserError(f"{d}: no such run folder")
    meta_path = d / "run.json"
    if regular_file(meta_path) is None:
        raise UserError(f"{d}: not a run folder (no run.json; `rocket-hil run` writes one)")
    meta = read_json(meta_path)
    has_summary = regular_file(d / "summary.json") is not None
    summary = read_json(d / "summary.json") if has_summary else None
    if summary is not None and summary.get("flew") is False and "why" in summary:
        raise UserError(
            f"{d}: nothing to replay: the run never flew ({summary.get('ended')}): "
            f"{summary.get('why')}"
        )
    if regular_file(d / "state.f64") is None or regular_file(d / "state.json") is None:
        raise UserError(f"{d}: the state log (state.f64, state.json) is missing")
    columns = read_json(d / "state.json").get("columns")
    if not isinstance(columns, list) or not all(isinstance(c, str) for c in columns):
        raise UserError(f"{d}/state.json: 'columns' is not a list of column names")
    if not columns:
        raise UserError(f"{d}/state.json: no columns")
    missing = [c for c in ("tick", "launched", "measured", *STATE_NAMES) if c not in columns]
    if missing:
        raise UserError(f"{d}/state.json: columns {missing} missing; not a replayable state log")
    n_fins = sum(1 for c in columns if c.startswith("cmd_"))
    if columns != state_columns(n_fins):
        raise UserError(
            f"{d}/state.json: the columns are not the ones this version logs "
            f"(recorded with version {meta.get('version')}); cannot replay"
        )
    data = _state_rows(d, columns, meta, summary)
    size = (d / "state.f64").stat().st_size
    torn = size - data.shape[0] * 8 * len(columns)
    if data.shape[0] == 0:
        raise UserError(
            f"{d}: nothing to replay: state.f64 holds no whole row ({size} bytes, a row is "
            f"{8 * len(columns)})"
        )
    if not (data[:, columns.index("launched")] == 1.0).any():
        ended = "" if summary is None else f"; it ended: {summary.get('ended')}"
        raise UserError(
            f"{d}: nothing to replay: the rocket never launched in its {data.shape[0]} "
            f"logged ticks{ended}"
        )
    seed = meta.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise UserError(f"{meta_path}: seed = {seed!r}; expected an integer")
    events = _events(d / "events.jsonl")
    dt = 1.0 / _number(meta.get("rate_hz") or 1000.0, meta_path, "rate_hz")
    for e in events:
        if e.get("event") == "time_base" and e.get("dt_us"):
            dt = _number(e["dt_us"], d / "events.jsonl", "time_base dt_us") / 1e6
            break
    return RunRecord(d, meta, columns, data.tolist(), events, dt, n_fins, torn, summary)


def _events(path: Path) -> list[dict]:
    """events.jsonl, one JSON object a line; a torn last line (a kill) is dropped. Absent:
    no events; a FIFO or device: refused (never read as empty)."""
    if regular_file(path) is None:
        return []
    raw = bounded_bytes(path, MAX_EVENTS_BYTES, "an events log may hold")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UserError(
            f"{path}: not UTF-8 text (byte {exc.start}); corrupt events log, cannot replay"
        ) from None
    lines = text.splitlines()
    events = []
    for i, line in enumerate(lines):
        try:
            e = json.loads(line)
        except (json.JSONDecodeError, RecursionError):
            if i == len(lines) - 1:
                break  # a torn last line after a kill
            raise UserError(f"{path}:{i + 1}: not a JSON line; corrupt events log") from None
        if not isinstance(e, dict):
            raise UserError(f"{path}:{i + 1}: expected a JSON object, got {type(e).__name__}")
        events.append(e)
    return events


def _number(v, path: Path, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
        raise UserError(f"{path}: {key} = {v!r}; expected a positive number")
    return float(v)


def read_json(path: Path) -> dict:
    """A run-folder JSON file (run.json, state.json, summary.json); UserError if corrupt,
    not a plain file or over ``MAX_JSON_BYTES``."""
    raw = bounded_bytes(path, MAX_JSON_BYTES, f"a run folder's {path.name} may hold")
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise UserError(f"{path}: unreadable: {exc}") from None
    if not isinstance(data, dict):
        raise UserError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data

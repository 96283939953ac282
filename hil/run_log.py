"""A run's folder: config snapshot, state log (float64, bit-exact), events, summary.

Everything is written as the run goes and flushed at least once a second, so a run
killed with SIGKILL leaves logs readable to within a second of the kill. The state log
``state.f64`` is raw little-endian float64 rows of the columns in ``state.json``; a
reader drops a torn last row (``read_state``). ``events.jsonl`` is strict JSON, one
record a line, rate-limited per kind (see ``hil.event_log``); the summary's
``events_log`` says how many records were written and how many suppressed.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import sys
import time
from pathlib import Path

from hil import __version__
from hil.errors import UserError
from hil.event_log import EventLimiter, json_safe, strict_record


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
        _write_json(self.dir / "run.json", info)
        _write_json(
            self.dir / "state.json",
            {"columns": columns, "dtype": "<f8", "units": column_units(columns)},
        )
        self._state = open(self.dir / "state.f64", "wb")  # noqa: SIM115 (held open)
        self._events = open(self.dir / "events.jsonl", "w")  # noqa: SIM115
        self._last_flush = clock()
        self.rows = 0
        self.limiter = EventLimiter()
        self.events_written = 0
        self.events_nonfinite = 0  # records holding a non-finite value (written as null)
        self._t_last_event = 0.0

    def row(self, values) -> None:
        self._state.write(self._fmt.pack(*values))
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
        self._events.write(line + "\n")
        self._events.flush()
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
        now = self.clock()
        if now - self._last_flush >= 0.5:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        self._state.flush()
        self._events.flush()

    def path(self, name: str) -> Path:
        return self.dir / name

    def close(self, summary: dict) -> None:
        """Write what is still pending, close the logs, write ``summary`` (given
        ``events_log``, in place)."""
        last = self.limiter.take_pending(self._t_last_event)
        if last is not None and not self._events.closed:
            self._write(self._t_last_event, "suppressed", {"counts": last})
        summary["events_log"] = self.events_stats()
        self.flush()
        self._state.close()
        self._events.close()
        _write_json(self.dir / "summary.json", summary)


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


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    # non-finite numbers as null: a NaN somewhere in a summary must not lose the summary
    tmp.write_text(json.dumps(json_safe(data, []), indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)


def _new_run_dir(base: Path, name: str) -> Path:
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create the log folder {base}: {exc.strerror}") from None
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
    raise UserError(f"cannot create a unique run folder in {base}")


def read_state(run_dir: str | Path):
    """(columns, rows as a numpy array) of a run's state log, torn last row dropped."""
    import numpy as np

    run_dir = Path(run_dir)
    columns = json.loads((run_dir / "state.json").read_text())["columns"]
    raw = (run_dir / "state.f64").read_bytes()
    n = len(raw) // (8 * len(columns))
    data = np.frombuffer(raw[: n * 8 * len(columns)], dtype="<f8").reshape(n, len(columns))
    return columns, data

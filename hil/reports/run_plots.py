"""Plot a run folder: altitude, Mach, alpha in free flight, and each moving fin in its own
panel (commanded dashed, measured solid, servo faults shaded), flight events marked."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

from dynamics.summary import ALPHA_MIN_AIRSPEED
from hil.reports.plots import _pyplot, _save, flight_events, mark_events
from hil.runs.run_folder import read_state

MAX_FIN_PANELS = 8
FLICKER_S = 2.0  # a servo fault that clears for less than this is drawn as continuing
_QUIET_KINDS = ("policy", "recovered")  # servo_health kinds that are not a fault starting


def fin_names(run_dir: Path, n_fins: int) -> list[str]:
    """The name of every fin, ``set[k]`` as the servos are named, from the rocket-file
    snapshot in the run folder (``fin k``, the state log's ``defl_k``, where it cannot be
    read)."""
    fallback = [f"fin {k}" for k in range(n_fins)]
    try:
        meta = json.loads((run_dir / "run.json").read_text())
        snap = meta.get("effective_rocket")
        if not snap:
            name = meta.get("rocket_file")
            copies = [c.get("copy", "") for c in meta.get("configs", [])]
            snap = next((c for c in copies if Path(c).name == name), None)
        raw = tomllib.loads((run_dir / snap).read_text()) if snap else {}
    except (OSError, ValueError):
        return fallback
    names = [
        f"{f.get('name', 'fins')}[{k}]"
        for f in raw.get("fins", [])
        for k in range(f.get("count", 0))
    ]
    return names if len(names) == n_fins else fallback


def run_events(run_dir: Path) -> tuple[list[tuple[float, str]], list[dict], list[dict]]:
    """(flight events as (flight time, label), servo_health events with flight times,
    mission events)."""
    path = run_dir / "events.jsonl"
    if not path.is_file():
        return [], [], []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break  # a torn last line
    t_launch = next((e["t_s"] for e in rows if e.get("event") == "launch"), 0.0)
    flight = flight_events(
        (e["t_flight_s"], e["event"]) for e in rows if "t_flight_s" in e and "event" in e
    )
    health = [
        {**e, "t_flight_s": e["t_s"] - t_launch} for e in rows if e.get("event") == "servo_health"
    ]
    injected = [e for e in rows if e.get("event") == "mission_event" and "t_flight_s" in e]
    return flight, health, injected


def fault_spans(health: list[dict], servo: str, t_end: float) -> list[tuple[float, float]]:
    """Intervals (flight time) during which ``servo`` had a fault active."""
    active: set[str] = set()
    spans, start = [], None
    for e in health:
        if e.get("servo") != servo:
            continue
        kind, t = e.get("kind"), e["t_flight_s"]
        if kind == "recovered":
            active.discard(e.get("detail", ""))
        elif kind not in _QUIET_KINDS:
            active.add(kind)
        if active and start is None:
            start = t
        elif not active and start is not None:
            spans.append((start, t))
            start = None
    if start is not None:
        spans.append((start, t_end))
    return spans


def plot_run(run_dir: str | Path, path: str | Path, title: str = "") -> Path:
    """Write the flight plot of a run; returns its path."""
    import numpy as np

    plt = _pyplot()
    run_dir = Path(run_dir)
    cols, data = read_state(run_dir)
    c = {name: i for i, name in enumerate(cols)}
    data = data[data[:, c["launched"]] > 0.0]
    if len(data) < 2:
        from hil.errors import UserError

        raise UserError(f"{run_dir}: the rocket never launched in this run, nothing to plot")
    t = data[:, c["t_flight_s"]]
    n_fins = sum(1 for name in cols if name.startswith("cmd_"))
    names = fin_names(run_dir, n_fins)
    moving = [
        k
        for k in range(n_fins)
        if np.any(data[:, c[f"cmd_{k}"]] != 0.0) or np.any(data[:, c[f"defl_{k}"]] != 0.0)
    ][:MAX_FIN_PANELS]
    alpha = np.degrees(
        np.arccos(np.clip(np.cos(data[:, c["alpha"]]) * np.cos(data[:, c["beta"]]), -1.0, 1.0))
    )
    free = data[:, c["phase"]] == 1.0
    # as max_alpha_deg: below 20 m/s (a near-vertical apogee) alpha says nothing
    fast = free & (data[:, c["airspeed"]] > ALPHA_MIN_AIRSPEED)
    events, health, injected = run_events(run_dir)
    fin_rows = math.ceil(len(moving) / 2)
    fig = plt.figure(figsize=(9, 7.5 + 2.0 * fin_rows))
    grid = fig.add_gridspec(3 + fin_rows, 2, height_ratios=(1, 1, 1) + (0.8,) * fin_rows)
    # one time axis for every panel: the whole run from the launch
    top = [fig.add_subplot(grid[0, :])]
    top += [fig.add_subplot(grid[k, :], sharex=top[0]) for k in (1, 2)]
    top[0].plot(t, -data[:, c["d"]])
    top[0].set_ylabel("altitude above pad (m)")
    top[1].plot(t, data[:, c["mach"]])
    top[1].set_ylabel("Mach")
    ax_alpha = top[2]
    ax_alpha.plot(t, np.where(fast, alpha, np.nan))
    ax_alpha.set_ylabel(f"total alpha (deg)\nfree flight, > {ALPHA_MIN_AIRSPEED:g} m/s")
    ax_alpha.set_xlabel("flight time (s)")
    for ax in top[:2]:
        ax.tick_params(labelbottom=False)
    top[0].set_xlim(min(0.0, float(t[0])), float(t[-1]))
    mark_events(top, events)
    fin_axes = _fin_panels(fig, grid, moving, names, data, c, t, health, injected, top[0])
    for ax in [*top, *fin_axes]:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or run_dir.name)
    fig.tight_layout()
    out = Path(path)
    _save(fig, str(out))
    return out


def bridged(spans: list[tuple[float, float]], gap_s: float) -> list[tuple[float, float]]:
    """``spans`` with the gaps shorter than ``gap_s`` closed: a fault that clears and
    comes back within it (a stuck servo whose error hovers at the threshold) is drawn as
    one span, not as flicker."""
    out: list[tuple[float, float]] = []
    for a, b in spans:
        if out and a - out[-1][1] < gap_s:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def _fin_panels(fig, grid, moving, names, data, c, t, health, injected, time_ax) -> list:
    """One panel per moving fin, two per row, one shared deflection axis, on the time
    axis of ``time_ax``."""
    import numpy as np

    # what the physics flew: the servos' measured positions, or the simulator's servo model
    flown = "measured" if np.any(data[:, c["measured"]] == 1.0) else "servo model"
    axes = []
    for j, k in enumerate(moving):
        share = axes[0] if axes else None
        ax = fig.add_subplot(grid[3 + j // 2, j % 2], sharex=time_ax, sharey=share)
        axes.append(ax)
        for a, b in bridged(fault_spans(health, names[k], float(t[-1])), FLICKER_S):
            ax.axvspan(a, b, color="tab:red", alpha=0.12, lw=0)
        ax.plot(t, np.degrees(data[:, c[f"cmd_{k}"]]), "--", color="0.3", lw=0.9, label="commanded")
        ax.plot(t, np.degrees(data[:, c[f"defl_{k}"]]), color="tab:blue", lw=1.3, label=flown)
        ax.set_title(names[k], fontsize=9, loc="left")
        ax.set_ylabel("deg")
        if j >= len(moving) - 2:
            ax.set_xlabel("flight time (s)")
    for e in injected:
        if e.get("servo") in names:
            k = names.index(e["servo"])
            if k in moving:
                ax = axes[moving.index(k)]
                ax.axvline(e["t_flight_s"], color="tab:red", ls="--", lw=0.9)
                ax.annotate(
                    f"{e['do']} (mission)",
                    (e["t_flight_s"], 0.04),
                    xycoords=("data", "axes fraction"),
                    xytext=(3, 0),
                    textcoords="offset points",
                    fontsize=7,
                    color="tab:red",
                )
    if axes:
        from matplotlib.patches import Patch

        handles, _ = axes[0].get_legend_handles_labels()
        if health:
            handles.append(
                Patch(
                    color="tab:red",
                    alpha=0.12,
                    label=f"servo fault active (gaps < {FLICKER_S:g} s bridged)",
                )
            )
        # on a quieter panel than the first, where there is one
        axes[min(1, len(axes) - 1)].legend(handles=handles, fontsize=7, loc="upper right")
    return axes

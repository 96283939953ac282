"""Two flights side by side: altitude, Mach, alpha in free flight and fin deflections
against flight time, flight events marked; each flight labelled by its rocket and by what
differs between the two runs. Panels with nothing to show (no fin moved) are left out."""

from __future__ import annotations

import math
import textwrap

from dynamics.summary import ALPHA_MIN_AIRSPEED
from hil.replays.replay import RunRecord, Trace
from hil.reports.plots import _pyplot, _save, flight_events, mark_events

# run settings that tell two runs apart, in the order they are named (run.json keys)
SETTINGS = (
    ("rocket_file", "{}"),
    ("seed", "seed {}"),
    ("clock", "{} clock"),
    ("launch_on", "launch on {}"),
    ("rate_hz", "{:g} Hz"),
    ("sensor_rate_hz", "sensors {:g} Hz"),
    ("version", "version {}"),
)


def run_trace(rec: RunRecord) -> Trace:
    """The launched rows of a recorded run as a ``Trace``, with its flight events."""
    c = rec.col
    i_l, i_t, i_d, i_m = c("launched"), c("t_flight_s"), c("d"), c("mach")
    i_a, i_b, i_p, i_v = c("alpha"), c("beta"), c("phase"), c("airspeed")
    i_f = c("defl_0") if rec.n_fins else 0
    tr = Trace()
    for r in rec.rows:
        if r[i_l] != 1.0:
            continue
        tr.t.append(r[i_t])
        tr.alt.append(-r[i_d])
        tr.mach.append(r[i_m])
        ca = math.cos(r[i_a]) * math.cos(r[i_b])
        tr.alpha_deg.append(math.degrees(math.acos(max(-1.0, min(1.0, ca)))))
        tr.defl_deg.append(tuple(math.degrees(x) for x in r[i_f : i_f + rec.n_fins]))
        tr.free.append(r[i_p] == 1.0)
        tr.airspeed.append(r[i_v])
    tr.events = [
        (float(e["t_flight_s"]), e["event"])
        for e in rec.events
        if "t_flight_s" in e and e.get("event") != "mission_event"
    ]
    return tr


def rocket_name(rec: RunRecord) -> str:
    """The airframe name of a run (its summary), else its rocket file."""
    return (rec.summary or {}).get("rocket") or str(rec.meta.get("rocket_file") or rec.dir.name)


def differences(a: dict, b: dict) -> tuple[list[str], list[str]]:
    """What tells two runs' settings (run.json) apart, as text for A and for B."""
    da, db = [], []
    for key, fmt in SETTINGS:
        va, vb = a.get(key), b.get(key)
        if va != vb:
            da.append(fmt.format(va) if va is not None else f"no {key}")
            db.append(fmt.format(vb) if vb is not None else f"no {key}")
    return da, db


def compare_labels(a: RunRecord, b: RunRecord, closed_loop: bool = False) -> tuple[str, str, str]:
    """(label of A, label of B, title): by rocket, then by the settings that differ;
    the folder names only when nothing else tells them apart."""
    ra, rb = rocket_name(a), rocket_name(b)
    da, db = differences(a.meta, b.meta)
    if ra != rb and da and da[0] == a.meta.get("rocket_file"):
        da, db = da[1:], db[1:]  # the rocket names already tell the files apart
    if ra == rb and not da:
        da, db = [a.dir.name], [b.dir.name]
    la = ra + (f" ({', '.join(da)})" if da else "")
    lb = rb + (f" ({', '.join(db)})" if db else "")
    if closed_loop:
        return (
            f"recorded: {la}",
            f"reflown closed loop, loopback FC: {lb}",
            f"closed-loop what-if: {ra} recorded, {rb} reflown with the loopback FC",
        )
    if ra != rb:
        return la, lb, f"{ra} vs {rb}"
    keys = _keys(a.meta, b.meta)
    return (
        la,
        lb,
        f"{ra}: two runs, "
        + (
            f"{' and '.join(keys)} {'differs' if len(keys) == 1 else 'differ'}"
            if keys
            else "same settings"
        ),
    )


def open_loop_labels(rec: RunRecord, rocket2, file2: str) -> tuple[str, str, str]:
    """Labels of an open-loop what-if: the recorded run, and its commands on rocket 2."""
    ra, rb = rocket_name(rec), rocket2.airframe.name
    if ra == rb:  # the same airframe name: the files tell them apart
        ra, rb = f"{ra} ({rec.meta.get('rocket_file')})", f"{rb} ({file2})"
    return (
        f"recorded: {ra}",
        f"{rb}: the recorded commands, open loop",
        f"what-if: the commands recorded on {ra} flown on {rb}",
    )


def _keys(a: dict, b: dict) -> list[str]:
    return [key.replace("_", " ") for key, _ in SETTINGS if a.get(key) != b.get(key)]


def _speeds(tr: Trace) -> list[float]:
    """The airspeed of each point (a trace built without airspeeds counts as fast)."""
    return tr.airspeed if len(tr.airspeed) == len(tr.t) else [math.inf] * len(tr.t)


def _fin_groups(tr: Trace) -> list[tuple[list[int], list[float]]]:
    """The moving fins of a flight, those with identical histories as one line:
    ([fin indices from 0, the state log's defl_k], deflections)."""
    groups: dict[tuple[float, ...], list[int]] = {}
    n = len(tr.defl_deg[0]) if tr.defl_deg else 0
    for i in range(n):
        ys = tuple(d[i] for d in tr.defl_deg)
        if any(y != 0.0 for y in ys):
            groups.setdefault(ys, []).append(i)
    return [(fins, list(ys)) for ys, fins in groups.items()]


def _fins_label(fins: list[int], names: list[str] | None) -> str:
    """``canards[0], canards[2]`` (or ``fin 0`` / ``fins 0, 2`` with no names)."""
    if names is not None and all(i < len(names) for i in fins):
        return ", ".join(names[i] for i in fins)
    return f"fin {fins[0]}" if len(fins) == 1 else f"fins {', '.join(map(str, fins))}"


def plot_two(
    a: Trace,
    b: Trace,
    labels: tuple[str, str],
    path: str,
    title: str,
    fin_names: list[str] | None = None,
) -> list[str]:
    """Both flights on shared-time panels, the first solid, the second dashed; returns
    the names of the panels drawn (a fin panel only if a fin moved in either flight).
    ``fin_names``: each fin as ``set[k]`` (else ``fin k``, k from 0)."""
    plt = _pyplot()
    fins_moved = any(any(x != 0.0 for x in d) for tr in (a, b) for d in tr.defl_deg)
    has_free = any(a.free) or any(b.free)
    panels = (
        ["altitude", "Mach"] + (["alpha"] if has_free else []) + (["fins"] if fins_moved else [])
    )
    fig = plt.figure(figsize=(9, 2.6 * len(panels) + 0.8))
    grid = fig.add_gridspec(len(panels), 1)
    axes = []
    for k in range(len(panels)):  # one time axis for every panel
        axes.append(fig.add_subplot(grid[k], sharex=axes[0] if axes else None))
    ax = dict(zip(panels, axes, strict=True))
    nan = float("nan")
    still: list[str] = []  # flights whose fins never moved
    for tr, label, style in ((a, labels[0], "-"), (b, labels[1], "--")):
        ax["altitude"].plot(tr.t, tr.alt, style, label=label)
        ax["Mach"].plot(tr.t, tr.mach, style, label=label)
        if has_free:
            alpha = [
                x if f and v > ALPHA_MIN_AIRSPEED else nan
                for x, f, v in zip(tr.alpha_deg, tr.free, _speeds(tr), strict=True)
            ]
            ax["alpha"].plot(tr.t, alpha, style, label=label)
        if fins_moved:
            if not _fin_groups(tr):
                still.append(label)
            for j, (fins, ys) in enumerate(_fin_groups(tr)):
                name = _fins_label(fins, fin_names)
                ax["fins"].plot(tr.t, ys, style, lw=0.9, color=f"C{(j + 2) % 10}", label=name)
    ax["altitude"].set_ylabel("altitude (m)")
    ax["Mach"].set_ylabel("Mach")
    if has_free:
        ax["alpha"].set_ylabel(f"total alpha (deg)\nfree flight, > {ALPHA_MIN_AIRSPEED:g} m/s")
    if fins_moved:
        ax["fins"].set_ylabel("fin deflection (deg)")
        handles, names = ax["fins"].get_legend_handles_labels()
        seen = dict(zip(names, handles, strict=True))  # one entry per fin: colour is the fin
        ax["fins"].legend(seen.values(), seen.keys(), fontsize=7, ncol=4, loc="best")
        for k, label in enumerate(still):
            ax["fins"].text(
                0.01, 0.04 + 0.08 * k, f"{label}: no fin moved", transform=ax["fins"].transAxes,
                fontsize=7, color="0.3", bbox={"fc": "white", "ec": "none", "alpha": 0.8},
            )  # fmt: skip
    axes[-1].set_xlabel("flight time (s)")
    for a_ in axes[:-1]:
        a_.tick_params(labelbottom=False)
    # low in the middle, where a flight's altitude curve is high and no event label sits
    ax["altitude"].legend(fontsize=8, loc="lower center")
    for a_ in axes:
        a_.grid(True, alpha=0.3)
    ev_a, ev_b = flight_events(a.events), flight_events(b.events)
    only_b = [e for e in ev_b if e[1] not in {label for _, label in ev_a}]
    # each flight's lines in its colour; one set of labels (A's events, and B's where A
    # has no such event: B flew on, say), so the two never print over each other
    mark_events(axes, ev_a, color="C0", labels=False)
    mark_events(axes, ev_b, color="C1", labels=False)
    mark_events(axes[:1], sorted(ev_a + only_b), color="0.25", ls="none")
    fig.suptitle(textwrap.fill(title, 100), fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    return panels

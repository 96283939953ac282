"""Plots (optional: needs the `plot` extra, matplotlib)."""

from __future__ import annotations

from dynamics import state as sv
from hil.errors import UserError


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise UserError("plotting needs matplotlib: pip install 'rocket-hil[plot]'") from None
    return plt


def plot_mach_sweep(results: list[dict], path: str, title: str) -> None:
    """CN_alpha, CP and static margin against Mach, one panel each."""
    plt = _pyplot()
    mach = [r["mach"] for r in results]
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    axes[0].plot(mach, [r["cn_alpha"] for r in results])
    axes[0].set_ylabel("CN_alpha (/rad)")
    axes[1].plot(mach, [r["x_cp_m"] for r in results], label="CP")
    axes[1].plot(mach, [r["x_cg_m"] for r in results], "--", label="CG")
    axes[1].set_ylabel("station from nose (m)")
    axes[1].legend()
    axes[2].plot(mach, [r["static_margin_cal"] for r in results])
    axes[2].set_ylabel("static margin (cal)")
    axes[2].set_xlabel("Mach")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def _save(fig, path: str) -> None:
    try:
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise UserError(f"cannot write plot {path}: {exc.strerror or exc}") from None
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


# the flight events marked on time plots, by their event-log names
EVENT_LABELS = {
    "rail_exit": "rail exit",
    "burnout": "burnout",
    "apogee": "apogee",
    "drogue_deploy": "drogue",
    "main_deploy": "main",
    "landing": "landing",
}


def flight_events(events) -> list[tuple[float, str]]:
    """(flight time, label) of the marked events among ``(t, name)`` pairs."""
    return [(t, EVENT_LABELS[name]) for t, name in events if name in EVENT_LABELS]


def mark_events(
    axes, events: list[tuple[float, str]], color: str = "0.35", ls: str = ":", labels: bool = True
) -> None:
    """A vertical line at each event inside the panels' time range, on every panel, and
    the labels along the top of the first panel (events closer than 1.5 % of the range
    share one label: "apogee, drogue")."""
    lo, hi = axes[0].get_xlim()
    inside = sorted((t, label) for t, label in events if lo <= t <= hi)
    if not inside:
        return
    for ax in axes:
        for t, _ in inside:
            ax.axvline(t, color=color, ls=ls, lw=0.9, zorder=0)
        ax.set_xlim(lo, hi)
    if not labels:
        return
    groups: list[tuple[float, list[str]]] = []
    for t, label in inside:
        if groups and t - groups[-1][0] < 0.015 * (hi - lo):
            groups[-1][1].append(label)
        else:
            groups.append((t, [label]))
    for t, labels in groups:
        right = t > lo + 0.95 * (hi - lo)  # near the right edge: the label on the left
        axes[0].annotate(
            ", ".join(labels),
            (t, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(-2 if right else 2, -3),
            textcoords="offset points",
            rotation=90,
            va="top",
            ha="right" if right else "left",
            fontsize=7,
            color=color,
            bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.7},
        )


def free_flight_span(t: list[float], free: list[bool]) -> tuple[float, float] | None:
    """First to last time in free flight (rail exit to the first chute), or None."""
    ts = [x for x, f in zip(t, free, strict=True) if f]
    return (ts[0], ts[-1]) if len(ts) > 1 else None


def plot_flight(rows, sim, path: str) -> None:
    """Altitude, speed and Mach against time; total alpha and static margin in free flight
    only (on the rail and under a chute they say nothing of the airframe); events marked."""
    import math

    from dynamics.flight import FREE
    from dynamics.summary import ALPHA_MIN_AIRSPEED

    plt = _pyplot()
    aero = sim.model.aero
    nan = float("nan")
    t = [r.t for r in rows]
    free = [r.phase == FREE for r in rows]
    alt = [-r.s[sv.D] for r in rows]
    speed = [math.sqrt(r.s[sv.U] ** 2 + r.s[sv.V] ** 2 + r.s[sv.W] ** 2) for r in rows]
    mach = [r.mach for r in rows]
    alpha = [
        math.degrees(math.acos(max(-1.0, min(1.0, math.cos(r.alpha) * math.cos(r.beta)))))
        if f and r.airspeed > ALPHA_MIN_AIRSPEED  # as max_alpha_deg: slower, it says nothing
        else nan
        for r, f in zip(rows, free, strict=True)
    ]
    staging = sim.staging
    sm = [
        (aero if staging is None else staging.model_at(r.t).aero).static_margin(r.mach, r.x_cg)
        if f
        else nan
        for r, f in zip(rows, free, strict=True)
    ]
    fig = plt.figure(figsize=(8, 12))
    grid = fig.add_gridspec(6, 1, height_ratios=(1, 1, 1, 0.02, 1, 1))
    whole = [fig.add_subplot(grid[0])]
    whole += [fig.add_subplot(grid[k], sharex=whole[0]) for k in (1, 2)]
    boost = [fig.add_subplot(grid[4])]
    boost.append(fig.add_subplot(grid[5], sharex=boost[0]))
    for ax, y, label in zip(
        whole + boost,
        (alt, speed, mach, alpha, sm),
        (
            "altitude (m)",
            "speed (m/s)",
            "Mach",
            f"total alpha (deg)\nabove {ALPHA_MIN_AIRSPEED:g} m/s",
            "static margin (cal)",
        ),
        strict=True,
    ):
        ax.plot(t, y)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    events = flight_events((e.t, e.name) for e in sim.events)
    if staging is not None:  # a staged flight: its separations and ignitions, the drops' altitude
        events += [(e["t_s"], f"{e['stage']} {e['event']}") for e in staging.events]
        for body in staging.dropped:
            if body.rows:
                whole[0].plot(
                    [r.t for r in body.rows], [-r.s[sv.D] for r in body.rows], "--", lw=1.0
                )
                whole[0].annotate(
                    body.name, (body.rows[-1].t, 0.0), fontsize=7, ha="right", va="bottom"
                )
    whole[-1].set_xlabel("flight time (s)")
    mark_events(whole, events)
    span = free_flight_span(t, free)
    if span is not None:
        pad = 0.02 * (span[1] - span[0])
        boost[0].set_xlim(span[0] - pad, span[1] + pad)
    boost[0].set_title("free flight: rail exit to the first chute", fontsize=9)
    boost[-1].set_xlabel("flight time (s)")
    mark_events(boost, events)
    for ax in (whole[0], whole[1], boost[0]):
        ax.tick_params(labelbottom=False)
    fig.suptitle(sim.model.airframe.name if staging is None else staging.spec.name)
    fig.tight_layout()
    _save(fig, path)

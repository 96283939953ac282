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


def plot_mach_sweep(
    results: list[dict], path: str, title: str, transonic: tuple[float, float] | None = None
) -> None:
    """CN_alpha, CP and static margin against Mach, one panel each; the transonic blend
    (``transonic`` = (lo, hi), where the sub- and supersonic models are blended) shaded."""
    plt = _pyplot()
    mach = [r["mach"] for r in results]
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    if transonic is not None and mach[0] < transonic[1] and mach[-1] > transonic[0]:
        lo, hi = transonic
        for ax in axes:
            ax.axvspan(lo, hi, color="tab:orange", alpha=0.12, lw=0, zorder=0)
        axes[0].annotate(
            f"transonic blend {lo:g}..{hi:g}:\nsub- and supersonic models blended",
            (max(lo, mach[0]), 0.03),
            xycoords=("data", "axes fraction"),
            xytext=(3, 0),
            textcoords="offset points",
            va="bottom",
            fontsize=7,
            color="tab:orange",
        )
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
    the labels along the top of the first panel (events closer than a label's width,
    about 14 px, share one label: "apogee, drogue", so no two labels overlap)."""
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
    fig = axes[0].figure
    width_px = axes[0].get_position().width * fig.get_figwidth() * fig.dpi
    gap = max(0.015, 14.0 / max(width_px, 1.0)) * (hi - lo)
    groups: list[tuple[float, list[str]]] = []
    for t, label in inside:
        if groups and t - groups[-1][0] < gap:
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


def ascent_window_end(rec, t_last: float) -> float:
    """The end of the ascent panels' time axis: 8 % past the later of apogee and the first
    chute, so both markers lie inside it (a drogue timed off burnout can open before
    apogee), and no later than the flight's end (1 % past it: a flight flown to apogee
    ends on the apogee marker, which must still show)."""
    first_chute = min(rec.chute_fired.values(), default=None)
    ends = [x for x in (rec.t_apogee, first_chute) if x is not None]
    if not ends:
        return t_last
    return min(1.08 * max(ends), 1.01 * max(t_last, *ends))


def plot_flight(rows, sim, path: str) -> None:
    """The ascent on one time axis (altitude, speed, Mach; total alpha and static margin
    in free flight only: on the rail and under a chute they say nothing of the airframe),
    launch to just past the first chute or apogee; above it, when the flight goes on to
    the ground, the altitude of the whole flight with the ascent shaded. Events marked."""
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
    rec = sim.record
    ascent_end = ascent_window_end(rec, t[-1])
    whole = t[-1] > 1.3 * ascent_end  # the flight goes on well past the ascent
    n = 5 + whole
    fig = plt.figure(figsize=(8, 1.9 * n + 0.8))
    grid = fig.add_gridspec(n, 1, height_ratios=(1.2, *[1] * (n - 1)) if whole else None)
    events = flight_events((e.t, e.name) for e in sim.events)
    if staging is not None:  # a staged flight: its separations and ignitions
        events += [(e["t_s"], f"{e['stage']} {e['event']}") for e in staging.events]
    k0 = 0
    if whole:
        top = fig.add_subplot(grid[0])
        top.plot(t, alt)
        top.set_ylabel("altitude (m)")
        top.set_xlabel("flight time (s)", fontsize=8)
        top.grid(True, alpha=0.3)
        top.axvspan(0.0, ascent_end, color="tab:orange", alpha=0.12, lw=0)
        top.annotate(
            "ascent (below)",
            (ascent_end, 0.04),
            xycoords=("data", "axes fraction"),
            xytext=(3, 0),
            textcoords="offset points",
            fontsize=7,
            color="tab:orange",
        )
        top.set_title("the whole flight", fontsize=9)
        top.set_xlim(0.0, t[-1] * 1.01)
        mark_events([top], [(x, lab) for x, lab in events if x > ascent_end])
        k0 = 1
    axes = [fig.add_subplot(grid[k0])]
    axes += [fig.add_subplot(grid[k], sharex=axes[0]) for k in range(k0 + 1, n)]
    for ax, y, label in zip(
        axes,
        (alt, speed, mach, alpha, sm),
        (
            "altitude (m)",
            "speed (m/s)",
            "Mach",
            f"total alpha (deg)\nfree flight, > {ALPHA_MIN_AIRSPEED:g} m/s",
            "static margin (cal)\nfree flight",
        ),
        strict=True,
    ):
        ax.plot(t, y)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].set_xlim(0.0, ascent_end)
    past = "apogee and the first chute" if rec.chute_fired else "apogee"
    axes[0].set_title(f"the ascent, one time axis: launch to just past {past}", fontsize=9)
    for y_ax, y in ((axes[0], alt), (axes[1], speed), (axes[2], mach)):
        shown = [v for x, v in zip(t, y, strict=True) if x <= ascent_end]
        if shown:  # scaled to the ascent, not to what follows it
            y_ax.set_ylim(min(0.0, min(shown)), 1.08 * max(shown))
    axes[-1].set_xlabel("flight time (s)")
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    mark_events(axes, events)
    if staging is not None:  # the dropped stages' altitude, on the whole flight's panel
        ax = top if whole else axes[0]
        for body in staging.dropped:
            if body.rows:
                bt, balt = [r.t for r in body.rows], [-r.s[sv.D] for r in body.rows]
                ax.plot(bt, balt, "--", lw=1.0)
                k = max(range(len(balt)), key=balt.__getitem__)  # named at its own apogee
                ax.annotate(body.name, (bt[k], balt[k]), fontsize=7, ha="left", va="bottom")
    fig.suptitle(sim.model.airframe.name if staging is None else staging.spec.name)
    fig.tight_layout(h_pad=0.3)
    _save(fig, path)

"""The scorecard's plots: estimate against truth through the flight, errors by phase."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hil.errors import UserError
from hil.reports.plots import _pyplot, mark_events
from hil.scorecard.truth import LANDED, PHASES

PHASE_COLOURS = ("0.85", "#fde0c5", "#d5e8f7", "#dcefd8", "0.92")


def _shade(ax, truth, fc_events=(), names: bool = True) -> None:
    """Phases as background bands, the flight's events as dotted lines, the flight
    computer's decisions (``fc_events``) as dashed ones, named on the top panel."""
    for i, _name in enumerate(PHASES):
        t = truth.t[truth.phase == i]
        if len(t):
            ax.axvspan(t[0], t[-1], color=PHASE_COLOURS[i], alpha=0.6, lw=0)
    for e in fc_events:
        ax.axvline(e["t_s"], color="C4", lw=0.8, ls="--")
        if names:
            ax.text(
                e["t_s"],
                0.02,
                f" FC {e['what']}",
                transform=ax.get_xaxis_transform(),
                fontsize=6,
                color="C4",
                rotation=90,
                va="bottom",
            )


def _flight_events(truth) -> list[tuple[float, str]]:
    return [
        (t, label)
        for t, label in (
            (truth.t_launch_s, "launch"),
            (truth.t_burnout_s, "burnout"),
            (truth.t_apogee_s, "apogee"),
        )
        if t is not None
    ]


def _phase_legend(fig, truth) -> None:
    """A legend of the phase colours (those the flight had), under the title."""
    from matplotlib.patches import Patch

    handles = [
        Patch(color=PHASE_COLOURS[i], alpha=0.6, label=name)
        for i, name in enumerate(PHASES)
        if np.any(truth.phase == i)
    ]
    fig.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, 0.975),
        ncol=len(handles),
        fontsize=8,
        frameon=False,
        title="phase (truth)",
        title_fontsize=8,
    )


def _fit_in_flight(ax, series: list[tuple[np.ndarray, np.ndarray]], truth) -> None:
    """Scale ``ax`` to the errors before landing: the impact spike at touchdown (the
    estimate lags a stop from descent speed) would flatten the in-flight error to a line.
    What lies off scale after landing is said in the panel."""
    inside, outside = [], []
    for t, v in series:
        if not len(t):
            continue
        landed = truth.at(t)["phase"] == LANDED
        inside.append(v[~landed & np.isfinite(v)])
        outside.append(v[landed & np.isfinite(v)])
    inside = [x for x in inside if len(x)]
    if not inside:
        return
    lo = min(float(x.min()) for x in inside)
    hi = max(float(x.max()) for x in inside)
    pad = 0.1 * (hi - lo) or 0.1
    lo, hi = min(lo - pad, 0.0), max(hi + pad, 0.0)
    after = [x for x in outside if len(x)]
    worst = max((float(np.abs(x).max()) for x in after), default=0.0)
    if worst > max(abs(lo), abs(hi)):
        ax.set_ylim(lo, hi)
        ax.text(
            0.99,
            0.04,
            f"after landing off scale (to {worst:.3g}): scaled to the flight",
            transform=ax.transAxes,
            ha="right",
            fontsize=7,
            color="0.3",
            bbox={"fc": "white", "ec": "none", "alpha": 0.8},
        )


def write_plots(sc, out_dir: Path) -> list[str]:
    """Write scorecard.png (altitude, vertical speed, attitude error through the flight)
    and scorecard_phases.png (RMS error by phase); their paths."""
    plt = _pyplot()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--plot {out_dir}: cannot create the folder: {exc.strerror}") from None
    truth, track, r = sc.truth, sc.track, sc.report
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    fc_events = r.get("fc_events") or []
    ax = axes[0]
    _shade(ax, truth, fc_events)
    ax.plot(truth.t, truth.alt, "k", lw=1.2, label="truth")
    ax.plot(track.altitude.t, track.altitude.v, "C1", lw=1.0, label="flight computer")
    ax.set_ylabel("altitude (m)")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[1]
    _shade(ax, truth, fc_events, names=False)
    ax.plot(truth.t, truth.vz_up, "k", lw=1.2, label="truth")
    ax.plot(track.vertical_speed.t, track.vertical_speed.v, "C1", lw=1.0, label="flight computer")
    ax.set_ylabel("vertical speed (m/s)")
    ax = axes[2]
    _shade(ax, truth, fc_events, names=False)
    if len(track.altitude):
        tr = truth.at(track.altitude.t)
        ax.plot(track.altitude.t, track.altitude.v - tr["alt"], "C3", lw=1.0, label="altitude")
    if len(track.vertical_speed):
        tr = truth.at(track.vertical_speed.t)
        ax.plot(
            track.vertical_speed.t,
            track.vertical_speed.v - tr["vz_up"],
            "C0",
            lw=1.0,
            label="vertical speed",
        )
    ax.axhline(0.0, color="0.5", lw=0.6)
    series = []
    if len(track.altitude):
        series.append((track.altitude.t, track.altitude.v - truth.at(track.altitude.t)["alt"]))
    if len(track.vertical_speed):
        vs = track.vertical_speed
        series.append((vs.t, vs.v - truth.at(vs.t)["vz_up"]))
    _fit_in_flight(ax, series, truth)
    ax.set_ylabel("error, estimate - truth\n(m, m/s)")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[3]
    _shade(ax, truth, fc_events, names=False)
    if len(track.attitude):
        from hil.scorecard.score import quat_angle_deg

        q = track.attitude.v / np.linalg.norm(track.attitude.v, axis=1, keepdims=True)
        err = quat_angle_deg(q, truth.at(track.attitude.t)["q"])
        ax.plot(track.attitude.t, err, "C2", lw=1.0)
        _fit_in_flight(ax, [(track.attitude.t, err)], truth)
    ax.set_ylabel("attitude error (deg)")
    ax.set_xlabel("session time (s)")
    for a in axes:
        a.grid(True, alpha=0.3)
    mark_events(list(axes), _flight_events(truth), color="0.3")
    t0 = truth.t_launch_s
    if t0 is not None:  # the flight-time scale beside the session time of the logs
        top = axes[0].secondary_xaxis("top", functions=(lambda x: x - t0, lambda x: x + t0))
        top.set_xlabel("flight time (s)", fontsize=8)
        top.tick_params(labelsize=7)
    fig.suptitle(f"flight computer against truth ({r['time_alignment']['method']})", fontsize=10)
    _phase_legend(fig, truth)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    p1 = out_dir / "scorecard.png"
    fig.savefig(p1, dpi=110)
    plt.close(fig)

    keys = (
        ("fc_altitude_error_m", "altitude (m)"),
        ("fc_vertical_speed_error_mps", "vertical speed (m/s)"),
        ("fc_position_error_m", "horizontal position (m)"),
        ("fc_attitude_error_deg", "attitude (deg)"),
    )
    fig, axes = plt.subplots(1, len(keys), figsize=(12, 3.6))
    for ax, (key, label) in zip(axes, keys, strict=True):
        by = r[key]["by_phase"]
        names = [p for p in PHASES if by[p]["n"]]
        x = np.arange(len(names))
        ax.bar(x - 0.2, [by[p]["rms"] for p in names], 0.4, label="rms", color="C0")
        ax.bar(x + 0.2, [by[p]["max"] for p in names], 0.4, label="max", color="C3")
        ax.set_xticks(x, names, fontsize=8)
        ax.set_title(label, fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("flight computer error by phase", fontsize=10)
    fig.tight_layout()
    p2 = out_dir / "scorecard_phases.png"
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    return [str(p1), str(p2)]

"""Campaign figures (matplotlib, imported here only): landing points with the 1/2/3-sigma
ellipses on a north/east grid around the pad, the apogee histogram, sensitivity bars.
Suspect flights (left out of the statistics) are drawn in their own colour."""

from __future__ import annotations

import math
from pathlib import Path

from hil.errors import UserError
from hil.reports.plots import _pyplot, _save

SUSPECT_COLOR = "tab:purple"


def plot_campaign(summary: dict, rows: list[dict], folder: str | Path) -> list[str]:
    """Write landing.png (when flights landed), apogee.png and sensitivity.png."""
    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--plot {folder}: cannot create the folder ({exc.strerror})") from None
    plt = _pyplot()
    bad = {f["flight"] for f in summary.get("suspect", [])}
    ok = [r for r in rows if r["status"] == "ok" and r["flight"] not in bad]
    odd = [r for r in rows if r["status"] == "ok" and r["flight"] in bad]
    written = []
    title = Path(summary["rocket"]).stem
    if summary.get("landing_ellipses"):
        written.append(_landing(plt, summary, ok, odd, out / "landing.png", title))
    apogees = [r["apogee_m"] for r in ok if r["apogee_m"] is not None]
    if apogees:
        odd_apogees = [r["apogee_m"] for r in odd if r["apogee_m"] is not None]
        written.append(_apogee(plt, summary, apogees, odd_apogees, out / "apogee.png", title))
    if summary.get("sensitivity"):
        written.append(_sensitivity(plt, summary, out / "sensitivity.png", title))
    return written


def _points(rows: list[dict]) -> tuple[list[float], list[float]]:
    pts = [
        (r["landing_north_m"], r["landing_east_m"])
        for r in rows
        if r["landing_north_m"] is not None and r["landing_east_m"] is not None
    ]
    return [p[0] for p in pts], [p[1] for p in pts]


def _landing(plt, summary: dict, ok: list[dict], odd: list[dict], path: Path, title: str) -> str:
    from matplotlib.patches import Ellipse

    north, east = _points(ok)
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.scatter(east, north, s=6, alpha=0.5, color="tab:blue", label=f"landings ({len(north)})")
    odd_north, odd_east = _points(odd)
    if odd_north:
        ax.scatter(
            odd_east,
            odd_north,
            s=28,
            marker="x",
            color=SUSPECT_COLOR,
            label=f"suspect, not in the ellipses ({len(odd_north)})",
        )
    reach = max(
        1.0,
        *(math.hypot(n, e) for n, e in zip(north + odd_north, east + odd_east, strict=True)),
    )
    for e, color in zip(
        summary["landing_ellipses"], ("tab:green", "tab:orange", "tab:red"), strict=True
    ):
        # matplotlib's angle is from +x (east) counter-clockwise; ours from north toward east
        patch = Ellipse(
            (e["center_east_m"], e["center_north_m"]),
            2 * e["semi_major_m"],
            2 * e["semi_minor_m"],
            angle=90.0 - e["angle_deg"],
            fill=False,
            lw=1.6,
            color=color,
            label=f"{e['sigma']:.0f} sigma ({100 * e['probability']:.1f} %)",
        )
        ax.add_patch(patch)
        reach = max(reach, math.hypot(e["center_north_m"], e["center_east_m"]) + e["semi_major_m"])
    ax.plot([0], [0], marker="^", color="k", ms=9, ls="none", label="pad")
    lim = 1.1 * reach
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("east of the pad (m)")
    ax.set_ylabel("north of the pad (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{title}: landing dispersion, {len(north)} flights")
    fig.tight_layout()
    _save(fig, str(path))
    return str(path)


def _apogee(
    plt, summary: dict, apogees: list[float], odd: list[float], path: Path, title: str
) -> str:
    fig, ax = plt.subplots(figsize=(7, 4.5))
    bins = max(5, min(60, int(math.sqrt(len(apogees)) * 2)))
    ax.hist(apogees, bins=bins, color="tab:blue", alpha=0.75)
    if odd:  # a mark per suspect flight along the axis: far out ones widen the view
        ax.plot(
            odd,
            [0.0] * len(odd),
            ls="none",
            marker="v",
            ms=9,
            color=SUSPECT_COLOR,
            clip_on=False,
            label=f"suspect, not counted ({len(odd)})",
        )
    st = summary["stats"]["apogee_m"]
    for key, style in (("mean", "-"), ("p05", "--"), ("p95", "--")):
        ax.axvline(st[key], color="k", ls=style, lw=1, label=f"{key} {st[key]:.1f} m")
    ci = summary.get("apogee_ci95_m")
    if ci:
        ax.axvspan(ci[0], ci[1], color="tab:orange", alpha=0.3, label="95 % CI of the mean")
    ax.set_xlabel("apogee (m above the pad)")
    ax.set_ylabel("flights")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{title}: apogee, {len(apogees)} flights (std {st['std']:.1f} m)")
    fig.tight_layout()
    _save(fig, str(path))
    return str(path)


def _sensitivity(plt, summary: dict, path: Path, title: str) -> str:
    sens = summary["sensitivity"]
    keys = list(sens)
    fig, axes = plt.subplots(1, 2, figsize=(10, 0.45 * len(keys) + 1.6), sharey=True)
    for ax, (target, label) in zip(
        axes, (("apogee", "apogee"), ("landing_distance", "landing distance")), strict=True
    ):
        rho = [sens[k][f"rank_correlation_{target}"] for k in keys]
        share = [sens[k][f"variance_share_{target}"] for k in keys]
        first = [sens[k].get(f"first_order_index_{target}") for k in keys]
        y = range(len(keys))
        vals = [0.0 if r is None else r for r in rho]
        colors = ["tab:red" if v < 0 else "tab:blue" for v in vals]
        ax.barh(list(y), vals, height=0.5, color=colors)
        ax.plot(
            [math.nan if f is None else f for f in first],
            list(y),
            ls="none",
            marker="D",
            ms=5,
            color="k",
            label="first-order index S",
        )
        for yi, v, s in zip(y, vals, share, strict=True):
            if s is not None:  # above its bar, clear of the diamond on the bar's line
                ax.text(v, yi - 0.27, f"{100 * s:.0f} %", va="bottom", ha="center", fontsize=8)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlim(-1.2, 1.2)
        ax.set_ylim(len(keys) - 0.5, -0.75)  # top to bottom, room for the first label
        ax.set_xlabel(f"rank correlation with {label}")
        ax.grid(True, axis="x", alpha=0.3)
    axes[0].set_yticks(list(range(len(keys))))
    axes[0].set_yticklabels(keys)
    axes[0].legend(loc="lower left", fontsize=7)
    fig.suptitle(
        f"{title}: sensitivity (bar: Spearman rho, labelled with its share of the "
        "variance; diamond: first-order index S)"
    )
    fig.tight_layout()
    _save(fig, str(path))
    return str(path)

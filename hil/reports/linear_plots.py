"""Plots of linear models: pole map, Bode diagrams with margins, root loci (matplotlib)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from dynamics.linear.margins import (
    FLOOR_RAD_S,
    bode,
    closed_loop_poles,
    design_gain,
    feedback_sign,
    locus_gains,
    loop_frequency_range,
    margins,
    root_locus,
)
from dynamics.linear.modes import Mode
from dynamics.linear.transfer import TransferFunction, negligible_channels
from hil.reports.plots import _pyplot, _save

_MARKERS = ("x", "+", "o", "s", "D", "^", "v", "<", ">", "P", "*", "h")


def _groups(found: list[Mode]) -> list[tuple[complex, list[str]]]:
    """Poles (Im >= 0) with the names of every mode at that point (repeated eigenvalues)."""
    radius = max([abs(m.eigenvalue) for m in found] + [1.0])
    out: list[tuple[complex, list[str]]] = []
    for m in found:
        for lam, names in out:
            if abs(lam - m.eigenvalue) <= 1e-6 * radius:
                names.append(m.name)
                break
        else:
            out.append((m.eigenvalue, [m.name]))
    return out


def _draw_poles(ax, groups, indices, with_values: bool) -> None:
    for i, (lam, names) in zip(indices, groups, strict=True):
        xs = [lam.real] * (2 if lam.imag else 1)
        ys = [lam.imag, -lam.imag][: len(xs)]
        label = " = ".join(names)
        if with_values:
            label += f"  {lam.real:.3g}" + (f" +- {lam.imag:.3g}j" if lam.imag else "")
        marker = _MARKERS[i % len(_MARKERS)]
        ax.plot(xs, ys, marker, ms=10, mew=2, mfc="none", color=f"C{i % 10}", label=label)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("Re (1/s)")
    ax.set_ylabel("Im (rad/s)")
    ax.grid(True, alpha=0.3)


def plot_poles(found: list[Mode], path: str, title: str) -> None:
    """Eigenvalues in the complex plane, labelled by mode; a second panel zooms on the
    slow modes near the origin (speed, drifts, altitude) that the fast ones dwarf."""
    plt = _pyplot()
    groups = _groups(found)
    radius = max([abs(lam) for lam, _ in groups] + [1e-9])
    slow_i = [i for i, (lam, _) in enumerate(groups) if abs(lam) < 0.05 * radius]
    fig, axes = plt.subplots(1, 2 if slow_i else 1, figsize=(13 if slow_i else 7, 5.5))
    axes = np.atleast_1d(axes)
    _draw_poles(axes[0], groups, range(len(groups)), with_values=True)
    axes[0].legend(fontsize=7, loc="best")
    axes[0].set_title("all modes (coincident modes share a marker: a = b)", fontsize=9)
    if slow_i:
        slow = [groups[i] for i in slow_i]
        _draw_poles(axes[1], slow, slow_i, with_values=True)
        span = max(abs(lam) for lam, _ in slow) * 1.3 or 1e-3
        axes[1].set_xlim(-span, span)
        axes[1].set_ylim(-0.6 * span, 0.6 * span)
        axes[1].legend(fontsize=7, loc="upper left")
        axes[1].set_title("zoom: the slow modes near the origin", fontsize=9)
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def _axis_roots(tf: TransferFunction) -> list[tuple[float, str]]:
    """Frequencies of zeros and poles on the imaginary axis (undamped: the phase steps)."""
    out = []
    for kind, roots in (("zeros", tf.zeros), ("poles", tf.poles)):
        for r in roots:
            if r.imag > 0.0 and abs(r.real) <= 1e-9 * abs(r):
                out.append((float(r.imag), kind))
    return out


_LOOP_STYLE = {
    "plant": ("C0", "-", "plant alone k G"),
    "continuous": ("C1", "-.", "with servo and delay"),
    "discrete": ("C3", "--", "sampled (ZOH), to Nyquist"),
}


def _bode_grid(tf: TransferFunction, k: float) -> np.ndarray:
    """Frequencies for a Bode plot: the loop's range, cut at the margins' floor (a drift
    pole near 1e-6 1/s would otherwise stretch the axis over eight decades)."""
    lo, hi = loop_frequency_range(tf, k)
    lo = max(lo, FLOOR_RAD_S)
    return np.logspace(np.log10(lo), np.log10(max(hi, 10.0 * lo)), 600)


def plot_bode(
    tf: TransferFunction,
    path: str,
    title: str,
    k: float | None = None,
    rule: str = "",
    loops: dict[str, TransferFunction] | None = None,
    design_rad_s: float | None = None,
    stamp: str = "",
    setup=None,
) -> None:
    """Magnitude and phase of k G(jw) -- the plant alone and, in ``loops``, with servo
    and delay and sampled -- with the crossovers of the loop as flown marked (the design
    crossover first in the notes); without ``k`` the open-loop G (k = 1) with no margins
    (a channel no loop is closed on). ``stamp``: the flight condition."""
    plt = _pyplot()
    gain = 1.0 if k is None else k
    loops = loops or {"plant": tf}
    w = _bode_grid(tf, gain)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8.5, 7), sharex=True)
    ph0 = None
    for name, lt in loops.items():
        color, ls, label = _LOOP_STYLE[name]
        ww = w if lt.dt is None else w[w < np.pi / lt.dt]
        if not len(ww):
            continue
        _, db, ph = bode(lt, ww, gain)
        # the loops agree at low frequency: the same branch of the phase there
        if ph0 is None:
            ph0 = ph[0]
        else:
            ph = ph + 360.0 * round((ph0 - ph[0]) / 360.0)
        a1.semilogx(ww, db, ls, color=color, lw=1.6, label=label)
        a2.semilogx(ww, ph, ls, color=color, lw=1.6)
    a1.axhline(0.0, color="k", lw=0.8)
    a1.set_ylabel("magnitude (dB)")
    a2.axhline(-180.0, color="k", lw=0.8)
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("w (rad/s)")
    notes = []
    flown_name = next(n for n in ("discrete", "continuous", "plant") if n in loops)
    flown = loops[flown_name]
    if k is not None:
        mg = margins(flown, k, design_rad_s=design_rad_s, floor_rad_s=FLOOR_RAD_S)
        first_g = first_p = True
        for c in mg.crossovers:
            if c.kind == "gain":
                style = dict(color="g", ls="-" if c.design else "--", lw=2.0 if c.design else 1.0)
                label = "design crossover" if c.design else ("gain crossover" if first_g else None)
                first_g = first_g and c.design
                text = f"PM {c.margin:.1f} deg at {c.rad_s:.3g} rad/s"
                notes.append(("design " if c.design else "") + text)
            else:
                style = dict(color="r", ls=":", lw=1.2)
                label = "phase crossover" if first_p else None
                first_p = False
                gm = "inf" if c.margin is None else f"{c.margin:.1f} dB"
                notes.append(f"GM {gm} at {c.rad_s:.3g} rad/s")
            for ax in (a1, a2):
                ax.axvline(c.rad_s, label=label if ax is a1 else None, **style)
        if mg.below_floor:
            notes.append(f"{mg.below_floor} crossover(s) below {FLOOR_RAD_S:g} rad/s left out")
        notes.append(
            f"{'sampled ' if flown.dt else ''}closed loop "
            f"{'stable' if mg.closed_loop_stable else 'UNSTABLE'}, "
            f"{mg.open_loop_unstable_poles} open-loop unstable poles"
        )
        head = f"{title}: loop delta = -k y, k = {k:.4g}" + (f" ({rule})" if rule else "")
    else:
        head = f"{title}: open-loop G(jw) (no loop closed on this channel)"
    if setup is not None and k is not None:
        if setup.nyquist_rad_s:
            for ax in (a1, a2):
                ax.axvline(setup.nyquist_rad_s, color="0.4", lw=1.0, ls="-")
            a1.annotate(
                "Nyquist",
                (setup.nyquist_rad_s, 0.0),
                fontsize=7,
                color="0.3",
                xytext=(3, 6),
                textcoords="offset points",
            )
        if setup.servo is not None and tf.input in ("de", "da", "dr"):
            bw = setup.servo.bandwidth_rad_s
            for ax in (a1, a2):
                ax.axvline(bw, color="0.6", lw=1.0, ls="-.")
            a1.annotate(
                "servo wn",
                (bw, 0.0),
                fontsize=7,
                color="0.4",
                xytext=(3, -12),
                textcoords="offset points",
            )
    for x, kind in _axis_roots(tf):
        if x < w[0]:
            continue
        a2.axvline(x, color="m", ls="-.", lw=1)
        a2.annotate(
            f"undamped {kind} at {x:.3g} rad/s:\nphase steps 180 deg",
            (x, a2.get_ylim()[0]),
            fontsize=7,
            color="m",
            xytext=(4, 8),
            textcoords="offset points",
        )
    for ax in (a1, a2):
        ax.grid(True, which="major", alpha=0.35)
        ax.grid(True, which="minor", axis="x", alpha=0.12)
    a1.legend(fontsize=7, loc="best")
    wrapped = textwrap.fill(head, 95)
    if stamp:
        wrapped += "\n" + stamp
    if notes:
        wrapped += "\n" + textwrap.fill("; ".join(notes), 110)
    fig.suptitle(wrapped, fontsize=8.5)
    # fixed margins: tight_layout costs a second a figure on a loaded machine
    top = 1.0 - 0.032 * (wrapped.count("\n") + 1) - 0.02
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.08, top=top, hspace=0.08)
    _save(fig, path)


def locus_limit(tf: TransferFunction, marks: tuple[float, ...] = ()) -> float:
    """Half the side of a root locus's square view: it holds the poles and zeros within
    three times the fastest pole (a far non-minimum-phase zero is left out) and the
    closed-loop poles at the design gains ``marks``, with a fifth to spare."""
    sign = feedback_sign(tf)
    w_fast = max([abs(p) for p in tf.poles] + [1e-3])
    near = [x for x in (*tf.poles, *tf.zeros) if abs(x) <= 3.0 * w_fast]
    design_pts = [p for m in marks for p in closed_loop_poles(tf, sign * abs(m))]
    return 1.2 * max([abs(x) for x in near] + [abs(p) for p in design_pts] + [1e-3])


def plot_root_locus(
    tf: TransferFunction,
    path: str,
    title: str,
    k_max: float | None = None,
    marks: tuple[float, ...] = (),
    stamp: str = "",
    what: str = "",
) -> None:
    """Closed-loop poles of delta = -k y for k from 0 to ``k_max``, k of the sign that is
    negative feedback where a loop is closed (``feedback_sign``), with labelled gains;
    the axes hold the design point (``marks``). ``what`` names the loop (plant, with
    servo), ``stamp`` the flight condition."""
    plt = _pyplot()
    sign = feedback_sign(tf)
    w_fast = max([abs(p) for p in tf.poles] + [1e-3])
    if k_max is None:  # ten times the gain that puts the crossover at the fastest pole
        k_max = 10.0 * abs(design_gain(tf, w_fast))
        k_max = max([k_max] + [3.0 * abs(m) for m in marks])
    k_max = sign * abs(k_max)
    scale = max([abs(x) for x in (*tf.poles, *tf.zeros)] + [1e-3])
    gains = locus_gains(tf, k_max, max_step=0.01 * scale)
    locus = root_locus(tf, gains)
    fig, ax = plt.subplots(figsize=(8, 6))
    for branch in locus.T:
        ax.plot(branch.real, branch.imag, "-", lw=1.2)
    ax.plot(tf.poles.real, tf.poles.imag, "x", ms=9, mew=2, color="k", label="poles (k = 0)")
    if len(tf.zeros):
        ax.plot(tf.zeros.real, tf.zeros.imag, "o", mfc="none", ms=9, color="k", label="zeros")
    lim = locus_limit(tf, marks)
    # the design gains first, so that their labels win over a nearby round gain's
    labelled = sorted({abs(m) for m in marks}) + sorted(
        {abs(k_max) * f for f in (0.01, 0.1, 1.0)} - {abs(m) for m in marks}
    )
    taken: list[complex] = [*tf.poles, *tf.zeros]  # no label on top of a singularity
    for kk in labelled:
        pts = closed_loop_poles(tf, sign * kk)
        design = any(abs(kk - abs(m)) <= 1e-12 * abs(m) for m in marks)
        color = "tab:green" if design else "tab:red"
        ax.plot(pts.real, pts.imag, "o" if design else ".", ms=6, color=color)
        for p in pts:
            if p.imag < 0.0 or any(abs(p - t) < 0.06 * lim for t in taken):
                continue
            taken.append(p)
            ax.annotate(
                f"k {sign * kk:.3g}" + (" (design)" if design else ""),
                (p.real, p.imag),
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
                color=color,
            )
    ax.axvline(0.0, color="k", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("Re (1/s)")
    ax.set_ylabel("Im (rad/s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    # keep the view on the singularities: far zeros (a non-minimum-phase one) are clipped
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_title(
        textwrap.fill(
            f"{title}: root locus of delta = -k y{what}, k 0 .. {k_max:.3g} "
            f"({'positive' if sign > 0 else 'negative'} k is negative feedback here)",
            90,
        )
        + (f"\n{stamp}" if stamp else ""),
        fontsize=9,
    )
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.09, top=0.86)
    _save(fig, path)


def locus_channels(
    tfs: dict[str, TransferFunction], gains: dict, all_loci: bool = False
) -> list[str]:
    """The channels that get a root locus: the loops with a gain (those a designer
    closes), or with ``all_loci`` every channel with a path from its input."""
    dead = negligible_channels(tfs)
    return [k for k in tfs if k not in dead and (all_loci or k in gains)]


def plot_all(
    found: list[Mode],
    tfs: dict[str, TransferFunction],
    out_dir: str,
    name: str,
    gains: dict[str, tuple[float, str]] | None = None,
    plan: dict | None = None,
    setup=None,
    stamp: str = "",
    all_loci: bool = False,
) -> list[str]:
    """Pole map, a Bode plot for every live channel and a root locus for every loop with
    margins (every live channel with ``all_loci``), as PNGs.

    ``gains``: (k, rule) of the loops with margins (``hil.reports.linear_output.loop_gains``), or
    ``plan`` (``loop_design.plan_loops``: the loops as flown, their design crossovers);
    the other channels are drawn open loop. ``setup``: what the loops are flown through;
    the root loci are of the plant with the servo (no delay or hold). ``stamp``: the
    flight condition, on every plot.
    """
    from dynamics.linear.loop import LoopSetup, continuous_loop
    from hil.errors import UserError

    gains = dict(gains or {})
    if plan is not None:
        gains.update({k: (p.k, p.rule) for k, p in plan.items()})
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create {out}: {exc.strerror or exc}") from None
    written = [str(out / "poles.png")]
    plot_poles(found, written[0], f"{name}: poles" + (f" ({stamp})" if stamp else ""))
    dead = negligible_channels(tfs)
    loci = locus_channels(tfs, gains, all_loci)
    for key, tf in tfs.items():
        if key in dead:
            continue
        tag = key.replace("/", "_")
        k, rule = gains.get(key, (None, ""))
        pl = (plan or {}).get(key)
        loops = pl.margins.loops if pl is not None else None
        design = pl.design_rad_s if pl is not None else None
        plot_bode(
            tf,
            str(out / f"bode_{tag}.png"),
            f"{name}: {key}",
            k,
            rule,
            loops,
            design,
            stamp,
            setup,
        )
        written.append(str(out / f"bode_{tag}.png"))
        if key not in loci:
            continue
        marks = () if k is None else (abs(k),)
        servo = setup.servo if setup is not None and tf.input in ("de", "da", "dr") else None
        locus_tf = continuous_loop(tf, LoopSetup(servo)) if servo is not None else tf
        what = " (plant with the servo)" if servo is not None else " (plant)"
        plot_root_locus(
            locus_tf,
            str(out / f"rlocus_{tag}.png"),
            f"{name}: {key}",
            marks=marks,
            stamp=stamp,
            what=what,
        )
        written.append(str(out / f"rlocus_{tag}.png"))
    return written

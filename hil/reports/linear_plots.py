"""Plots of linear models: pole map, Bode diagrams with margins, root loci (matplotlib)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from dynamics.linear.margins import (
    bode,
    closed_loop_poles,
    crossovers,
    design_gain,
    feedback_sign,
    locus_gains,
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


def plot_bode(
    tf: TransferFunction, path: str, title: str, k: float | None = None, rule: str = ""
) -> None:
    """Magnitude and phase of k G(jw) with every crossover marked; without ``k`` the
    open-loop G (k = 1) with no margins (a channel no loop is closed on)."""
    plt = _pyplot()
    gain = 1.0 if k is None else k
    w, db, ph = bode(tf, k=gain)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    a1.semilogx(w, db)
    a1.axhline(0.0, color="k", lw=0.8)
    a1.set_ylabel("magnitude (dB)")
    a2.semilogx(w, ph)
    a2.axhline(-180.0, color="k", lw=0.8)
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("w (rad/s)")
    notes = []
    if k is not None:
        mg = margins(tf, k)
        gains, phases = crossovers(tf, k)
        for i, x in enumerate(gains):
            for ax in (a1, a2):
                ax.axvline(x, color="g", ls="--", lw=1, label="gain crossover" if i == 0 else None)
        for i, x in enumerate(phases):
            for ax in (a1, a2):
                ax.axvline(x, color="r", ls=":", lw=1, label="phase crossover" if i == 0 else None)
        if mg.gain_crossover_rad_s is not None:
            notes.append(
                f"PM {mg.phase_margin_deg:.1f} deg at {mg.gain_crossover_rad_s:.3g} rad/s"
                + (f" (smallest of {len(gains)} gain crossovers)" if len(gains) > 1 else "")
            )
        if mg.phase_crossover_rad_s is not None:
            notes.append(f"GM {mg.gain_margin_db:.1f} dB at {mg.phase_crossover_rad_s:.3g} rad/s")
        notes.append(
            f"closed loop {'stable' if mg.closed_loop_stable else 'UNSTABLE'}, "
            f"{mg.open_loop_unstable_poles} open-loop RHP poles"
        )
        head = f"{title}: loop delta = -k y, k = {k:.4g}" + (f" ({rule})" if rule else "")
    else:
        head = f"{title}: open-loop G(jw) (no loop closed on this channel)"
    for x, kind in _axis_roots(tf):
        a2.axvline(x, color="m", ls="-.", lw=1)
        a2.annotate(
            f"undamped {kind} at {x:.3g} rad/s:\nphase steps 180 deg",
            (x, float(np.nanmean(ph))),
            fontsize=7,
            color="m",
            xytext=(4, 0),
            textcoords="offset points",
        )
    for ax in (a1, a2):
        ax.grid(True, which="both", alpha=0.3)
    if k is not None and (gains or phases):
        a1.legend(fontsize=7, loc="best")
    wrapped = textwrap.fill(head, 90) + (
        "\n" + textwrap.fill("; ".join(notes), 100) if notes else ""
    )
    fig.suptitle(wrapped, fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def plot_root_locus(
    tf: TransferFunction,
    path: str,
    title: str,
    k_max: float | None = None,
    marks: tuple[float, ...] = (),
) -> None:
    """Closed-loop poles of delta = -k y for k from 0 to ``k_max``, k of the sign that is
    negative feedback where a loop is closed (``feedback_sign``), with labelled gains."""
    plt = _pyplot()
    sign = feedback_sign(tf)
    w_fast = max([abs(p) for p in tf.poles] + [1e-3])
    if k_max is None:  # ten times the gain that puts the crossover at the fastest pole
        k_max = 10.0 * abs(design_gain(tf, w_fast))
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
    near = [x for x in (*tf.poles, *tf.zeros) if abs(x) <= 3.0 * w_fast]
    lim = 1.5 * max([abs(x) for x in near] + [1e-3])
    labelled = sorted({abs(k_max) * f for f in (0.01, 0.1, 1.0)} | {abs(m) for m in marks})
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
            f"{title}: root locus of delta = -k y, k 0 .. {k_max:.3g} "
            f"({'positive' if sign > 0 else 'negative'} k is negative feedback here)",
            90,
        ),
        fontsize=9,
    )
    fig.tight_layout()
    _save(fig, path)


def plot_all(
    found: list[Mode],
    tfs: dict[str, TransferFunction],
    out_dir: str,
    name: str,
    gains: dict[str, tuple[float, str]] | None = None,
) -> list[str]:
    """Pole map, and a Bode plot and root locus for every live channel, as PNGs.

    ``gains``: (k, rule) of the loops with margins (``hil.reports.linear_output.loop_gains``);
    the other channels are drawn open loop.
    """
    from hil.errors import UserError

    gains = gains or {}
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create {out}: {exc.strerror or exc}") from None
    written = [str(out / "poles.png")]
    plot_poles(found, written[0], f"{name}: poles")
    dead = negligible_channels(tfs)
    for key, tf in tfs.items():
        if key in dead:
            continue
        tag = key.replace("/", "_")
        k, rule = gains.get(key, (None, ""))
        plot_bode(tf, str(out / f"bode_{tag}.png"), f"{name}: {key}", k, rule)
        marks = () if k is None else (abs(k),)
        plot_root_locus(tf, str(out / f"rlocus_{tag}.png"), f"{name}: {key}", marks=marks)
        written += [str(out / f"bode_{tag}.png"), str(out / f"rlocus_{tag}.png")]
    return written

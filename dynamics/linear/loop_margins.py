"""Margins of a channel's loop as flown: the plant alone, with servo and delay, and sampled.

For one channel and gain k: the margins of k G (the plant), of k G S P (servo S and the
delay's Pade approximant P, continuous) and, with a rate, of the ZOH equivalent
k G_d(z). The flown loop (the last one there is) is the one reported as the loop's
margins. A gain crossover above the servo's bandwidth (it no longer follows there) or
above the Nyquist frequency (the sampled loop cannot act there) is flagged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynamics.linear.loop import LoopSetup, flown_loops
from dynamics.linear.margins import FLOOR_RAD_S, Margins, crossovers, magnitude, margins
from dynamics.linear.statespace import LinearModel
from dynamics.linear.transfer import TransferFunction


@dataclass(frozen=True)
class LoopMargins:
    """The three loops' margins (None where the loop is not modelled) and warnings."""

    plant: Margins
    continuous: Margins | None
    discrete: Margins | None
    loops: dict[str, TransferFunction]
    warnings: tuple[str, ...]
    description: str

    @property
    def flown(self) -> Margins:
        """The margins of the loop as flown (discrete, else continuous, else plant)."""
        return self.discrete or self.continuous or self.plant

    @property
    def flown_tf(self) -> TransferFunction:
        """The transfer function of the loop as flown."""
        return self.loops.get("discrete") or self.loops.get("continuous") or self.loops["plant"]


def crossover_warnings(gains: list[float], setup: LoopSetup, fins: bool, where: str) -> list[str]:
    """WARNING lines for gain crossovers above the servo bandwidth or the Nyquist frequency."""
    out = []
    nyq = setup.nyquist_rad_s
    bw = setup.servo.bandwidth_rad_s if (fins and setup.servo is not None) else None
    for w in gains:
        if bw is not None and w > bw:
            out.append(
                f"WARNING: {where} gain crossover {w:.3g} rad/s is above the servo's "
                f"bandwidth {bw:.3g} rad/s"
            )
        if nyq is not None and w > nyq:
            out.append(
                f"WARNING: {where} gain crossover {w:.3g} rad/s is above the Nyquist "
                f"frequency {nyq:.3g} rad/s of {setup.rate_hz:g} Hz"
            )
    return out


def loop_margins(
    lin: LinearModel,
    tf: TransferFunction,
    k: float,
    setup: LoopSetup,
    decoupled: bool,
    design_rad_s: float | None = None,
    loops: dict[str, TransferFunction] | None = None,
) -> LoopMargins:
    """The margins of channel ``tf`` at gain ``k``, plant alone and as flown.

    ``design_rad_s``: the crossover the gain was chosen for (flagged, its margin the
    reported one); crossovers below ``FLOOR_RAD_S`` are left out. ``loops``: the loops
    to use instead of ``tf``'s own (``successive_loops``: around a closed rate loop).
    """
    fins = tf.input in ("de", "da", "dr")
    if loops is None:
        loops = {"plant": tf}
        cont_tf, disc_tf = flown_loops(lin, tf, setup, decoupled)
        if (fins and setup.servo is not None) or setup.has_delay:
            loops["continuous"] = cont_tf
        if disc_tf is not None:
            loops["discrete"] = disc_tf

    def mg(name: str) -> Margins | None:
        if name not in loops:
            return None
        return margins(loops[name], k, design_rad_s=design_rad_s, floor_rad_s=FLOOR_RAD_S)

    warn: list[str] = []
    # the continuous loops' crossovers: the sampled loop's all lie below the Nyquist
    for name, label in (("continuous", "servo+delay loop's"), ("plant", "plant-only loop's")):
        if name in loops:
            gains, _ = crossovers(loops[name], k)
            for line in crossover_warnings(
                [w for w in gains if w >= FLOOR_RAD_S], setup, fins, label
            ):
                if line not in warn:
                    warn.append(line)
    return LoopMargins(
        mg("plant"), mg("continuous"), mg("discrete"), loops, tuple(warn), setup.describe()
    )


def flown_magnitude(
    lin: LinearModel,
    tf: TransferFunction,
    setup: LoopSetup,
    decoupled: bool,
    w: float,
    loops: dict[str, TransferFunction] | None = None,
) -> float:
    """|G(jw)| of the loop as flown at ``w`` (the discrete loop's below the Nyquist
    frequency, else the continuous loop's), for choosing a gain at a crossover."""
    if loops is None:
        cont_tf, disc_tf = flown_loops(lin, tf, setup, decoupled)
    else:
        cont_tf = loops.get("continuous", loops["plant"])
        disc_tf = loops.get("discrete")
    use = disc_tf if disc_tf is not None and w < math.pi * (setup.rate_hz or 0.0) else cont_tf
    return float(magnitude(use, np.array([w]))[0])

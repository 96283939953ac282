"""Which loops get margins, at which gains, flown through what: the plan of a report.

Without a given gain, the rate loops and the attitude loops at their design gains
(``margins.design_loop_gains``), each gain putting the crossover of the loop as flown at
its stated frequency; with ``successive`` each attitude loop is closed around its rate
loop (already closed at its own gain), else it is attitude feedback alone. With a given
gain, every live channel at that gain (no design crossover).
"""

from __future__ import annotations

from dataclasses import dataclass

from dynamics.linear.loop import LoopSetup, successive_loops
from dynamics.linear.loop_margins import LoopMargins, flown_magnitude, loop_margins
from dynamics.linear.margins import ATTITUDE_LOOPS, design_loop_gains
from dynamics.linear.statespace import LinearModel
from dynamics.linear.subsystems import split
from dynamics.linear.transfer import TransferFunction, negligible_channels


@dataclass(frozen=True)
class PlannedLoop:
    """One loop of the report: its gain, the rule it came from, the design crossover
    (None with a given gain), the rate loop it is closed around (key, k) or None, and
    its margins."""

    k: float
    rule: str
    design_rad_s: float | None
    inner: tuple[str, float] | None
    margins: LoopMargins


def plan_loops(
    lin: LinearModel,
    tfs: dict[str, TransferFunction],
    found,
    loop_gain: float | None,
    setup: LoopSetup,
    successive: bool = False,
) -> dict[str, PlannedLoop]:
    """The loops with margins, by channel key (module docstring)."""
    decoupled = split(lin).decoupled
    dead = negligible_channels(tfs)
    cache: dict[tuple, dict[str, TransferFunction]] = {}

    def around(key: str, inner: tuple[str, float] | None):
        if not successive or inner is None or inner[0] not in tfs:
            return None
        ck = (key, inner)
        if ck not in cache:
            cache[ck] = successive_loops(lin, tfs[key], tfs[inner[0]], inner[1], setup, decoupled)
        return cache[ck]

    def mag(key: str, w: float, inner=None) -> float:
        return flown_magnitude(lin, tfs[key], setup, decoupled, w, around(key, inner))

    if loop_gain is not None:
        gains = {k: (loop_gain, "--loop-gain", None) for k, tf in tfs.items() if k not in dead}
    else:
        designed = design_loop_gains(tfs, found, mag)
        gains = {k: (g.k, g.rule, g.crossover_rad_s) for k, g in designed.items() if k not in dead}
    out = {}
    for key, (k, rule, w_c) in gains.items():
        if tfs[key].gain == 0.0:
            continue
        inner = None
        if successive and key in ATTITUDE_LOOPS and ATTITUDE_LOOPS[key] in gains:
            inner = (ATTITUDE_LOOPS[key], gains[ATTITUDE_LOOPS[key]][0])
        lm = loop_margins(lin, tfs[key], k, setup, decoupled, w_c, around(key, inner))
        out[key] = PlannedLoop(k, rule, w_c, inner, lm)
    return out

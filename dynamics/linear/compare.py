"""Where the analytic and numerical models part: entries beyond the stated 1 % of a block.

The dynamic rows (forces X Y Z over m, moments L M N over I) of A (against the velocities
u v w and the rates p q r) and of B (against each input) are compared block by block:
an entry differs when |analytic - numerical| exceeds ``TOLERANCE`` times the largest
numerical entry of its block, the scale the tests hold the two models to (blocks of
round-off, below 1e-9 of their columns, are skipped). Near apogee
(large reference alpha) the derivative model, linear in alpha, parts from the nonlinear
one it was differentiated from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynamics.linear.statespace import LinearModel

TOLERANCE = 0.01
ROUND_OFF = 1e-9  # a block this small beside the rest of its columns is round-off
_ROWS = ("X", "Y", "Z", "L", "M", "N")
_STATES = ("u", "v", "w", "p", "q", "r")


@dataclass(frozen=True)
class Difference:
    """One entry beyond the tolerance: its name (``M_de``, ``Z_w``), both values, and the
    difference relative to the numerical value (None where that is 0)."""

    entry: str
    numerical: float
    analytic: float
    relative: float | None


def _blocks(m: np.ndarray, cols: list[tuple[str, list[int]]]):
    for rows in ((0, 1, 2), (3, 4, 5)):
        for names, idx in cols:
            yield rows, names, idx


def differences(num: LinearModel, ana: LinearModel) -> list[Difference]:
    """The entries where ``ana`` and ``num`` differ beyond ``TOLERANCE`` of their block,
    largest relative difference first."""
    out = []
    pairs = [
        (num.A, ana.A, [(_STATES[:3], [0, 1, 2]), (_STATES[3:], [3, 4, 5])]),
        (num.B, ana.B, [((name,), [j]) for j, name in enumerate(num.input_names)]),
    ]
    for mn, ma, cols in pairs:
        for rows, names, idx in _blocks(mn, cols):
            block = mn[np.ix_(rows, idx)]
            scale = float(np.max(np.abs(block), initial=0.0))
            column = float(np.max(np.abs(mn[:6, idx]), initial=0.0))
            if scale <= ROUND_OFF * column:  # a block of round-off (an aileron's force)
                continue
            for r in rows:
                for name, c in zip(names, idx, strict=True):
                    d = ma[r, c] - mn[r, c]
                    if abs(d) > TOLERANCE * scale:
                        rel = d / mn[r, c] if mn[r, c] != 0.0 else None
                        out.append(Difference(f"{_ROWS[r]}_{name}", mn[r, c], ma[r, c], rel))
    out.sort(key=lambda x: -abs(x.relative) if x.relative is not None else -np.inf)
    return out

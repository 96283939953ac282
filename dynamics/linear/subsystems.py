"""Longitudinal, lateral-directional and position subsystems, and how coupled they are.

The split (10.5.0.1) is exact when the off-diagonal blocks vanish; for a spinning rocket
the gyroscopic (I_x - I_y) p0 terms couple them (errata 26). ``coupling`` says how far
from exact: with the states scaled to angles (velocities / V0), it is
sqrt(|A_LT| |A_TL|) / max(|A_LL|, |A_TT|) (2-norms): zero when either off-diagonal block
is zero (the system is then block-triangular and the subsystem eigenvalues are exact),
and of the order of the relative eigenvalue shift the coupling causes. The shifts are
measured per eigenvalue, relative to its own size, so that a slow mode's shift is not
hidden behind the fast modes: ``eigenvalue_shift`` what the planes' coupling does to the
rigid-body eigenvalues, ``position_feedback`` what the position states (altitude through
density and gravity) do to them; the speed and pitch-drift modes feel the latter.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from dynamics.linear.statespace import LATERAL, LONGITUDINAL, POSITION, LinearModel

COUPLING_SMALL = 0.05  # below this the subsystems are used on their own
SHIFT_FLOOR = 1e-6  # 1/s: eigenvalues smaller than this are compared absolutely


@dataclass(frozen=True)
class Subsystem:
    """A block of the model: its state indices (into the 12-state), A and B."""

    name: str
    states: tuple[int, ...]
    A: np.ndarray
    B: np.ndarray


@dataclass(frozen=True)
class Split:
    """The three subsystems and the coupling measures.

    ``coupling``: longitudinal/lateral coupling (module docstring). ``eigenvalue_shift``:
    largest relative distance |lambda_9 - lambda_sub| / |lambda_9| between the eigenvalues
    of the 9-state rigid-body block and those of the two subsystems, matched one to one.
    ``position_feedback``: the same between the full 12-state A and the 9-state block
    (what removing the position feedback does to each rigid-body mode; the slow speed and
    pitch-drift modes move by percent where the fast ones do not move at all).
    """

    longitudinal: Subsystem
    lateral: Subsystem
    position: Subsystem
    coupling: float
    eigenvalue_shift: float
    position_feedback: float

    @property
    def decoupled(self) -> bool:
        """Whether the coupling between the two parts is small enough to ignore."""
        return self.coupling < COUPLING_SMALL


def subsystem(lin: LinearModel, name: str, states: tuple[int, ...]) -> Subsystem:
    """The rows and columns of ``states`` of a linear model, as a subsystem."""
    idx = list(states)
    return Subsystem(name, tuple(states), lin.A[np.ix_(idx, idx)], lin.B[idx, :])


def _scaled(lin: LinearModel) -> np.ndarray:
    v0 = max(lin.condition.airspeed, 1.0)
    scale = np.array([v0] * 3 + [1.0] * 6 + [v0] * 3)
    return lin.A * scale[np.newaxis, :] / scale[:, np.newaxis]


def relative_shift(approx: np.ndarray, exact: np.ndarray) -> float:
    """Largest |a - e| / max(|e|, SHIFT_FLOOR) over a one-to-one matching of ``approx``
    to the nearest of ``exact`` (``exact`` may hold more eigenvalues than ``approx``)."""
    if len(approx) == 0 or len(exact) == 0:
        return 0.0
    cost = np.abs(np.asarray(approx)[:, None] - np.asarray(exact)[None, :])
    r, c = linear_sum_assignment(cost)
    rel = cost[r, c] / np.maximum(np.abs(np.asarray(exact)[c]), SHIFT_FLOOR)
    return float(np.max(rel))


def split(lin: LinearModel) -> Split:
    """Split ``lin`` into subsystems and measure their coupling."""
    a = _scaled(lin)
    lo, la = list(LONGITUDINAL), list(LATERAL)
    a_ll = np.linalg.norm(a[np.ix_(lo, lo)], 2)
    a_tt = np.linalg.norm(a[np.ix_(la, la)], 2)
    a_lt = np.linalg.norm(a[np.ix_(lo, la)], 2)
    a_tl = np.linalg.norm(a[np.ix_(la, lo)], 2)
    coupling = float(np.sqrt(a_lt * a_tl) / max(a_ll, a_tt, 1e-300))
    long_s = subsystem(lin, "longitudinal", LONGITUDINAL)
    lat_s = subsystem(lin, "lateral", LATERAL)
    sub_eig = np.concatenate([np.linalg.eigvals(long_s.A), np.linalg.eigvals(lat_s.A)])
    rigid_eig = np.linalg.eigvals(lin.A[:9, :9])
    shift = relative_shift(sub_eig, rigid_eig)
    feedback = relative_shift(rigid_eig, np.linalg.eigvals(lin.A))
    return Split(
        long_s,
        lat_s,
        subsystem(lin, "position", POSITION),
        coupling,
        shift,
        feedback,
    )

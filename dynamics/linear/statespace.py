"""The 12-state linear model x' = A x + B u and the names of its states and inputs.

Attitude is a small rotation vector of the body relative to the reference attitude, in
body axes (q = q_ref * [1, dphi/2], errata 13): dphi_x is roll, dphi_y pitch and dphi_z
yaw about the body axes, so the model has no Euler singularity and holds in vertical
flight. For a reference near level flight they equal the Euler perturbations
(d phi, d theta, d psi).

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

STATE_NAMES = (
    "du",
    "dv",
    "dw",
    "dp",
    "dq",
    "dr",
    "dphi_x",
    "dphi_y",
    "dphi_z",
    "dn",
    "de",
    "dd",
)
STATE_UNITS = ("m/s",) * 3 + ("rad/s",) * 3 + ("rad",) * 3 + ("m",) * 3
FIN_INPUTS = ("de", "da", "dr")
TVC_INPUTS = ("tvc_pitch", "tvc_yaw")

# state indices
U, V, W, P, Q, R, PHI_X, PHI_Y, PHI_Z, N, E, D = range(12)
LONGITUDINAL = (U, W, Q, PHI_Y)
LATERAL = (V, P, R, PHI_X, PHI_Z)
POSITION = (N, E, D)


@dataclass(frozen=True)
class FlightCondition:
    """Scalars of the reference condition the model was built about (SI, rad)."""

    t: float
    altitude: float  # m above the pad
    airspeed: float
    mach: float
    qbar: float
    rho: float
    alpha: float
    beta: float
    mass: float
    x_cg: float
    ixx: float
    iyy: float
    izz: float
    thrust: float
    pitch: float  # elevation of the body x axis above the horizon, rad
    gravity: float


@dataclass(frozen=True)
class LinearModel:
    """x' = A x + B u about ``condition``; ``method`` is "numerical" or "analytic"."""

    A: np.ndarray
    B: np.ndarray
    input_names: tuple[str, ...]
    condition: FlightCondition
    method: str
    fin_set: str = ""
    error_A: np.ndarray | None = field(default=None, compare=False)
    error_B: np.ndarray | None = field(default=None, compare=False)

    @property
    def state_names(self) -> tuple[str, ...]:
        """The 12 perturbation state names, in A's order."""
        return STATE_NAMES

    def input_index(self, name: str) -> int:
        """Column of input ``name`` in B (ValueError if the model has no such input)."""
        return self.input_names.index(name)

    def has_input(self, name: str) -> bool:
        """Whether the model has the input ``name``."""
        return name in self.input_names


def input_names(has_fins: bool, tvc: bool) -> tuple[str, ...]:
    """Input names of a model with a movable fin set and/or TVC."""
    return (FIN_INPUTS if has_fins else ()) + (TVC_INPUTS if tvc else ())

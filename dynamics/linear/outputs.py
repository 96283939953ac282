"""The output equation y = C x + D u: the channels' outputs and the accelerometer's.

The attitude, rate, angle-of-attack, sideslip and height outputs are rows of C
(``transfer.output_row``, D = 0). The accelerometer at the IMU's lever arm r (body
axes, from the CG) reads the specific force there,

    a = F / m + w' x r + w x (w x r)

(F the non-gravitational force: aerodynamics and thrust), whose perturbation depends on
the state and, through the fins' force and moment, directly on the inputs (D != 0). Its
rows are central differences of the nonlinear model at the Jacobian's steps, with the
same Richardson extrapolation (``jacobian``). n_z = -a_z / g0 is the normal load factor
in g (positive for a pull toward body -z, g0 = 9.80665 m/s^2).
"""

from __future__ import annotations

import numpy as np

from dynamics.flight import FlightModel
from dynamics.linear.inputs import ControlInputs
from dynamics.linear.jacobian import INPUT_STEP, PerturbedModel, _column, state_steps
from dynamics.linear.statespace import LinearModel
from dynamics.linear.transfer import OUTPUTS, output_row
from dynamics.linear.trim import ReferenceCondition

G0 = 9.80665
ACCEL_OUTPUTS = ("a_x", "a_y", "a_z", "n_z")


def _accel(pm: PerturbedModel, lever_arm: np.ndarray, x, u) -> np.ndarray:
    s = pm.state(x)
    _, ev = pm.model.evaluate(pm.ref.t, s, pm.controls.flight_inputs(pm.ref, u))
    w = np.array(s[10:13])
    wdot = np.array([ev.pdot, ev.qdot, ev.rdot])
    a = np.array([ev.fx, ev.fy, ev.fz]) / ev.mass
    a = a + np.cross(wdot, lever_arm) + np.cross(w, np.cross(w, lever_arm))
    return np.append(a, -a[2] / G0)


def accelerometer_rows(
    model: FlightModel,
    ref: ReferenceCondition,
    controls: ControlInputs,
    lever_arm=(0.0, 0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """(C, D) rows of a_x, a_y, a_z (m/s^2) and n_z (g) at ``lever_arm`` (m, body axes)."""
    pm = PerturbedModel(model, ref, controls)
    r = np.asarray(lever_arm, dtype=float)
    nu = len(controls.names)
    u0, x0 = [0.0] * nu, [0.0] * 12
    c = np.zeros((4, 12))
    d = np.zeros((4, nu))
    for i, h in enumerate(state_steps(model, ref)):
        c[:, i], _ = _column(lambda e: _accel(pm, r, e, u0), 12, i, h)
    for j in range(nu):
        d[:, j], _ = _column(lambda e: _accel(pm, r, x0, e), nu, j, INPUT_STEP)
    return c, d


def output_matrices(
    lin: LinearModel,
    model: FlightModel,
    ref: ReferenceCondition,
    controls: ControlInputs,
    lever_arm=(0.0, 0.0, 0.0),
) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """(names, C, D): the channels' outputs (``transfer.OUTPUTS``) then the accelerometer's."""
    rows = np.array([output_row(lin, name) for name in OUTPUTS])
    c_acc, d_acc = accelerometer_rows(model, ref, controls, lever_arm)
    c = np.vstack([rows, c_acc])
    d = np.vstack([np.zeros((len(OUTPUTS), len(lin.input_names))), d_acc])
    return OUTPUTS + ACCEL_OUTPUTS, c, d

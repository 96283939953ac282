"""A and B by numerical differentiation of the nonlinear flight model (central differences).

Each column is a central difference at steps h and h/2 combined by Richardson
extrapolation, (4 D(h/2) - D(h)) / 3, which is exact to O(h^4); |D(h/2) - D(h)| / 3 is
kept as the error estimate. Steps are scaled to the variable: a fraction of the airspeed
for velocities, of V / L for rates, 1e-5 rad for attitude, 1 m for position, 1e-4 rad
for controls.

The attitude perturbation is the body-axis rotation vector dphi with
q = q_ref * [sqrt(1 - |dphi|^2 / 4), dphi / 2] (errata 13). Its rate, taken relative to
the reference attitude moving at the reference rates w0, is
dphi' = 2 vec(q_ref^-1 * q') - vec(w0 * dq), which is dw - w0 x dphi to first order.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math

import numpy as np

from dynamics import state as sv
from dynamics.flight import FlightModel
from dynamics.linear.inputs import ControlInputs
from dynamics.linear.statespace import LinearModel
from dynamics.linear.trim import ReferenceCondition, flight_condition


def _qmul(a, b):
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


class PerturbedModel:
    """f(x, u): the 12-state perturbation rates of the nonlinear model about ``ref``."""

    def __init__(self, model: FlightModel, ref: ReferenceCondition, controls: ControlInputs):
        self.model = model
        self.ref = ref
        self.controls = controls
        s = ref.s
        self.q_ref = tuple(s[sv.QUATERNION])
        self.q_conj = (s[sv.Q0], -s[sv.Q1], -s[sv.Q2], -s[sv.Q3])
        self.w0 = tuple(s[sv.RATES])

    def state(self, x) -> list[float]:
        """The 13-float flight-model state of perturbation ``x``."""
        s = self.ref.s
        hx, hy, hz = 0.5 * x[6], 0.5 * x[7], 0.5 * x[8]
        dq = (math.sqrt(max(0.0, 1.0 - hx * hx - hy * hy - hz * hz)), hx, hy, hz)
        q = _qmul(self.q_ref, dq)
        return [
            s[sv.N] + x[9],
            s[sv.E] + x[10],
            s[sv.D] + x[11],
            s[sv.U] + x[0],
            s[sv.V] + x[1],
            s[sv.W] + x[2],
            *q,
            s[sv.P] + x[3],
            s[sv.Q] + x[4],
            s[sv.R] + x[5],
        ]

    def rates(self, x, u) -> np.ndarray:
        """The 12 perturbation rates at perturbation ``x`` and input ``u``."""
        s = self.state(x)
        ds = self.model.derivatives(self.ref.t, s, self.controls.flight_inputs(self.ref, u))
        qd = _qmul(self.q_conj, tuple(ds[sv.QUATERNION]))
        dq = _qmul(self.q_conj, tuple(s[sv.QUATERNION]))
        w0x, w0y, w0z = self.w0
        # vec(w0 * dq) for the pure quaternion w0: dq_w w0 + w0 x dq_v
        c = (
            dq[0] * w0x + w0y * dq[3] - w0z * dq[2],
            dq[0] * w0y + w0z * dq[1] - w0x * dq[3],
            dq[0] * w0z + w0x * dq[2] - w0y * dq[1],
        )
        return np.array(
            [
                ds[sv.U],
                ds[sv.V],
                ds[sv.W],
                ds[sv.P],
                ds[sv.Q],
                ds[sv.R],
                2.0 * qd[1] - c[0],
                2.0 * qd[2] - c[1],
                2.0 * qd[3] - c[2],
                ds[sv.N],
                ds[sv.E],
                ds[sv.D],
            ]
        )


def state_steps(model: FlightModel, ref: ReferenceCondition) -> list[float]:
    """Difference steps for the 12 states (see the module docstring)."""
    s = ref.s
    speed = max(math.sqrt(s[sv.U] ** 2 + s[sv.V] ** 2 + s[sv.W] ** 2), 1.0)
    hv = 1e-4 * speed
    hw = 1e-4 * max(1.0, speed / model.airframe.length)
    return [hv] * 3 + [hw] * 3 + [1e-5] * 3 + [1.0] * 3


INPUT_STEP = 1e-4  # rad


def _column(f, n: int, i: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    def diff(step: float) -> np.ndarray:
        e = [0.0] * n
        e[i] = step
        plus = f(e)
        e[i] = -step
        return (plus - f(e)) / (2.0 * step)

    d1, d2 = diff(h), diff(0.5 * h)
    return (4.0 * d2 - d1) / 3.0, np.abs(d2 - d1) / 3.0


def numerical_model(
    model: FlightModel, ref: ReferenceCondition, controls: ControlInputs
) -> LinearModel:
    """A (12 x 12) and B (12 x m) of ``model`` about ``ref`` by central differences."""
    pm = PerturbedModel(model, ref, controls)
    names = controls.names
    nu = len(names)
    u0 = [0.0] * nu
    x0 = [0.0] * 12
    a = np.zeros((12, 12))
    ea = np.zeros((12, 12))
    for i, h in enumerate(state_steps(model, ref)):
        a[:, i], ea[:, i] = _column(lambda e: pm.rates(e, u0), 12, i, h)
    b = np.zeros((12, nu))
    eb = np.zeros((12, nu))
    for j in range(nu):
        b[:, j], eb[:, j] = _column(lambda e: pm.rates(x0, e), nu, j, INPUT_STEP)
    cond = flight_condition(model, ref)
    return LinearModel(a, b, names, cond, "numerical", controls.fin_set, ea, eb)

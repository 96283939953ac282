"""A small fin step: the linear model's response matches the nonlinear model's over 1 s.

Coast at t = 8 s (burnout is at 3.2 s). The nonlinear model is integrated twice from the
same reference state with RK4 at 1 ms, once with a 0.5 deg elevator (canards) and once
without; their difference, expressed in the model's perturbation states (the attitude as
2 vec(q_nominal^-1 q_step)), is the response to the step alone. The linear response is
x(t) = integral_0^t exp(A s) ds B du, from the exponential of the augmented matrix
[[A, B du], [0, 0]] (Van Loan), independent of any time stepping.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from dynamics.flight import FREE, Inputs, rk4_step
from dynamics.linear.inputs import control_inputs
from dynamics.linear.jacobian import numerical_model
from dynamics.linear.statespace import PHI_Y, Q, W
from dynamics.linear.trim import reference_at_time
from tests.linear_cases import plant


def _qmul(a, b):
    return (
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    )


def _difference(s_step, s_nom) -> np.ndarray:
    qn = (s_nom[6], -s_nom[7], -s_nom[8], -s_nom[9])
    dq = _qmul(qn, s_step[6:10])
    d = [a - b for a, b in zip(s_step, s_nom, strict=True)]
    return np.array([*d[3:6], *d[10:13], 2 * dq[1], 2 * dq[2], 2 * dq[3], *d[0:3]])


def test_elevator_step_linear_matches_nonlinear_over_one_second():
    rocket, model, rows = plant()
    ci = control_inputs(rocket.airframe, "canards")
    t0 = 8.0
    ref = reference_at_time(rows, t0)
    lin = numerical_model(model, ref, ci)
    de = math.radians(0.5)
    step_inputs = ci.flight_inputs(ref, [de, 0.0, 0.0])
    nominal = Inputs(ref.deflections, phase=FREE)
    h, n = 1e-3, 1000
    s_nom, s_step = list(ref.s), list(ref.s)
    times, nonlinear = [], []
    for k in range(n):
        t = t0 + k * h
        s_nom = rk4_step(model.derivatives, t, s_nom, h, nominal)
        s_step = rk4_step(model.derivatives, t, s_step, h, step_inputs)
        if (k + 1) % 50 == 0:
            times.append((k + 1) * h)
            nonlinear.append(_difference(s_step, s_nom))
    aug = np.zeros((13, 13))
    aug[:12, :12] = lin.A
    aug[:12, 12] = lin.B[:, 0] * de
    linear = [expm(aug * t)[:12, 12] for t in times]
    nonlinear = np.array(nonlinear)
    linear = np.array(linear)
    early = np.array(times) <= 0.3 + 1e-9
    for i in (W, Q, PHI_Y):
        peak = np.max(np.abs(linear[:, i]))
        assert peak > 0.0
        diff = np.abs(nonlinear[:, i] - linear[:, i])
        # over the first 0.3 s the frozen model holds to 5 % of the peak
        assert np.max(diff[early]) < 0.05 * peak, (i, diff, peak)
        # the reference decelerates by ~11 % over the second (drag 10 m/s^2 and gravity
        # 9.7 m/s^2 at 172 m/s), which detunes the 18 rad/s short period by as much and
        # shifts its phase by up to ~1 rad at 1 s on an oscillation decayed to ~15 %:
        # 20 % of the peak bounds that, and still fails on any wrong entry of A or B
        assert np.max(diff) < 0.20 * peak, (i, diff, peak)
    # and the response is well away from zero: the canard step pitches the nose up
    assert linear[-1, PHI_Y] > 0.0 and nonlinear[-1, PHI_Y] > 0.0

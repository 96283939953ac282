"""Numerical and analytic linear models agree, and carry the rigid-body terms by hand.

Tolerance: every entry of A and B agrees to 1 % of the largest entry of its block
(velocity, rate, attitude and position rows against velocity, rate, attitude, position
and input columns) plus 1e-6 absolute. The analytic model leaves out the Mach dependence
of the lift derivatives times alpha0 (alpha0 ~ 1e-3 rad here) and nothing else, so 1 % is
a generous bound that still catches any wrong sign, factor 2, missing 1/V or swapped axis.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dynamics import state as sv
from dynamics.aero.derivatives import aero_derivatives
from dynamics.linear.analytic import analytic_model
from dynamics.linear.inputs import control_inputs
from dynamics.linear.jacobian import numerical_model
from dynamics.linear.statespace import PHI_Y, PHI_Z, D, P, Q, U, V, W
from dynamics.linear.trim import ConditionError, reference_at_time, user_reference
from tests.linear_cases import plant

BLOCKS = (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12))


def assert_close(num: np.ndarray, ana: np.ndarray, rel: float = 0.01, abs_tol: float = 1e-6):
    for rows in BLOCKS:
        for cols in [*BLOCKS] if num.shape[1] == 12 else [slice(0, num.shape[1])]:
            n, a = num[rows, cols], ana[rows, cols]
            scale = max(np.max(np.abs(n), initial=0.0), np.max(np.abs(a), initial=0.0))
            assert np.all(np.abs(n - a) <= rel * scale + abs_tol), (rows, cols, n, a)


def _models(ref, tvc=False):
    rocket, model, _ = plant()
    ci = control_inputs(rocket.airframe, "canards", tvc=tvc)
    return numerical_model(model, ref, ci), analytic_model(model, ref, ci)


@pytest.mark.parametrize("t", [0.5, 2.0, 6.0, 12.0])
def test_numerical_and_analytic_agree_along_the_flight(t):
    _, _, rows = plant()
    num, ana = _models(reference_at_time(rows, t), tvc=t < 3.0)
    assert_close(num.A, ana.A)
    assert_close(num.B, ana.B)
    # the Richardson error estimate is far below the entries themselves
    assert np.max(num.error_A) < 1e-4 * np.max(np.abs(num.A))


def test_vertical_flight_gravity_and_kinematics_by_hand():
    # exactly vertical (pitch 90 deg): body x = -z_NED, so g_body = (-g, 0, 0) and
    # d(g_body)/d(dphi) = g_body x dphi = (0, g dphi_z, -g dphi_y): dw' = -g dphi_y,
    # dv' = +g dphi_z (eq 130 at theta0 = 90: -g0 sin(theta0)). Kinematics: dw' = +u0 dq,
    # dv' = -u0 dr (errata 23). Position: d(down)' = -du (body x points up).
    _, model, _ = plant()
    ref = user_reference(model, 0.4, 500.0)
    num, ana = _models(ref)
    g = num.condition.gravity
    u0 = num.condition.airspeed
    for lin in (num, ana):
        assert lin.A[W, PHI_Y] == pytest.approx(-g, rel=1e-6)
        assert lin.A[V, PHI_Z] == pytest.approx(g, rel=1e-6)
        assert lin.A[U, PHI_Y] == pytest.approx(0.0, abs=1e-6)
        assert lin.A[D, U] == pytest.approx(-1.0, rel=1e-9)
    # Z_q = q S d C_Z_q / (2 m V0) is small beside u0 in the dw' row
    der = aero_derivatives(model.airframe, num.condition.mach, num.condition.x_cg)
    c = num.condition
    sref, d = model.airframe.reference_area, model.airframe.diameter
    z_q = c.qbar * sref * d * der.CZ_q / (2.0 * c.mass * u0)
    assert num.A[W, Q] == pytest.approx(u0 + z_q, rel=1e-5)
    assert_close(num.A, ana.A)
    assert_close(num.B, ana.B)


def test_dimensional_derivatives_match_the_reference_formulas():
    # eqs (133)-(134) with errata 12: Z_w = q S C_Z_alpha / (m u0),
    # M_w = q S d C_m_alpha / (I_y u0), M_q = q S d^2 C_m_q / (2 I_y V0),
    # L_p = q S d^2 C_l_p / (2 I_x V0): each computed here from the derivative table
    _, model, rows = plant()
    num, _ = _models(reference_at_time(rows, 8.0))
    c = num.condition
    der = aero_derivatives(model.airframe, c.mach, c.x_cg)
    qs = c.qbar * model.airframe.reference_area
    d, v0 = model.airframe.diameter, c.airspeed
    assert num.A[W, W] == pytest.approx(qs * der.CZ_alpha / (c.mass * v0), rel=2e-3)
    assert num.A[Q, W] == pytest.approx(qs * d * der.Cm_alpha / (c.iyy * v0), rel=2e-3)
    assert num.A[Q, Q] == pytest.approx(qs * d * d * der.Cm_q / (2 * c.iyy * v0), rel=2e-3)
    assert num.A[P, P] == pytest.approx(qs * d * d * der.Cl_p / (2 * c.ixx * v0), rel=2e-3)


def test_fixed_fin_rocket_has_no_control_columns():
    rocket, model, rows = plant("highpower-transonic")
    ci = control_inputs(rocket.airframe)
    ref = reference_at_time(rows, 10.0)
    num = numerical_model(model, ref, ci)
    ana = analytic_model(model, ref, ci)
    assert num.B.shape == (12, 0) and num.input_names == ()
    assert_close(num.A, ana.A)


def test_bad_reference_conditions_are_refused():
    _, model, rows = plant()
    with pytest.raises(ConditionError, match="outside the free flight"):
        reference_at_time(rows, 1e4)
    with pytest.raises(ConditionError, match="outside the free flight"):
        reference_at_time(rows, 0.05)  # still on the rail
    with pytest.raises(ConditionError, match="positive Mach"):
        user_reference(model, -0.5, 100.0)
    with pytest.raises(ConditionError, match="altitude"):
        user_reference(model, 0.5, -10.0)
    assert math.isfinite(user_reference(model, 0.5, 100.0).s[sv.U])

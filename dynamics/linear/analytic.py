"""A and B from the stability and control derivatives (eqs 113-145 with errata 11-13, 22-23).

The aerodynamic loads are written in the form the derivatives define them, with
K = rho S / 2 and the rates made dimensionless by d / (2V) (errata 16: products, no
division by V):

    F_x = -K V^2 C_D0(V, h)
    F_y = K (C_Y_beta V v + d/2 C_Y_r V r + d/2 C_Y_p V p) + q S C_Y_delta delta
    F_z = K (C_Z_alpha V w + d/2 C_Z_q V q) + q S C_Z_delta delta
    L   = K d (C_l_beta V v + d/2 C_l_p V p) + q S d C_l_delta delta
    M   = K d (C_m_alpha V w + d/2 C_m_q V q) + q S d C_m_delta delta
    N   = K d (C_n_beta V v + d/2 C_n_r V r) + q S d C_n_delta delta

(C_Y_p = 0 for an axisymmetric rocket, section 7.4), and differentiated with the full
dependence of V on (u, v, w): at alpha0 = beta0 = 0 this gives exactly the dimensional
derivatives of (133)-(135), (142)-(144) with errata 12 (Z_w = q S C_Z_alpha / (m V0)), and
the X_u of errata 22 with its dynamic-pressure term 2 C_X0 (and C_D0's speed dependence).
The thrust of a solid motor does not depend on the state, so it adds no X_u term.

The rigid-body terms are exact linearisations in the singularity-free attitude of
errata 13 (body-axis rotation vector dphi, R = R0 (1 + [dphi x])):

    dV'   = dF / m - w0 x dV + V0 x dw + g_b0 x dphi + R0^T (0, 0, dg/dd) dd
    I dw' = dM - dw x (I w0) - w0 x (I dw)             (errata 2, tensor form)
    dphi' = dw - w0 x dphi
    dr'   = R0 dV - R0 (V0 x dphi)                    (errata 3)

which, for a level reference, reproduce (113)-(115) with the corrected gravity and
kinematic terms of errata 11 and 23. The variation of density, speed of sound and gravity
with height enters through the drag and gravity (the dd column); the lift derivatives'
variation with Mach multiplies alpha0 and is left out.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import numpy as np

from dynamics import state as sv
from dynamics.aero.controls import fin_set_control_derivatives, tvc_derivatives
from dynamics.aero.derivatives import aero_derivatives
from dynamics.flight import FlightModel
from dynamics.linear.inputs import ControlInputs
from dynamics.linear.statespace import LinearModel
from dynamics.linear.trim import ReferenceCondition, flight_condition
from dynamics.quaternion import dcm


def _skew(v) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _vtimes(vel: np.ndarray, c: int) -> np.ndarray:
    """d(V vel_c)/d(u, v, w)."""
    speed = float(np.linalg.norm(vel))
    out = vel * vel[c] / speed
    out[c] += speed
    return out


def analytic_model(
    model: FlightModel, ref: ReferenceCondition, controls: ControlInputs
) -> LinearModel:
    """A (12 x 12) and B (12 x m) about ``ref`` from the aerodynamic derivatives."""
    cond = flight_condition(model, ref)
    airframe = model.airframe
    d = airframe.diameter
    sref = airframe.reference_area
    s = ref.s
    rm = np.array(dcm(*s[sv.QUATERNION])).reshape(3, 3)
    vel = np.array(s[sv.VELOCITY])
    omega = np.array(s[sv.RATES])
    if model.mean_wind is not None:
        vel_air = vel - rm.T @ np.array(model.mean_wind(-s[sv.D]))
    else:
        vel_air = vel
    speed = float(np.linalg.norm(vel_air))
    rho, m = cond.rho, cond.mass
    k = 0.5 * rho * sref
    qs = cond.qbar * sref
    h_msl = model.site.altitude - s[sv.D]
    powered = cond.thrust > 0.0
    drag = model.drag

    def axial(v_air: float, h: float) -> float:
        _, _, rho_h, a_h, mu_h = model.atmosphere.at(h)
        return (
            -0.5
            * rho_h
            * v_air
            * v_air
            * sref
            * drag.cd0(v_air / a_h, rho_h * v_air / mu_h, powered)
        )

    der = aero_derivatives(airframe, cond.mach, cond.x_cg)
    dv = 1e-3 * speed
    dfx_dv = (axial(speed + dv, h_msl) - axial(speed - dv, h_msl)) / (2.0 * dv)
    dfx_dh = (axial(speed, h_msl + 1.0) - axial(speed, h_msl - 1.0)) / 2.0

    # force and moment partials with respect to (u, v, w) and (p, q, r)
    f_vel = np.zeros((3, 3))
    f_rate = np.zeros((3, 3))
    m_vel = np.zeros((3, 3))
    m_rate = np.zeros((3, 3))
    f_vel[0] = dfx_dv * vel_air / speed
    f_vel[1] = k * der.CY_beta * _vtimes(vel_air, 1)
    f_vel[2] = k * der.CZ_alpha * _vtimes(vel_air, 2)
    half_d = 0.5 * d
    # rate terms K d/2 C V rate: d/d(rate) = K d/2 C V, d/d(vel) = K d/2 C rate vel / V
    for row, coef, c in ((1, der.CY_r, 2), (2, der.CZ_q, 1)):
        f_rate[row, c] = k * half_d * coef * speed
        f_vel[row] += k * half_d * coef * omega[c] * vel_air / speed
    kd = k * d
    m_vel[0] = kd * der.Cl_beta * _vtimes(vel_air, 1)
    m_vel[1] = kd * der.Cm_alpha * _vtimes(vel_air, 2)
    m_vel[2] = kd * der.Cn_beta * _vtimes(vel_air, 1)
    for row, coef, c in ((0, der.Cl_p, 0), (1, der.Cm_q, 1), (2, der.Cn_r, 2)):
        m_rate[row, c] = kd * half_d * coef * speed
        m_vel[row] += kd * half_d * coef * omega[c] * vel_air / speed

    _, _, inertia = model.mass.at(ref.t)
    inertia = np.array(inertia)
    inv_i = np.linalg.inv(inertia)
    g = cond.gravity
    g_body = rm.T @ np.array([0.0, 0.0, g])
    if model.options.uniform_gravity is None:
        dg_dh = (model.gravity.at(h_msl + 1.0) - model.gravity.at(h_msl - 1.0)) / 2.0
    else:
        dg_dh = 0.0

    a = np.zeros((12, 12))
    # translational: dV' = dF/m - w0 x dV + V0 x dw + g_b0 x dphi
    a[0:3, 0:3] = f_vel / m - _skew(omega)
    a[0:3, 3:6] = f_rate / m + _skew(vel)
    a[0:3, 6:9] = _skew(g_body)
    # d/dd: the height falls as d grows (h = h0 - d)
    a[0, 11] = -dfx_dh / m
    a[0:3, 11] += rm.T @ np.array([0.0, 0.0, -dg_dh])
    # the lift and moments at the reference (alpha0, beta0, w0 != 0) scale with density
    _, _, rho_hi, _, _ = model.atmosphere.at(h_msl + 1.0)
    _, _, rho_lo, _, _ = model.atmosphere.at(h_msl - 1.0)
    dlnrho_dh = (rho_hi - rho_lo) / (2.0 * rho)
    # the forms are homogeneous of degree 2 in (velocity, rate): Euler's theorem gives
    # F0 = (dF/dV . V0 + dF/dw . w0) / 2
    lift0 = 0.5 * np.concatenate(
        [f_vel[1:] @ vel_air + f_rate[1:] @ omega, m_vel @ vel_air + m_rate @ omega]
    )
    a[1:3, 11] -= dlnrho_dh * lift0[0:2] / m
    a[3:6, 11] -= dlnrho_dh * (inv_i @ lift0[2:5])
    # rotational: I dw' = dM - dw x (I w0) - w0 x (I dw)
    a[3:6, 0:3] = inv_i @ m_vel
    a[3:6, 3:6] = inv_i @ (m_rate + _skew(inertia @ omega) - _skew(omega) @ inertia)
    # attitude: dphi' = dw - w0 x dphi
    a[6:9, 3:6] = np.eye(3)
    a[6:9, 6:9] = -_skew(omega)
    # position: dr' = R0 dV - R0 (V0 x dphi)
    a[9:12, 0:3] = rm
    a[9:12, 6:9] = -rm @ _skew(vel)

    b = np.zeros((12, len(controls.names)))
    col = 0
    if controls.fin_index is not None:
        c = fin_set_control_derivatives(airframe, controls.fin_index, cond.mach, cond.x_cg)
        for force_moment in (
            (c.CY_delta_e, c.CZ_delta_e, c.Cl_delta_e, c.Cm_delta_e, c.Cn_delta_e),
            (c.CY_delta_a, c.CZ_delta_a, c.Cl_delta_a, 0.0, 0.0),
            (c.CY_delta_r, c.CZ_delta_r, c.Cl_delta_r, c.Cm_delta_r, c.Cn_delta_r),
        ):
            cy, cz, cl, cm, cn = force_moment
            b[1, col] = qs * cy / m
            b[2, col] = qs * cz / m
            b[3:6, col] = inv_i @ (qs * d * np.array([cl, cm, cn]))
            col += 1
    if controls.tvc:
        if cond.thrust > 0.0:
            arm = model.x_nozzle - cond.x_cg
            t = tvc_derivatives(cond.thrust, cond.qbar, sref, d, arm)
            b[2, col] = qs * t.CZ_delta_Ty / m
            b[3:6, col] = inv_i @ np.array([0.0, qs * d * t.Cm_delta_Ty, 0.0])
            b[1, col + 1] = qs * t.CY_delta_Tz / m
            b[3:6, col + 1] = inv_i @ np.array([0.0, 0.0, qs * d * t.Cn_delta_Tz])
        col += 2
    return LinearModel(a, b, controls.names, cond, "analytic", controls.fin_set)

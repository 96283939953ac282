"""One minimal-realisation rule along the flight: the same pairs cancel at every time, and
DC gains through an unstable or near-zero pole are null with the reason."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dynamics.linear.inputs import control_inputs
from dynamics.linear.jacobian import numerical_model
from dynamics.linear.schedule import schedule_point, table_row
from dynamics.linear.transfer import TransferFunction, cancel_pairs, transfer_function
from dynamics.linear.trim import reference_at_time
from tests.linear_cases import plant

TIMES = (1.0, 3.0, 8.0, 12.0, 16.0)  # boost, max q, coast (the flips: 1, 12, 16)


@pytest.fixture(scope="module")
def models():
    rocket, model, rows = plant()
    ctl = control_inputs(rocket.airframe)
    return [numerical_model(model, reference_at_time(rows, t), ctl) for t in TIMES]


def test_psi_dr_is_the_same_kind_of_function_at_every_time(models):
    # psi/dr: the heading-drift pole (1e-6 .. 1e-4 1/s) and the zero at the origin form a
    # drift-band pair (both within 1e-3 rad/s) that cancels at every time; left are the
    # weathercock pair, the spiral pole (g sin(gamma)/V > 0 in a climb) and one zero
    for lin in models:
        tf = transfer_function(lin, "psi", "dr")
        assert len(tf.poles) == 3 and len(tf.zeros) == 1, lin.condition.t
        assert np.all(np.abs(tf.poles) > 1e-3)
        dc, reason = tf.dc_gain_or_reason()
        assert dc is None and reason.startswith("unstable pole"), lin.condition.t
        spiral = max(tf.poles, key=lambda p: p.real)
        c = lin.condition
        # the spiral's closed form, g sin(gamma) / V (errata 24), within 10 %
        gamma = c.pitch - c.alpha
        assert spiral.real == pytest.approx(c.gravity * math.sin(gamma) / c.airspeed, rel=0.1)


def test_phi_da_spiral_pair_cancels_at_every_time(models):
    # phi/da: the spiral pole and its near zero (0.0777 vs 0.07766 at 1 s) are the spiral
    # seen from the ailerons, nearly unobservable; cancelled, phi/da is the roll pole and
    # the roll-angle integrator at every time, and has no DC gain (an integrator)
    for lin in models:
        tf = transfer_function(lin, "phi", "da")
        assert len(tf.poles) == 2 and len(tf.zeros) == 0, lin.condition.t
        assert min(abs(p) for p in tf.poles) <= 1e-3
        dc, reason = tf.dc_gain_or_reason()
        assert dc is None and "of the origin" in reason


def test_the_rule_by_hand():
    # relative: 1 and 1.0009 cancel (9e-4 <= 1e-3), 1 and 1.002 do not; drift band: 5e-4
    # and 0 cancel (both within 1e-3 rad/s), 5e-3 and 0 do not; closest pairs first
    p, z = cancel_pairs(np.array([-1.0, -2.0]), np.array([-1.0009, -2.004]))
    assert list(p) == [-2.0] and list(z) == [-2.004]
    p, z = cancel_pairs(np.array([-5e-4, -5e-3]), np.array([0.0, 0.0]))
    assert list(p) == [-5e-3] and list(z) == [0.0]
    # discrete roots are compared as ln z / dt: z = e^(-1 dt) and e^(-1.0009 dt) cancel
    dt = 0.02
    p, z = cancel_pairs(np.array([math.exp(-dt)]), np.array([math.exp(-1.0009 * dt)]), dt)
    assert len(p) == 0 and len(z) == 0


def test_stable_channel_keeps_its_dc_gain():
    # G = 3 / (s + 2): a steady state exists, G(0) = 1.5
    tf = TransferFunction(
        "y", "u", np.array([]), np.array([-2 + 0j]), 3.0, np.array([3.0]), np.array([1.0, 2.0])
    )
    assert tf.dc_gain_or_reason() == (1.5, None)


def test_schedule_leaves_out_dc_gains_without_a_steady_state():
    # the r_dr_dc_gain over the first 3.3 s read 0, 1.03, 1.83, -1.25, -10.2, 246,
    # -1343 (through the spiral pole): NaN now at every breakpoint; p/da = L_da/(s - L_p)
    # has a steady state, L_da / -L_p, at every one
    rocket, model, rows = plant()
    ctl = control_inputs(rocket.airframe)
    for t in (0.5, 1.5, 2.5, 3.3):
        point = schedule_point(model, rows, t, ctl)
        row = table_row(point)
        assert math.isnan(row["r_dr_dc_gain"]) and math.isnan(row["theta_de_dc_gain"])
        lin = point.model
        l_p, l_da = lin.A[3, 3], lin.B[3, lin.input_index("da")]
        assert row["p_da_dc_gain"] == pytest.approx(-l_da / l_p, rel=1e-6)

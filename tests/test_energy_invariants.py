"""Energy in unpowered flight, by default steps: the physical invariant and the audit.

Derivation (docs/equations.md, "Step control and the energy audit"): after burnout the
specific mechanical energy E = v^2/2 + omega^T I omega / (2m) + Phi(h) changes only by
the work of the aerodynamic forces and moments, dE/dt = (F.v + M.omega) / m. In still
air v is the airspeed, and F.v = q S (C_X u + C_Y v + C_Z w) <= 0 up to the small
pitch-damping force terms: the axial force opposes u, the normal force C_Z = -C_N_alpha
alpha opposes w (w = V sin alpha has alpha's sign), the side force likewise. M.omega is
the damping moments' work (<= 0) plus the restoring and cant moments', which only move
energy between the flow's "aerodynamic spring" and the body's rotation: what the body
can gain is its rotational energy omega^T I omega / 2. So in still air, after burnout,

    E(t) - E(t_burnout) <= max over [t_burnout, t] of omega^T I omega / (2m)  (+ the
                           integration's own error, the audit's tolerance).

A step too long for a coning rocket (the issue's fault) added 47 kJ/kg to a 60 kJ/kg
flight; the bound above is ~1 J/kg there.
"""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from dynamics import state as sv
from dynamics.offline import fixed_step_check, fly
from hil.config.flight_setup import build_simulation
from tests.envelope import base, flight, variant


def _energies(rocket, **kw):
    """(E, rotational energy per kg) at the start of every free-flight step after burnout,
    computed here from the state alone (not from the audit)."""
    sim = build_simulation(rocket, seed=1)
    model = sim.model
    h_site = model.site.altitude
    burnout = model.motor.burnout_time
    out = []

    def on(row):
        if row.phase != "free" or row.t < burnout:
            return
        m, _, ixx, iyy, izz, ixy, ixz, iyz = model.mass.state(row.t)
        s = row.s
        u, v, w, p, q, r = s[sv.U], s[sv.V], s[sv.W], s[sv.P], s[sv.Q], s[sv.R]
        rot = 0.5 * (
            ixx * p * p + iyy * q * q + izz * r * r + 2 * (ixy * p * q + ixz * p * r + iyz * q * r)
        )
        e = 0.5 * (u * u + v * v + w * w) + rot / m + model.potential_at(h_site - s[sv.D])
        out.append((e, rot / m))

    fly(sim, until="apogee", record=False, on_step=on, **kw)
    return out, sim.audit


@pytest.mark.parametrize(
    ("name", "cant"),
    [("highpower", 0.0), ("highpower", 0.3), ("highpower", 2.0), ("model", 1.0), ("light", 5.0)],
)
def test_energy_never_rises_in_still_air_after_burnout(name, cant):
    rows, audit = _energies(variant(base(name, 0.0), cant_deg=cant))
    assert len(rows) > 10
    e0 = rows[0][0]
    most_rot = 0.0
    for e, rot in rows:
        most_rot = max(most_rot, rot)
        assert e - e0 <= most_rot + audit.tolerance, (e - e0, most_rot, audit.tolerance)
    # and it falls: drag takes energy from the first step on (a few % over a coast)
    assert rows[-1][0] < e0


def test_the_audit_residual_stays_far_inside_its_tolerance():
    # the step control holds each step to 1e-6 of the state; the audit's tolerance is 1e-4
    # of the flight's energy at burnout. Rises (measured 3e-5 to 5e-3 J/kg here) stay 100
    # times inside it; the loss (the descent's 2 s steps add up -0.15 J/kg over 260 s on
    # the high-power rocket, 1e-5 of the 15 kJ/kg its chutes take) 10 times
    for name, cant, wind in (("highpower", 0.3, 4.0), ("canard", 0.0, 4.0), ("light", 3.0, 2.0)):
        a = flight(variant(base(name, wind), cant_deg=cant), until="ground")["energy_audit"]
        assert a["within_tolerance"]
        assert a["max_rise_j_per_kg"] < a["tolerance"] / 100.0, a
        assert a["max_loss_j_per_kg"] < a["tolerance"] / 10.0, a
        assert a["from_t_s"] is not None


def _vacuum_tumble(rtol: float):
    from dynamics.flight import PhysicsOptions
    from dynamics.simulation import Simulation
    from hil.config.flight_setup import build_model

    rocket = base("highpower")
    model = build_model(rocket, PhysicsOptions(aerodynamics=False, uniform_gravity=9.81))
    sim = Simulation(model, rocket.recovery)
    fly(sim, record=False, max_time=model.motor.burnout_time + 0.01, rtol=rtol)  # burnt
    sim.s[sv.P], sim.s[sv.Q], sim.s[sv.R] = 10.0, 0.5, -0.2  # changed in place, on purpose
    fly(sim, until="apogee", record=False, rtol=rtol)
    return sim.audit


def test_with_aerodynamics_off_the_audit_is_the_conservation_of_energy():
    # vacuum, uniform gravity: no work at all after burnout, E is conserved; the rocket is
    # set tumbling and spinning just after burnout (the state changed in place between
    # steps: the audit's reference must move with it, or the spin's 0.2 J/kg reads as a
    # rise). What is left is the integrator's error on E, which the step control holds
    # in proportion to rtol: 100 times tighter, 100 times smaller (the body-axis velocity
    # turns at |omega| under a 600 m/s flight: E's error is ~|v|^2 rtol a step, of either
    # sign, measured 1.3e-5 of E at rtol 1e-7). At rtol 1e-7 inside the audit's own 1e-4 of
    # E; at 1e-9 at least 30 times smaller again (100 expected).
    loose, tight = _vacuum_tumble(1e-7), _vacuum_tumble(1e-9)
    e_scale = loose.tolerance / 1e-4  # the energy at burnout from the pad
    assert loose.active and loose.t_start is not None
    worst = max(loose.max_rise, loose.max_loss)
    assert worst < loose.tolerance, (loose.max_rise, loose.max_loss, e_scale)
    assert max(tight.max_rise, tight.max_loss) < worst / 30.0


def test_a_step_too_long_for_a_coning_rocket_fails_the_audit_with_a_warning():
    # the fault, reproduced on purpose: RK4 at a fixed 50 ms on the high-power
    # rocket with its tail canted 0.3 deg flies to ~9 km instead of 5.6 km; the audit
    # sees the energy it adds, the warning says so
    rocket = variant(base("highpower"), cant_deg=0.3)
    bad = flight(rocket, dt=0.05, free_dt=None, descent_dt=None)
    assert bad["apogee_m"] > 7000.0  # the wrong flight
    audit = bad["energy_audit"]
    assert not audit["within_tolerance"]
    assert audit["max_rise_j_per_kg"] > 1000.0 * audit["tolerance"]
    assert any(w.startswith("the integration added energy") for w in bad["warnings"])


def test_fly_prints_the_audit_warning_and_reports_it_in_json(tmp_path):
    from tests.hil_helpers import rocket_copy

    path = rocket_copy(
        tmp_path, "highpower-transonic.toml", replace=(("cant_deg = 0.0", "cant_deg = 0.3"),)
    )
    cmd = [sys.executable, "-m", "hil", "fly", str(path), "--until", "apogee", "--wind", "0"]
    cmd += ["--turbulence", "none", "--json"]
    good = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert good.returncode == 0, good.stderr
    import json

    audit = json.loads(good.stdout)["energy_audit"]
    assert audit["within_tolerance"] and set(audit) >= {"max_rise_j_per_kg", "t_s", "tolerance"}
    assert "added energy" not in good.stderr  # (its transonic validity warning stays)
    bad = subprocess.run(
        cmd + ["--fixed-step", "--dt", "0.05"], capture_output=True, text=True, timeout=120
    )
    assert bad.returncode == 0, bad.stderr
    assert "rocket-hil fly: WARNING: the integration added energy" in bad.stderr
    assert not json.loads(bad.stdout)["energy_audit"]["within_tolerance"]


def test_the_hil_step_check_names_the_fastest_motion_it_cannot_follow():
    # the light rocket canted 5 deg spins up to ~330 rad/s: at 1 kHz that is 0.33 rad a
    # step, past RK4's 0.3 for a turning motion; the warning names the body rate and the
    # rate it reaches, which must be the largest |omega| of the same offline flight
    rocket = variant(base("light", 5.0), cant_deg=5.0)
    warning = fixed_step_check(build_simulation(rocket), 0.001)
    assert warning is not None and "body rate" in warning
    sim = build_simulation(rocket)
    spins = []
    fly(
        sim,
        until="apogee",
        record=False,
        rtol=1e-4,
        on_step=lambda r: spins.append(math.hypot(*r.s[sv.P :])) if r.phase == "free" else None,
    )
    named = float(warning.split("reaches ")[1].split(" rad/s")[0])
    assert abs(named - max(spins)) < 1.0  # printed to the rad/s
    # at 2 kHz the same rocket is followed (0.17 rad a step); the shipped rockets at 1 kHz
    assert fixed_step_check(build_simulation(rocket), 0.0005) is None
    for name in ("highpower", "canard", "model"):
        assert fixed_step_check(build_simulation(base(name, 4.0)), 0.001) is None, name

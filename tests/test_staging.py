"""Two stages and motor clusters: the stack's mass and aerodynamics, separation, the
air-started sustainer, the booster's own flight, the rocket file's [[stages]].

Every expected number is derived here by hand (parallel-axis sums, Barrowman's fin
equations, the ideal rocket equation, momentum and energy conservation), from the shipped
configs/two-stage.toml and its motor files.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dynamics import state as sv
from dynamics.flight import FREE, PhysicsOptions
from dynamics.offline import fly
from dynamics.propulsion import Propulsion
from dynamics.quaternion import body_to_ned, dcm
from dynamics.rocket import BodySection, FinSet, MotorCluster, MotorSpec, Stage, StructureMass
from dynamics.simulation import Simulation
from dynamics.staging import StackSpec, Staging, stack_model
from dynamics.summary import FlightStats
from hil.config import load_rocket
from hil.config.flight_setup import build_simulation, stack_spec
from hil.errors import ConfigError, UserError

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
TWO_STAGE = CONFIGS / "two-stage.toml"


def eng_points(name: str) -> list[tuple[float, float]]:
    """The (t, F) points of a RASP file, with the implicit (0, 0) start."""
    lines = [ln for ln in (CONFIGS / "motors" / name).read_text().splitlines() if ln.strip()]
    rows = [ln for ln in lines if not ln.startswith(";")][1:]  # after the header line
    pts = [tuple(map(float, ln.split())) for ln in rows]
    return [(0.0, 0.0), *pts]


def impulse(points) -> float:
    """Trapezoidal total impulse of a linear thrust curve, N s."""
    return sum(
        0.5 * (f0 + f1) * (t1 - t0) for (t0, f0), (t1, f1) in zip(points, points[1:], strict=False)
    )


@pytest.fixture(scope="module")
def rocket():
    return load_rocket(TWO_STAGE)


# ---- the stack's mass -------------------------------------------------------------------


def test_stack_mass_cg_and_inertia_by_hand(rocket):
    # configs/two-stage.toml: sustainer 0.84 m long (nose 0.22 + tube 0.62), booster 0.36
    # m below it. Sustainer structure 0.50 kg at 0.46; its F40 (total 0.090 kg, 124 mm x
    # 29 mm) at the stage's aft end: centre 0.84 - 0.062 = 0.778. Booster structure
    # 0.28 kg at 0.84 + 0.17 = 1.01; three E30 (0.046 kg each, 95 mm x 24 mm) centred
    # 1.20 - 0.0475 = 1.1525, on a 14.5 mm circle at 0, 120, 240 deg.
    parts = [(0.50, 0.46), (0.090, 0.778), (0.28, 1.01), (3 * 0.046, 1.1525)]
    m = sum(p[0] for p in parts)
    x_cg = sum(p[0] * p[1] for p in parts) / m

    # the inertia about the CG: each structure's own, each motor's own (propellant a full
    # cylinder m_p (3 R^2 + L^2)/12 transverse, m_p R^2/2 axial; casing a thin tube
    # m (R^2/2 + L^2/12), m R^2), plus m d^2 (axial offset; for the cluster also rho^2 in
    # roll, and rho^2 sin^2 phi summed = 1.5 rho^2 over the three in pitch)
    def motor(mp, md, r, length):
        return (
            0.5 * mp * r * r + md * r * r,
            mp * (3 * r * r + length * length) / 12 + md * (0.5 * r * r + length * length / 12),
        )

    fx, fy = motor(0.040, 0.050, 0.0145, 0.124)
    ex, ey = motor(0.020, 0.026, 0.012, 0.095)
    rho = 0.0145
    ixx = 2.0e-4 + fx + 1.2e-4 + 3 * ex + 3 * 0.046 * rho**2
    iyy = (
        2.6e-2
        + 0.50 * (0.46 - x_cg) ** 2
        + fy
        + 0.090 * (0.778 - x_cg) ** 2
        + 4.0e-3
        + 0.28 * (1.01 - x_cg) ** 2
        + 3 * ey
        + 3 * 0.046 * (1.1525 - x_cg) ** 2
        + 0.046 * 1.5 * rho**2
    )
    model = stack_model(stack_spec(rocket), 2, 0.0)
    got = model.mass.state(0.0)
    assert got[0] == pytest.approx(m, rel=1e-12)
    assert got[1] == pytest.approx(x_cg, rel=1e-12)
    assert got[2] == pytest.approx(ixx, rel=1e-9)
    assert got[3] == pytest.approx(iyy, rel=1e-9)
    assert got[4] == pytest.approx(iyy, rel=1e-9)  # a 3-motor cluster is axisymmetric
    assert max(abs(x) for x in got[5:]) < 1e-15  # no products of inertia
    # after the booster's burnout its three grains are gone (3 x 20 g)
    assert model.mass.state(1.3)[0] == pytest.approx(m - 0.060, rel=1e-12)


# ---- the stack's aerodynamics -----------------------------------------------------------


def fin_cn_alpha_cp(f: FinSet, s_ref: float) -> tuple[float, float]:
    """Barrowman at M = 0 (beta = 1): (C_N_alpha)_1 = 2 pi AR (A_f/S) / (2 + sqrt(4 +
    (AR / cos Gamma_c)^2)) (errata 7a), times N/2 and K_T(B) = 1 + r/(s + r); CP at
    X_le + m (c_r + 2 c_t) / (3 (c_r + c_t)) + (c_r + c_t - c_r c_t / (c_r + c_t)) / 6."""
    cr, ct, s, m = f.root_chord, f.tip_chord, f.span, f.sweep_length
    area = 0.5 * s * (cr + ct)
    ar = 2 * s * s / area
    cos_gc = s / math.hypot(s, m + 0.5 * ct - 0.5 * cr)
    cn1 = 2 * math.pi * ar * (area / s_ref) / (2 + math.sqrt(4 + (ar / cos_gc) ** 2))
    ktb = 1 + f.body_radius / (s + f.body_radius)
    x = f.position + m * (cr + 2 * ct) / (3 * (cr + ct)) + (cr + ct - cr * ct / (cr + ct)) / 6
    return f.count / 2 * ktb * cn1, x


def cone_stack() -> StackSpec:
    """A cone-nosed 50 mm two-stage stack, built here (no file): the cone's C_N_alpha = 2
    at 2/3 of its length (Barrowman; a tube adds none)."""
    d, r = 0.05, 0.025

    def fins(name, x):
        return FinSet(name, 4, 0.10, 0.05, 0.06, 0.05, 0.003, x, r)

    spec = MotorSpec(
        "m", ((0.0, 0.0), (0.1, 40.0), (1.0, 30.0), (1.1, 0.0)), 0.03, 0.03, 0, 0.1, 0.024, 0
    )

    def motor(aft):
        return MotorCluster(replace(spec, position=aft - 0.05, nozzle_position=aft))

    sustainer = Stage(
        "sustainer",
        (
            BodySection("nose", "cone", 0.0, 0.2, 0.0, d),
            BodySection("tube", "cone", 0.2, 0.6, d, d),
        ),
        (fins("s", 0.7),),
        StructureMass(0.4, 0.4, ((1e-4, 0, 0), (0, 2e-2, 0), (0, 0, 2e-2))),
        (motor(0.8),),
    )
    booster = Stage(
        "booster",
        (BodySection("tube", "cone", 0.8, 0.4, d, d),),
        (fins("b", 1.1),),
        StructureMass(0.3, 1.0, ((1e-4, 0, 0), (0, 5e-3, 0), (0, 0, 5e-3))),
        (motor(1.2),),
    )
    from dynamics.launch import LaunchSite
    from dynamics.rocket import AeroOptions

    return StackSpec("cone", (sustainer, booster), AeroOptions(), LaunchSite())


def test_stack_cp_is_the_normal_force_weighted_sum_of_its_components():
    spec = cone_stack()
    s_ref = math.pi * 0.05**2 / 4
    nose = (2.0, 2.0 / 3.0 * 0.2)
    fs = fin_cn_alpha_cp(spec.stages[0].fins[0], s_ref)
    fb = fin_cn_alpha_cp(spec.stages[1].fins[0], s_ref)
    total = nose[0] + fs[0] + fb[0]
    x_cp = (nose[0] * nose[1] + fs[0] * fs[1] + fb[0] * fb[1]) / total
    aero = stack_model(spec, 2, 0.0).aero
    assert aero.cn_alpha_total(0.0) == pytest.approx(total, rel=1e-6)
    assert aero.x_cp(0.0) == pytest.approx(x_cp, rel=1e-6)
    # the sustainer alone after separation: the nose and its own fins only
    alone = stack_model(spec, 1, 0.0).aero
    assert alone.x_cp(0.0) == pytest.approx(
        (nose[0] * nose[1] + fs[0] * fs[1]) / (nose[0] + fs[0]), rel=1e-6
    )


# ---- a cluster's thrust ---------------------------------------------------------------


def test_a_failed_motor_gives_the_misalignment_moment_r_cross_f():
    rho, cant = 0.02, math.radians(5.0)
    spec = MotorSpec("m", ((0.0, 0.0), (0.5, 100.0), (1.0, 0.0)), 0.05, 0.05, 1.0, 0.1, 0.03, 1.05)
    cluster = MotorCluster(spec, 3, rho, 30.0, 5.0, failed=(0,))
    x_cg = 0.6
    fx, fy, fz, mx, my, mz = Propulsion((cluster,)).loads(0.5, x_cg)
    # by hand: the two lit motors at azimuths 150 and 270 deg (30 + 120 k), each 100 N at
    # t = 0.5 s (a curve point) along (cos c, -sin c cos phi, -sin c sin phi), at its
    # nozzle r = (x_cg - 1.05, rho cos phi, rho sin phi) about the CG
    force, moment = np.zeros(3), np.zeros(3)
    for phi in np.radians([150.0, 270.0]):
        f = 100.0 * np.array(
            [math.cos(cant), -math.sin(cant) * math.cos(phi), -math.sin(cant) * math.sin(phi)]
        )
        r = np.array([x_cg - 1.05, rho * math.cos(phi), rho * math.sin(phi)])
        force += f
        moment += np.cross(r, f)
    assert (fx, fy, fz) == pytest.approx(tuple(force), abs=1e-12)
    assert (mx, my, mz) == pytest.approx(tuple(moment), abs=1e-12)
    # uncanted, each lit motor's T along x at (rho cos phi, rho sin phi) gives r x F =
    # (0, T z, -T y): in sum (0, T rho (sin 150 + sin 270), -T rho (cos 150 + cos 270))
    flat = Propulsion((replace(cluster, cant_deg=0.0),)).loads(0.5, x_cg)
    assert flat[3:] == pytest.approx(
        (0.0, 100 * rho * -0.5, 100 * rho * math.sqrt(3) / 2), abs=1e-12
    )
    # all three lit: no moment at all
    assert Propulsion((replace(cluster, failed=()),)).loads(0.5, x_cg)[3:] == pytest.approx(
        (0.0, 0.0, 0.0), abs=1e-12
    )


# ---- separation ------------------------------------------------------------------------


def vacuum(rocket, g: float = 0.0) -> StackSpec:
    return stack_spec(rocket, PhysicsOptions(aerodynamics=False, uniform_gravity=g))


def separated(spec: StackSpec, s: list[float], impulse_ns: float):
    """A stack in free flight at the separation time in state ``s``, separated there."""
    stages = (spec.stages[0], replace(spec.stages[1], separation_impulse=impulse_ns))
    spec = replace(spec, stages=stages)
    staging = Staging(spec)
    sim = Simulation(staging.model)
    staging.attach(sim)
    sim.t, sim.s, sim.phase = staging.t_separation, list(s), FREE
    before = staging.model
    staging.check(sim)
    return before, sim, staging.dropped[0].sim


# masses at separation (the booster burnt out): sustainer 0.50 + 0.090 = 0.59 kg, booster
# 0.28 + 3 x 0.026 = 0.358 kg
M_SUSTAINER, M_BOOSTER = 0.59, 0.358


def test_separation_impulse_is_j_over_m_of_each_body_along_the_axis(rocket):
    s = [10.0, 5.0, -100.0, 80.0, 0.0, 0.0, *(1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0]
    j = 0.5
    _, up, down = separated(vacuum(rocket), s, j)
    assert up.s[sv.U] - 80.0 == pytest.approx(j / M_SUSTAINER, rel=1e-12)
    assert down.s[sv.U] - 80.0 == pytest.approx(-j / M_BOOSTER, rel=1e-12)
    # momentum is conserved: m_s du_s + m_b du_b = 0
    total = M_SUSTAINER * (up.s[sv.U] - 80.0) + M_BOOSTER * (down.s[sv.U] - 80.0)
    assert abs(total) < 1e-12
    assert up.s[sv.V] == down.s[sv.V] == 0.0 and up.s[sv.W] == down.s[sv.W] == 0.0


def test_separation_splits_the_stack_energy_between_the_bodies(rocket):
    # A rotating stack splits: kinetic energy is additive over the parts of a rigid body
    # and so is potential energy in uniform gravity, so m E = m_s E_s + m_b E_b with E the
    # specific energy v^2/2 + w^T I w/(2m) + g h of each body (CG moved, v + w x d)
    q = (math.cos(0.3), 0.0, math.sin(0.3), 0.0)  # pitched 34 deg from level
    s = [10.0, 5.0, -300.0, 70.0, 2.0, -3.0, *q, 0.5, 1.5, -0.8]
    spec = vacuum(rocket, g=9.81)
    before, up, down = separated(spec, s, 0.0)
    t = up.t

    def energy(model, state):
        m, _, ixx, iyy, izz, ixy, ixz, iyz = model.mass.state(t)
        i = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        w = np.array(state[sv.P : sv.R + 1])
        v = np.array(state[sv.U : sv.W + 1])
        return m, 0.5 * m * v @ v + 0.5 * w @ i @ w - m * 9.81 * state[sv.D]

    m_c, e_c = energy(before, s)
    m_s, e_s = energy(up.model, up.s)
    m_b, e_b = energy(down.model, down.s)
    assert m_s == pytest.approx(M_SUSTAINER) and m_b == pytest.approx(M_BOOSTER)
    assert m_s + m_b == pytest.approx(m_c, rel=1e-14)
    assert e_s + e_b == pytest.approx(e_c, rel=1e-12)
    # and the momentum: m v = m_s v_s + m_b v_b in NED (sum m_i (v + w x d_i) = m v, the
    # parts' offsets d_i from the stack's CG weighing to zero)
    r = dcm(*s[sv.QUATERNION])
    v_c = body_to_ned(r, s[sv.U], s[sv.V], s[sv.W])
    for i in range(3):
        p = m_s * up.velocity_ned()[i] + m_b * down.velocity_ned()[i]
        assert p == pytest.approx(m_c * v_c[i], rel=1e-12, abs=1e-12)
    # the sustainer's CG sits ahead of (above) the stack's, the booster's behind it
    assert up.altitude() > -s[sv.D] > down.altitude()


def test_sustainer_burnout_speed_is_the_ideal_rocket_equation(rocket):
    # In vacuum without gravity the flight is dv/dt = T / m with m = m0 - m_p I(t) / I_tot
    # (propellant burns in proportion to the impulse), so dv = dI / (m0 - k I): the ideal
    # rocket equation dv = v_e ln(m0 / m1) with v_e = I_tot / m_p, for the booster's
    # cluster (the whole stack) and then the sustainer (after separation, no impulse).
    i_e, i_f = impulse(eng_points("rh-e30.eng")), impulse(eng_points("rh-f40.eng"))
    m0 = 0.50 + 0.090 + 0.28 + 3 * 0.046
    dv1 = i_e / 0.020 * math.log(m0 / (m0 - 3 * 0.020))
    dv2 = i_f / 0.040 * math.log(M_SUSTAINER / (M_SUSTAINER - 0.040))
    spec = vacuum(rocket)
    spec = replace(spec, stages=(spec.stages[0], replace(spec.stages[1], separation_impulse=0.0)))
    staging = Staging(spec)
    sim = Simulation(staging.model)
    staging.attach(sim)
    fly(sim, "apogee", max_time=4.6, record=False)  # burnout at 1.3 + 0.3 + 1.0 + 1.8
    speed = math.sqrt(sum(x * x for x in sim.s[sv.U : sv.W + 1]))
    assert sim.record.t_burnout == pytest.approx(4.4)
    assert speed == pytest.approx(dv1 + dv2, rel=1e-7)
    assert [e["event"] for e in staging.events] == ["separation", "ignition"]
    assert staging.events[1]["t_s"] == pytest.approx(2.6)


# ---- the two-stage flight ---------------------------------------------------------------


def flown(rocket, rtol: float = 1e-6):
    sim = build_simulation(rocket, staged=True)
    stats = FlightStats(sim)
    fly(sim, on_step=stats.update, rtol=rtol, record=False)
    return sim, stats.result()


def test_two_stage_flight_both_bodies_land_and_pass_their_energy_audits(rocket):
    sim, out = flown(rocket)
    assert out["warnings"] == []
    assert out["min_static_margin_cal"] > 1.0  # stable in every configuration
    sep, ign = out["stage_events"]
    assert (sep["event"], sep["stage"], sep["by"]) == ("separation", "booster", "simulator")
    assert (ign["event"], ign["stage"], ign["by"]) == ("ignition", "sustainer", "simulator")
    # booster burnout 1.3 s + separation_delay 0.3; ignition_delay 1.0 after it
    assert sep["t_s"] == pytest.approx(1.6, abs=1e-9) and ign["t_s"] == pytest.approx(2.6)
    assert 0.0 < sep["tilt_deg"] < 15.0 and sep["altitude_m"] > 50.0
    booster = out["booster"]
    assert booster["t_landing_s"] is not None and out["t_landing_s"] is not None
    assert booster["apogee_m"] < out["apogee_m"]
    assert booster["chutes_deployed_s"]  # its drogue
    for audit in (out["energy_audit"], booster["energy_audit"]):
        assert audit["within_tolerance"]
        assert audit["max_rise_j_per_kg"] < 1e-2 * audit["tolerance"]
    assert out["energy_audit"]["from_t_s"] == pytest.approx(1.3)  # the coast is audited
    assert booster["energy_audit"]["from_t_s"] == pytest.approx(1.6)


def test_two_stage_flight_converges_as_rtol_shrinks(rocket):
    # the same flight at rtol 1e-6 (fly's default) and 1e-9: apogee, landing time and
    # point of both bodies within 1e-5 (relative; 1 cm of the landing points)
    sim_a, a = flown(rocket)
    sim_b, b = flown(rocket, rtol=1e-9)
    for key in ("apogee_m", "t_apogee_s", "t_landing_s"):
        assert a[key] == pytest.approx(b[key], rel=1e-5), key
        assert a["booster"][key] == pytest.approx(b["booster"][key], rel=1e-5), key
    for key in ("landing_north_m", "landing_east_m"):
        assert a[key] == pytest.approx(b[key], abs=0.01), key
        assert a["booster"][key] == pytest.approx(b["booster"][key], abs=0.01), key


@pytest.mark.soak
def test_two_stage_flight_agrees_with_fixed_fine_rk4_steps(rocket):
    # against classical RK4 at a fixed 1 ms (converged to well under 1e-5 here)
    _, a = flown(rocket)
    sim = build_simulation(rocket, staged=True)
    fly(sim, "ground", 0.001, free_dt=None, descent_dt=None, record=False)
    assert a["apogee_m"] == pytest.approx(sim.record.apogee_m, rel=5e-4)
    booster = sim.staging.dropped[0].sim.record
    assert a["booster"]["apogee_m"] == pytest.approx(booster.apogee_m, rel=5e-4)
    assert a["booster"]["landing_north_m"] == pytest.approx(booster.landing_ne[0], abs=0.5)


# ---- the rocket file ---------------------------------------------------------------------


def test_one_stage_files_have_no_stages():
    for name in ("model-subsonic.toml", "highpower-transonic.toml", "canard-controlled.toml"):
        assert load_rocket(CONFIGS / name).stages == ()


def test_stage_stations_are_from_each_stage_fore_end(rocket):
    sustainer, booster = rocket.stages
    assert (sustainer.x_fore, sustainer.x_aft) == (0.0, pytest.approx(0.84))
    assert booster.x_fore == pytest.approx(0.84)
    assert booster.fins[0].position == pytest.approx(0.84 + 0.23)
    assert booster.structure.cg == pytest.approx(0.84 + 0.17)
    assert booster.motors[0].motor.nozzle_position == pytest.approx(1.20)
    assert rocket.airframe.length == pytest.approx(1.20)
    assert [f.name for f in rocket.airframe.fins] == ["sustainer fins", "booster fins"]


def edited(tmp_path, old: str, new: str) -> Path:
    text = TWO_STAGE.read_text()
    assert old in text
    path = tmp_path / "two.toml"
    path.write_text(text.replace(old, new).replace('"motors/', f'"{CONFIGS}/motors/'))
    return path


@pytest.mark.parametrize(
    ("old", "new", "key", "fragment"),
    [
        ("radial_position = 0.0145", "radial_position = 0.010", "radial_position", "overlap"),
        ("radial_position = 0.0145", "radial_position = 0.020", "radial_position", "outside"),
        ("count = 3\nradial", "count = 9\nradial", "count", "out of range"),
        ("separation_delay_s = 0.3", "separation_delay_s = -1", "separation_delay_s", "negative"),
        (
            'name = "booster"\n',
            'name = "booster"\nignition_delay_s = 1\n',
            "ignition_delay_s",
            "unknown",
        ),
        (
            '[[stages.body]]\nkind = "tube"\nlength = 0.36',
            '[[stages.body]]\nkind = "nose"\nlength = 0.36',
            "kind",
            "nose",
        ),
        ("cant_deg", "cant_deg", None, None),
    ],
)
def test_stage_errors_name_the_key(tmp_path, old, new, key, fragment):
    if key is None:  # a cant beyond its range
        path = edited(
            tmp_path, "radial_position = 0.0145", "radial_position = 0.0145\ncant_deg = 30"
        )
        key, fragment = "cant_deg", "out of range"
    else:
        path = edited(tmp_path, old, new)
    with pytest.raises(ConfigError) as info:
        load_rocket(path)
    assert info.value.key.endswith(key) and info.value.key.startswith("stages["), str(info.value)
    assert fragment in str(info.value)


def test_top_level_motor_with_stages_is_refused(tmp_path):
    path = edited(tmp_path, "[aero]", '[motor]\nthrust_curve = "motors/rh-f40.eng"\n\n[aero]')
    with pytest.raises(ConfigError) as info:
        load_rocket(path)
    assert info.value.key == "motor" and "per stage" in str(info.value)


def test_commands_that_do_not_fly_stages_say_so_in_one_line(rocket):
    from hil.config.flight_setup import build_model

    with pytest.raises(UserError) as info:
        build_model(rocket)
    assert "\n" not in str(info.value) and "[[stages]]" in str(info.value)

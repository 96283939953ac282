"""The 6DOF against independent truths: conservation laws, closed forms, convergence."""

import math

import pytest

from dynamics import state as sv
from dynamics.flight import FREE, PhysicsOptions
from dynamics.offline import fly
from dynamics.quaternion import dcm
from dynamics.wind import WindField, WindModel
from tests.flight_helpers import rocket_from_text, simulation
from tests.rocket_text import VALID, replace

# A motor that never lights within these tests: constant mass properties.
# a motor that never fires within these tests (25 s at most): ignition at the 60 s limit
LATE = replace(VALID, "nozzle_position = 1.7", "nozzle_position = 1.7\nignition_delay = 60.0")
# Full, non-axisymmetric inertia tensor with products of inertia (symmetric, physical).
TUMBLER = replace(
    LATE,
    "dry_inertia = [0.01, 1.5, 1.5]",
    "dry_inertia = [[0.4, 0.05, -0.02], [0.05, 1.5, 0.03], [-0.02, 0.03, 1.8]]",
)


def free_state(sim, vel_body=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0)):
    sim.phase = FREE
    sim.s[sv.VELOCITY] = list(vel_body)
    sim.s[sv.RATES] = list(rates)


def inertia_of(sim):
    _, _, ixx, iyy, izz, ixy, ixz, iyz = sim.model.mass.state(sim.t)
    return ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))


def test_torque_free_conserves_energy_and_angular_momentum(tmp_path):
    # No aerodynamics, no gravity moment (gravity acts at the CG): torque-free rigid body.
    # Rotational energy 1/2 w.I.w and the inertial angular momentum R (I w) are invariants.
    sim = simulation(rocket_from_text(tmp_path, TUMBLER), PhysicsOptions(aerodynamics=False))
    free_state(sim, rates=(3.0, 0.7, -0.4))
    inertia = inertia_of(sim)

    def invariants():
        w = sim.s[sv.RATES]
        iw = [sum(inertia[i][j] * w[j] for j in range(3)) for i in range(3)]
        energy = 0.5 * sum(a * b for a, b in zip(w, iw, strict=True))
        r = dcm(*sim.s[sv.QUATERNION])
        h = [sum(r[3 * i + j] * iw[j] for j in range(3)) for i in range(3)]
        return energy, h

    e0, h0 = invariants()
    for _ in range(4000):  # 4 s at 1 ms: several tumbling periods
        sim.step(0.001)
    e1, h1 = invariants()
    assert e1 == pytest.approx(e0, rel=1e-9)
    for a, b in zip(h1, h0, strict=True):
        assert a == pytest.approx(b, abs=1e-9 * max(abs(x) for x in h0))
    # the body rates did change (the motion is not a trivial spin about a principal axis)
    assert abs(sim.s[sv.P] - 3.0) > 1e-3
    q = sim.s[sv.QUATERNION]
    assert math.sqrt(sum(x * x for x in q)) == pytest.approx(1.0, abs=1e-12)


def test_constant_spin_attitude_matches_closed_form(tmp_path):
    # Spin p about the body x axis (a principal axis: no coupling). The attitude is the
    # initial one rolled by p t: the body y axis turns about body x by p t, exactly.
    sim = simulation(rocket_from_text(tmp_path, LATE), PhysicsOptions(aerodynamics=False))
    p = 2.0
    free_state(sim, rates=(p, 0.0, 0.0))
    r0 = dcm(*sim.s[sv.QUATERNION])
    y0 = (r0[1], r0[4], r0[7])  # body y in NED
    z0 = (r0[2], r0[5], r0[8])
    for _ in range(1000):
        sim.step(0.001)
    r1 = dcm(*sim.s[sv.QUATERNION])
    y1 = (r1[1], r1[4], r1[7])
    ang = p * 1.0
    expect = [math.cos(ang) * a + math.sin(ang) * b for a, b in zip(y0, z0, strict=True)]
    for a, b in zip(y1, expect, strict=True):
        assert a == pytest.approx(b, abs=1e-9)


def test_vacuum_ballistic_arc(tmp_path):
    # No air, uniform g: x = v0x t, altitude = v0z t - g t^2 / 2 (closed form).
    g = 9.80665
    sim = simulation(
        rocket_from_text(tmp_path, LATE), PhysicsOptions(aerodynamics=False, uniform_gravity=g)
    )
    r = dcm(*sim.s[sv.QUATERNION])
    v_ned = (30.0, 10.0, -80.0)
    vb = [r[0 + i] * v_ned[0] + r[3 + i] * v_ned[1] + r[6 + i] * v_ned[2] for i in range(3)]
    free_state(sim, vel_body=vb)
    n0, e0, d0 = sim.s[:3]
    for _ in range(1000):
        sim.step(0.01)
    t = sim.t
    assert sim.s[sv.N] - n0 == pytest.approx(30.0 * t, abs=1e-8)
    assert sim.s[sv.E] - e0 == pytest.approx(10.0 * t, abs=1e-8)
    assert -(sim.s[sv.D] - d0) == pytest.approx(80.0 * t - 0.5 * g * t * t, abs=1e-8)


def test_vertical_fall_reaches_terminal_speed(tmp_path):
    # Nose-down fall, constant CD0 = 20 from a table (a draggy body: v_t ~ 20 m/s, time
    # constant v_t / g ~ 2 s), zero alpha: only axial drag acts. Terminal speed
    # v_t = sqrt(2 m g / (rho CD S)) at the current altitude's density; density changes
    # by ~2 % over the fall, so the lag behind v_t(h) is ~tau dv_t/dt, under 0.2 %.
    text = replace(LATE, "[mass]", "[aero]\ncd_table = [[0.0, 20.0], [3.0, 20.0]]\n\n[mass]")
    text += "\n[launch]\naltitude = 0.0\nelevation_deg = 90.0\n"
    g = 9.80665
    sim = simulation(rocket_from_text(tmp_path, text), PhysicsOptions(uniform_gravity=g))
    from dynamics.quaternion import from_euler

    sim.s[sv.QUATERNION] = list(from_euler(0.0, -math.pi / 2, 0.0))  # nose straight down
    sim.s[sv.D] = -1000.0  # 1 km above the pad
    free_state(sim, vel_body=(1.0, 0.0, 0.0))
    for _ in range(2500):  # 25 s: over ten time constants, about 450 m of fall
        sim.step(0.01)
    m = sim.model.mass.state(sim.t)[0]
    rho = sim.model.atmosphere.at(-sim.s[sv.D])[2]
    s_ref = sim.model.sref
    v_t = math.sqrt(2 * m * g / (rho * 20.0 * s_ref))
    assert sim.s[sv.U] == pytest.approx(v_t, rel=3e-3)
    assert abs(sim.s[sv.V]) < 1e-9 and abs(sim.s[sv.W]) < 1e-9


def _coast_error(tmp_path, dt):
    rocket = rocket_from_text(tmp_path, LATE)
    sim = simulation(rocket)
    free_state(sim, vel_body=(150.0, 4.0, -6.0), rates=(1.0, 0.3, -0.2))
    sim.s[sv.D] = -500.0
    steps = round(1.0 / dt)
    for _ in range(steps):
        sim.step(dt)
    return sim.s


def test_rk4_is_fourth_order(tmp_path):
    # Errors against a fine reference fall by 2^4 = 16 when the step halves.
    ref = _coast_error(tmp_path, 0.0005)
    errs = []
    for dt in (0.04, 0.02, 0.01):
        s = _coast_error(tmp_path, dt)
        errs.append(math.sqrt(sum((a - b) ** 2 for a, b in zip(s[:6], ref[:6], strict=True))))
    r1, r2 = errs[0] / errs[1], errs[1] / errs[2]
    assert 12.0 < r1 < 20.0 and 12.0 < r2 < 20.0, errs


def test_no_rotation_on_the_rail(tmp_path):
    # A strong crosswind on the rail: the rail takes the normal load, the attitude holds.
    rocket = rocket_from_text(tmp_path, VALID + "\n[launch]\nrail_length = 6.0\n")
    sim = simulation(rocket, wind=WindField(WindModel(speed=12.0, direction_deg=90.0), 1))
    q0 = list(sim.s[sv.QUATERNION])
    while sim.phase == "rail":
        sim.step(0.001)
        if sim.phase == "rail":
            assert sim.s[sv.QUATERNION] == q0
            assert sim.s[sv.RATES] == [0.0, 0.0, 0.0]
    # and it left the rail having travelled the rail length along the rail direction
    assert sim.record.t_rail_exit is not None and sim.record.rail_exit_speed > 5.0


def test_weathercocks_into_the_wind(tmp_path):
    # Vertical rail, wind from the east (blowing west). A stable rocket turns its nose
    # into the relative wind (east), so thrust carries it east: upwind of the pad.
    text = VALID + "\n[launch]\nelevation_deg = 90.0\nrail_length = 2.0\n"
    sim = simulation(
        rocket_from_text(tmp_path, text),
        wind=WindField(WindModel(speed=8.0, direction_deg=90.0), 1),
    )
    fly(sim, until="apogee", dt=0.005)
    assert sim.model.aero.static_margin(0.3, sim.model.mass.state(0.0)[1]) > 1.0
    assert sim.s[sv.E] > 10.0  # east of the pad at apogee


def test_canted_fins_reach_the_predicted_roll_rate(tmp_path):
    # Roll balance about body x: I_x dp/dt = qbar S d (C_l_delta delta + C_l_p p d / (2 V)).
    # In steady roll dp/dt = 0 and p = -2 V C_l_delta delta / (d C_l_p). In coast V falls,
    # and with a roll time constant of a few tenths of a second p lags a little, so the
    # prediction keeps the I_x dp/dt term (dp/dt from the trajectory by central difference):
    # p = -(2 V / (d C_l_p)) (C_l_delta delta - I_x dp/dt / (qbar S d)).
    from dynamics.aero.derivatives import aero_derivatives

    cant = 1.0
    text = replace(VALID, "position = 1.5", f"position = 1.5\ncant_deg = {cant}")
    text += "\n[launch]\nelevation_deg = 90.0\n"
    rocket = rocket_from_text(tmp_path, text)
    sim = simulation(rocket)
    rows = fly(sim, until="apogee", dt=0.002)
    i = min(range(len(rows)), key=lambda k: abs(rows[k].t - (sim.record.t_burnout + 1.0)))
    row, before, after = rows[i], rows[i - 1], rows[i + 1]
    pdot = (after.s[sv.P] - before.s[sv.P]) / (after.t - before.t)
    d = aero_derivatives(rocket.airframe, row.mach, row.x_cg)
    ixx = sim.model.mass.state(row.t)[2]
    diam, s_ref, v = rocket.airframe.diameter, rocket.airframe.reference_area, row.airspeed
    forcing = d.Cl_0 - ixx * pdot / (row.qbar * s_ref * diam)
    p_pred = -2 * v * forcing / (diam * d.Cl_p)
    assert abs(row.s[sv.P]) > 10.0  # it does roll, at tens of rad/s
    assert row.s[sv.P] == pytest.approx(p_pred, rel=0.01)
    # and the steady-state figure alone is within the lag (a few per cent)
    p_steady = -2 * v * d.Cl_0 / (diam * d.Cl_p)
    assert row.s[sv.P] == pytest.approx(p_steady, rel=0.05)


def test_roll_damping_law_reduces_the_roll_of_a_canted_rocket(tmp_path):
    # The canard rocket with its tail canted 0.5 deg: open loop it spins up to the steady
    # rate of the cant; with da = -K p on the canards the loop gain K * L_da / L_p cuts the
    # steady rate by the factor 1 / (1 + K C_l_da (2V/d) / -C_l_p) — well under half here.
    from hil.config import load_rocket
    from hil.configs_path import shipped_config
    from hil.flight_setup import build_controller

    text = shipped_config("canard-controlled.toml").read_text()
    text = text.replace(
        'roll_offset_deg = 45.0\ncontrol = "flap"',
        'roll_offset_deg = 45.0\ncant_deg = 0.5\ncontrol = "flap"',
    )
    text = text.replace('turbulence = "light"', 'turbulence = "none"')
    (tmp_path / "motors").mkdir()
    for eng in shipped_config("motors/rh-k600.eng").parent.glob("*.eng"):
        (tmp_path / "motors" / eng.name).write_text(eng.read_text())
    p = tmp_path / "canted.toml"
    p.write_text(text)
    rocket = load_rocket(p)
    peaks = {}
    for law in ("none", "roll-damping"):
        sim = simulation(rocket)
        rows = fly(sim, until="apogee", dt=0.01, controller=build_controller(rocket, law))
        peaks[law] = max(abs(r.s[sv.P]) for r in rows)
    assert peaks["none"] > 5.0
    assert peaks["roll-damping"] < 0.5 * peaks["none"]


def test_tvc_pitch_gives_the_nose_down_moment_of_errata_20(tmp_path):
    # No air, no gravity moment: with the gimbal at +delta (pitch) the thrust has a
    # component -T sin(delta) along body z at the nozzle, a lever arm l = x_noz - x_cg aft
    # of the CG, so M_y = -T sin(delta) l (nose-down) and dq/dt = M_y / I_yy at the start
    # (w = 0, so the w x I w term vanishes).
    sim = simulation(rocket_from_text(tmp_path, VALID), PhysicsOptions(aerodynamics=False))
    free_state(sim)
    sim.t = 0.5  # mid-burn
    delta = 0.02
    mass, x_cg, ixx, iyy = sim.model.mass.state(0.5)[:4]
    thrust = sim.model.motor.thrust(0.5)
    lever = sim.model.x_nozzle - x_cg
    qdot = -thrust * math.sin(delta) * lever / iyy
    h = 1e-4
    sim.step(h, tvc=(delta, 0.0))
    assert thrust > 100.0 and lever > 0.1
    assert sim.s[sv.Q] == pytest.approx(qdot * h, rel=2e-3)
    assert abs(sim.s[sv.P]) < 1e-12 and abs(sim.s[sv.R]) < 1e-12
    # yaw gimbal: side force +T sin(delta) toward +y at the nozzle: nose-left (r < 0)
    sim2 = simulation(
        rocket_from_text(tmp_path, VALID, "r2.toml"), PhysicsOptions(aerodynamics=False)
    )
    free_state(sim2)
    sim2.t = 0.5
    sim2.step(h, tvc=(0.0, delta))
    assert sim2.s[sv.R] == pytest.approx(qdot * h, rel=2e-3)  # same magnitude, about z


def test_hinge_moment_load_slows_a_weak_servo(tmp_path):
    # An all-moving tail at high dynamic pressure: with a servo whose stall torque is
    # close to the aerodynamic hinge moment, the fin reaches less of its command than a
    # servo with no load model (speed falls linearly to 0 at the stall torque).
    text = replace(VALID, "position = 1.5", 'position = 1.5\ncontrol = "all-moving"\nhinge = 0.1')
    weak = text + "\n[servo]\nstall_torque_nm = 2.0\nrate_limit_dps = 200.0\n"
    strong = text + "\n[servo]\nrate_limit_dps = 200.0\n"
    reached = {}
    for name, t in (("weak", weak), ("strong", strong)):
        rocket = rocket_from_text(tmp_path, t, f"{name}.toml")
        sim = simulation(rocket)
        free_state(sim, vel_body=(250.0, 0.0, 0.0))
        sim.s[sv.D] = -1000.0
        cmd = tuple(0.1 for _ in range(sim.n_fins))
        for _ in range(20):  # 20 ms: a rate-limited servo is still moving
            sim.step(0.001, cmd)
        reached[name] = sim.deflections[0]
    assert 0.0 < reached["weak"] < 0.8 * reached["strong"]


def test_under_a_chute_attitude_and_rates_agree(tmp_path):
    # Point-mass descent holds the attitude (dq/dt = 0); by the kinematics
    # dq/dt = q (x) (0, w) / 2 the body rates must then be zero as well: a rocket spinning
    # and pitching at deployment reads no rotation once the chute is out
    rocket = rocket_from_text(tmp_path, LATE)
    sim = simulation(rocket)
    free_state(sim, vel_body=(60.0, 2.0, -3.0), rates=(2.0, 0.4, -0.3))
    sim.s[sv.D] = -800.0
    sim.step(0.01)
    assert sim.fire_chute("drogue")
    q0 = tuple(sim.s[sv.QUATERNION])
    for _ in range(200):
        sim.step(0.01)
        assert tuple(sim.s[sv.RATES]) == (0.0, 0.0, 0.0)
    assert tuple(sim.s[sv.QUATERNION]) == q0


CHUTE = '\n[recovery.drogue]\ncd_area = 0.8\ntrigger = "apogee"\ndelay = 0.0\nopen_time = 1.0\n'


def _after_inflation(tmp_path, n):
    # the chute fires at t_f and inflates over 1 s: n equal steps across the inflation
    rocket = rocket_from_text(tmp_path, LATE + CHUTE)
    sim = simulation(rocket)
    free_state(sim, vel_body=(60.0, 2.0, -3.0))
    sim.s[sv.D] = -800.0
    sim.step(0.01)
    assert sim.fire_chute("drogue")
    for _ in range(n):
        sim.step(1.0 / n)
    return sim.s[:6]


def test_an_inflating_chute_is_integrated_to_fourth_order(tmp_path):
    # The drag area grows linearly over the inflation, CdA(t) = CdA (t - t_f) / open_time.
    # Evaluated at each RK4 stage's own time the right-hand side is smooth within every
    # step (the steps here end where the inflation ends), so the error against a fine
    # reference falls by 2^4 = 16 when the step halves. Held at its value at the start of
    # each step, the area would lag by a first-order term and the error would only halve.
    ref = _after_inflation(tmp_path, 256)
    errs = []
    for n in (4, 8, 16):
        s = _after_inflation(tmp_path, n)
        errs.append(math.sqrt(sum((a - b) ** 2 for a, b in zip(s, ref, strict=True))))
    r1, r2 = errs[0] / errs[1], errs[1] / errs[2]
    assert 10.0 < r1 < 24.0 and 10.0 < r2 < 24.0, errs

"""The 6DOF against independent truths: conservation laws, closed forms, convergence."""

import math

import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from dynamics import state as sv
from dynamics.flight import FREE, PhysicsOptions
from dynamics.offline import fly
from dynamics.quaternion import dcm
from dynamics.wind import WindField, WindModel
from hil.config import load_rocket
from tests.flight_helpers import rocket_from_text, simulation
from tests.hil_helpers import rocket_copy
from tests.rocket_text import VALID, replace

G0 = 9.80665  # m/s^2: uniform gravity of the verification runs
VACUUM = PhysicsOptions(aerodynamics=False, uniform_gravity=G0)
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


def _rail_closed_form(rail: float, elevation_deg: float, g: float):
    """(lift-off time, rail exit time, speed(t)) of the VALID rocket in vacuum, by hand.

    Along the rail a = T(t)/m(t) - g sin(elevation) once T/m exceeds the weight's share
    (no friction: rail_friction is 0 by default). The motor burns propellant in
    proportion to the impulse, m(t) = m0 - m_p I(t)/I_tot, so dm = -dI/v_e with
    v_e = I_tot/m_p, and int T/m dt = int dI/m = v_e ln(m(t_l)/m(t)) (the rocket
    equation): v(t) = v_e ln(m(t_l)/m(t)) - g sin(el) (t - t_l), x(t) = int v dt.
    Thrust 0 -> 500 N over 0.1 s, 500 -> 450 N to 2.0 s, -> 0 at 2.2 s: I_tot = 25 +
    902.5 + 45 = 972.5 N s, m_p = 0.5 kg, v_e = 1945 m/s; m0 = 5.0 + 0.6 + 0.5 = 6.1 kg.
    """
    pts = ((0.0, 0.0), (0.1, 500.0), (2.0, 450.0), (2.2, 0.0))

    def impulse(t):
        total = 0.0
        for (t0, f0), (t1, f1) in zip(pts, pts[1:], strict=False):
            if t > t0:
                te = min(t, t1)
                total += (te - t0) * (f0 + 0.5 * (f1 - f0) * (te - t0) / (t1 - t0))
        return total

    i_tot, m_p, m0 = 972.5, 0.5, 6.1
    assert impulse(2.2) == pytest.approx(i_tot, rel=1e-12)

    def mass(t):
        return m0 - m_p * impulse(t) / i_tot

    g_rail = g * math.sin(math.radians(elevation_deg))
    t_l = brentq(lambda t: 5000.0 * t / mass(t) - g_rail, 1e-6, 0.1, xtol=1e-15)

    def speed(t):
        return i_tot / m_p * math.log(mass(t_l) / mass(t)) - g_rail * (t - t_l)

    def travel(t):
        return quad(speed, t_l, t, epsabs=1e-13, epsrel=1e-13, limit=200)[0]

    t_exit = brentq(lambda t: travel(t) - rail, t_l + 1e-3, 2.0, xtol=1e-14)
    return t_l, t_exit, speed


def test_no_rotation_on_the_rail_and_the_exit_of_the_closed_form(tmp_path):
    # A strong crosswind on the rail: the rail takes the normal load, the attitude holds.
    # On a 6 m rail at 85 deg: lift-off at 0.011918 s, exit at 0.462648 s and 29.370914 m/s
    # in vacuum (_rail_closed_form). Integration error at 1 ms steps: RK4 is smooth
    # within steps except the one where the rocket starts to move (the clamp a = 0 at
    # rest is a kink: local error ~ h^3 |da/dt| ~ 1e-9 * 800 ~ 1e-6 m/s) and the exit is
    # interpolated linearly in its step (h^2 |u''| / 8 < 1e-6): asserted within 1e-4 m/s
    # and 1e-5 s. In air the only along-rail load besides thrust and weight is the axial
    # drag q S C_D0 (the normal forces of the crosswind go into the rail), with q on the
    # whole airspeed sqrt(u^2 + w^2): it only slows, by at most the integral of
    # 1/2 rho (v^2 + w^2) S C_D0 / m dt, bounded with sea-level rho 1.225 (the pad is at
    # 1400 m), C_D0 <= 1 (a 0.1 m rocket at Mach 0.1 has 0.4-0.6, test_aero_drag), the
    # vacuum v(t) and the burnt-out mass: 0.16 m/s, 0.5 % of the exit speed (a 5 % error in
    # the rail acceleration moves the exit speed by 2.5 %, 0.7 m/s). The
    # exit is late by at most that loss times the rail time over the exit speed.
    text = VALID + "\n[launch]\nrail_length = 6.0\n"
    wind = WindModel(speed=12.0, direction_deg=90.0)  # from the east: across the north rail
    t_l, t_exit, speed = _rail_closed_form(6.0, 85.0, G0)
    v_exit = speed(t_exit)
    assert (t_l, t_exit, v_exit) == pytest.approx((0.011918, 0.462648, 29.370914), abs=1e-6)
    got = {}
    for name, options in (("air", PhysicsOptions(uniform_gravity=G0)), ("vacuum", VACUUM)):
        sim = simulation(
            rocket_from_text(tmp_path, text, f"{name}.toml"), options, WindField(wind, 1)
        )
        q0 = list(sim.s[sv.QUATERNION])
        while sim.phase == "rail":
            sim.step(0.001)
            if sim.phase == "rail":
                assert sim.s[sv.QUATERNION] == q0
                assert sim.s[sv.RATES] == [0.0, 0.0, 0.0]
        got[name] = (sim.record.t_rail_exit, sim.record.rail_exit_speed)
    assert got["vacuum"][0] == pytest.approx(t_exit, abs=1e-5)
    assert got["vacuum"][1] == pytest.approx(v_exit, abs=1e-4)
    s_ref, m_burnt = math.pi * 0.1**2 / 4.0, 5.6
    loss = quad(lambda t: 0.5 * 1.225 * (speed(t) ** 2 + 12.0**2) * s_ref / m_burnt, t_l, t_exit)[0]
    assert 0.1 < loss < 0.2
    t_air, v_air = got["air"]
    assert v_exit - loss - 1e-4 <= v_air <= v_exit - 1e-3  # slowed by the drag, within the bound
    assert t_exit + 1e-5 <= t_air <= t_exit + loss * (t_exit - t_l) / (v_exit - loss) + 1e-5


def test_weathercocks_into_the_wind_and_coasts_on_the_gravity_turn(tmp_path):
    # Vertical rail, wind w = 8 m/s from the east (blowing west). Leaving the rail at
    # 17 m/s the rocket meets the air from 25 deg east of its nose; a stable rocket turns
    # its nose into the relative wind (east), so thrust carries it east: upwind of the
    # pad, nose tilted east at burnout. Quantitative: once aligned (alpha ~ 0), seen from
    # the air (moving west at w) only thrust and drag along the air-relative velocity and
    # gravity act, a zero-lift gravity turn: dgamma/dt = -g cos(gamma) / V, gamma the
    # air-relative flight-path angle. Its horizontal air speed is V cos(gamma), over the
    # ground V cos(gamma) - w, so from burnout to apogee
    #     east(t_a) = east(t_b) + int (V cos(gamma) - w) dt,
    # gamma from the ODE started at its value at burnout, V(t) the flown airspeed; the
    # wind term w (t_a - t_b) is 90 m of the 195 m the coast adds. Left out: the trim
    # lift that turns the nose with the path, alpha_t ~ C_m_q (gamma' d / 2V) / C_m_alpha,
    # under 0.03 rad near apogee where q is small, there about 1 % of the turning force
    # (measured 0.2 % overall): asserted at 1 %. A fixed step: the rocket does not spin.
    text = VALID + "\n[launch]\nelevation_deg = 90.0\nrail_length = 2.0\n"
    w = 8.0
    sim = simulation(
        rocket_from_text(tmp_path, text),
        PhysicsOptions(uniform_gravity=G0),
        wind=WindField(WindModel(speed=w, direction_deg=90.0), 1),
    )
    rows = fly(sim, until="apogee", dt=0.005, free_dt=None, descent_dt=None)
    assert sim.model.aero.static_margin(0.3, sim.model.mass.state(0.0)[1]) > 1.0
    coast = [r for r in rows if r.t >= sim.record.t_burnout]
    b = coast[0]
    rm = dcm(*b.s[sv.QUATERNION])
    assert rm[3] > 0.1  # the body x axis has turned east: into the wind
    vn, ve, vd = (sum(rm[3 * i + j] * b.s[sv.U + j] for j in range(3)) for i in range(3))
    assert ve > 0.0 and b.s[sv.E] > 0.0  # moving east, already east of the pad
    gamma = math.atan2(-vd, math.hypot(vn, ve + w))  # the air moves west at w
    east = b.s[sv.E]
    for r0, r1 in zip(coast, coast[1:], strict=False):  # Heun's rule on the flown V(t)
        h, v0, v1 = r1.t - r0.t, r0.airspeed, r1.airspeed
        k0 = -G0 * math.cos(gamma) / v0
        k1 = -G0 * math.cos(gamma + h * k0) / v1
        east += 0.5 * h * (v0 * math.cos(gamma) + v1 * math.cos(gamma + h * k0) - 2.0 * w)
        gamma += 0.5 * h * (k0 + k1)
    assert sim.s[sv.E] - b.s[sv.E] > 150.0
    assert sim.s[sv.E] == pytest.approx(east, rel=0.01)


# The tail of configs/model-subsonic.toml, by hand (eq numbers: docs/equations.md):
# N = 3, c_r = 0.065, c_t = 0.030, s = 0.045, sweep 0.035 m, r_t = d/2 = 0.0125 m,
# d = 0.025 m, S = pi d^2 / 4 = 4.908739e-4 m^2.
#   (31) A_f = s (c_r + c_t)/2 = 2.1375e-3 m^2; (33) AR = 2 s^2 / A_f = 1.894737
#   mid-chord sweep tan G_c = (0.035 + 0.015 - 0.0325)/0.045 = 0.388889, cos G_c = 0.932005
#   (32), errata 7a (Diederich): x = beta AR / cos G_c (2.032969 at M 0), 2 pi AR A_f/S =
#       16 s^2/d^2 = 51.84, (C_N_alpha)_1 = 51.84 / (2 + sqrt(4 + x^2)) = 51.84 / 4.851835
#       = 10.68462 per rad at M 0
#   (37) K_T(B) = 1 + r_t/(s + r_t) = 1.217391
#   (46) Y_T = r_t + (s/3)(c_r + 2 c_t)/(c_r + c_t) = 0.0125 + 0.015 * 0.125/0.095
#       = 0.0322368 m: the spanwise station of the mean aerodynamic chord, from the axis
#   errata 7 integral J = r_t^2 A_f + 2 r_t (c_r s^2/2 + m s^3/3) + c_r s^3/3 + m s^4/4,
#       m = (c_t - c_r)/s = -0.777778: 3.33984e-7 + 1.054687e-6 + 1.974375e-6
#       - 7.97344e-7 = 2.565703e-6 m^4
# Roll forcing of the cant delta: (85) with every fin at +delta and the interference of
# (38)-(39) (the same factor for deflection as for incidence):
#   C_l_0 = N K_T(B) (C_N_alpha)_1 Y_T delta / d = 50.3179 per rad of cant (M 0)
# Roll damping, errata 7 (strip slope a_f = (C_N_alpha)_1 S / A_f = 2.453707 per rad):
#   C_l_p = -2 N a_f J / (S d^2) = -123.1205 (M 0)
# Steady roll, C_l_0 + C_l_p p d/(2V) = 0: p_ss = -2 V C_l_0 / (d C_l_p)
#   = V delta K_T(B) Y_T A_f / J = 32.69508 V delta (per m): (C_N_alpha)_1 cancels, so
#   p_ss / V is the same at every Mach; 0.570637 rad/m at 1 deg of cant (44.9 rad/s at
#   the burnout speed, 78.7 m/s).
# The published alternatives (their formulas, our numbers for this fin set):
#   OpenRocket (Niskanen's technical documentation, "Roll dynamics"): forcing
#   N (y_MAC + r_t)(C_N_alpha)_1 delta / d, y_MAC + r_t = Y_T, without K_T(B) in the text
#   (its FinSetCalc multiplies by 1 + r_t/(s + r_t), as we do); damping with the 2-D strip
#   slope 2 pi / beta (our roll_damping_slope = "2d"): C_l_p = -315.27, so p_ss =
#   12.768 V delta with the code's forcing (0.39 of ours), 10.488 V delta with the text's.
#   RocketPy (docs, roll equations): Barrowman's own interference factors, forcing K_f =
#   0.9418 and damping K_d = 1.0990 (tau = (s + r_t)/r_t = 4.6, taper 0.4615), a cos delta
#   on the damping, and the single-fin slope referred to S put in the strip integral,
#   i.e. a_f A_f/S = 10.68 in place of a_f: p_ss = K_f Y_T S delta / (K_d J cos delta)
#   = 5.286 V delta, 0.16 of ours.
# We follow errata 7 and (85): the strip force q a_f c(y) dy (delta alpha) is on the
# strip's own area, so its slope must be per unit of the fin's planform (a_f = (C_N_alpha)_1
# S / A_f: the finite-span slope the forcing uses, consistent with it); RocketPy's
# (C_N_alpha)_1 on S there is A_f/S = 4.35 times that. The README explains why the
# finite-span slope stays the default over OpenRocket's 2-D one.
MODEL_TAIL = {"N": 3, "cr": 0.065, "ct": 0.030, "s": 0.045, "sweep": 0.035, "rt": 0.0125}
MODEL_D = 0.025


def fin_set_by_hand(fin: dict, d: float):
    """(C_N_alpha)_1(M) (32, Diederich), K_T(B), Y_T, A_f and J of one fin set, by hand."""
    cr, ct, s, rt = fin["cr"], fin["ct"], fin["s"], fin["rt"]
    area = 0.5 * s * (cr + ct)
    ar = 2.0 * s * s / area
    tan_mid = (fin["sweep"] + 0.5 * ct - 0.5 * cr) / s
    slope = (ct - cr) / s
    j = rt * rt * area + 2 * rt * (cr * s * s / 2 + slope * s**3 / 3) + cr * s**3 / 3
    j += slope * s**4 / 4
    s_ref = math.pi * d * d / 4

    def cn1(mach):
        x = math.sqrt(1.0 - mach * mach) * ar * math.sqrt(1.0 + tan_mid * tan_mid)
        return 2.0 * math.pi * ar * (area / s_ref) / (2.0 + math.sqrt(4.0 + x * x))

    return cn1, 1.0 + rt / (s + rt), rt + s / 3 * (cr + 2 * ct) / (cr + ct), area, j


def test_canted_fins_reach_the_hand_derived_roll_rate(tmp_path):
    # The shipped model rocket, its 3 fins canted 1 deg, vertical rail, still air, at a
    # fixed 1 ms step (the roll mode, tau ~ 5-10 ms, at lambda h < 0.2). Roll balance
    # about body x: I_x dp/dt = q S d (C_l_0 + C_l_p p d/(2V)), so with the lag kept
    #     p = -(2V / (d C_l_p)) (C_l_0 - I_x dp/dt / (q S d))
    # (dp/dt by central difference of the 1 ms rows: its error ~h^2 p'''/6 is negligible).
    # Hand C_l_0, C_l_p as in the comment above, at the flown Mach. Left out: the fin
    # stall saturation at the CP's residual incidence (~lag * delta ~ 5e-5 rad, a relative
    # (5e-5 / 0.35)^2 / 3 ~ 1e-8): asserted at 1e-4 (measured 4e-6). Without the lag
    # term p trails p_ss by tau (dV/dt)/V, under 0.6 % here: checked against that estimate.
    cant = math.radians(1.0)
    path = rocket_copy(
        tmp_path,
        "model-subsonic.toml",
        replace=(
            ("elevation_deg = 88.0", "elevation_deg = 90.0"),
            ("position = 0.475", "position = 0.475\ncant_deg = 1.0"),
        ),
    )
    sim = simulation(load_rocket(path))  # no wind field: still air
    t_bo = sim.model.motor.burnout_time
    rows = fly(sim, until="apogee", dt=0.001, free_dt=None, descent_dt=None, max_time=t_bo + 2.5)
    cn1, k_tb, y_t, area, j = fin_set_by_hand(MODEL_TAIL, MODEL_D)
    assert cn1(0.0) == pytest.approx(10.68462, abs=2e-5)
    hand = (1.217391, 0.0322368, 2.1375e-3, 2.565703e-6)
    assert (k_tb, y_t, area, j) == pytest.approx(hand, rel=2e-6)
    assert k_tb * y_t * area / j == pytest.approx(32.69508, rel=1e-6)
    s_ref, d, n = math.pi * MODEL_D**2 / 4, MODEL_D, MODEL_TAIL["N"]
    for t in (t_bo - 1.0, t_bo + 0.5, t_bo + 2.0):  # boost (p lags a rising p_ss), coast
        i = min(range(len(rows)), key=lambda k: abs(rows[k].t - t))
        row, before, after = rows[i], rows[i - 1], rows[i + 1]
        pdot = (after.s[sv.P] - before.s[sv.P]) / (after.t - before.t)
        v, qbar, mach = row.airspeed, row.qbar, row.mach
        c_l0 = n * k_tb * cn1(mach) * y_t * cant / d
        c_lp = -2 * n * (cn1(mach) * s_ref / area) * j / (s_ref * d * d)
        ixx = sim.model.mass.state(row.t)[2]
        p_steady = -2 * v * c_l0 / (d * c_lp)
        assert p_steady == pytest.approx(32.69508 * v * cant, rel=1e-6)
        p_pred = -2 * v * (c_l0 - ixx * pdot / (qbar * s_ref * d)) / (d * c_lp)
        assert row.s[sv.P] > 10.0  # it rolls at tens of rad/s
        assert row.s[sv.P] == pytest.approx(p_pred, rel=1e-4)
        tau = 2 * ixx * v / (qbar * s_ref * d * d * -c_lp)  # the roll time constant
        lag = tau * pdot / row.s[sv.P]
        assert abs(lag) < 0.006
        assert row.s[sv.P] / p_steady - 1.0 == pytest.approx(-lag, abs=0.1 * abs(lag) + 1e-5)


# configs/canard-controlled.toml, d = 0.080 m, S = 5.026548e-3 m^2, r_t = 0.040 m, by hand
# as for the model rocket above (M 0):
#   canards: N = 4, c_r 0.060, c_t 0.035, s 0.045, sweep 0.020: A_f = 2.1375e-3 m^2,
#     (C_N_alpha)_1 = 1.06064, K_T(B) = 1.470588, Y_T = 0.060526 m, J = 8.18297e-6 m^4,
#     a_f = 2.49421; aileron (85), all-moving: C_l_da = N K_T(B) (C_N_alpha)_1 Y_T / d
#     = 4.7204, damping C_l_p = -5.0756
#   tail: N = 4, c_r 0.16, c_t 0.07, s 0.095, sweep 0.07: A_f = 0.010925 m^2,
#     (C_N_alpha)_1 = 4.87275, K_T(B) = 1.296296, Y_T = 0.081304 m, J = 8.00157e-5 m^4,
#     a_f = 2.24193: C_l_0 = 25.678 per rad of cant (0.22408 at 0.5 deg), C_l_p = -44.6106
CANARDS = {"N": 4, "cr": 0.060, "ct": 0.035, "s": 0.045, "sweep": 0.020, "rt": 0.040}
CANARD_TAIL = {"N": 4, "cr": 0.16, "ct": 0.07, "s": 0.095, "sweep": 0.07, "rt": 0.040}


def test_roll_damping_law_cuts_the_roll_by_the_closed_form_factor(tmp_path):
    # The canard rocket with its tail canted 0.5 deg, vertical rail, still air, servo
    # deadband and backlash off (they would shift the deflection by up to 0.2 deg), a
    # fixed 1 ms step (the controller samples at it). Open loop the roll settles where
    # C_l_0 + C_l_p p d/(2V) = 0; with da = -K p on the canards (K = roll_gain 0.015 rad
    # per rad/s) C_l_0 + C_l_p p d/(2V) - C_l_da K p = 0, so the steady rate is cut by
    #     f = 1 / (1 + K C_l_da (2V/d) / -C_l_p)
    # (C_l_p of both sets), 1 / (1 + 0.035626 V) at M 0: 0.18 at the 125 m/s of t = 1 s.
    # Kept, as in the open-loop test: the roll lag I_x dp/dt, and in closed loop the
    # servo's (second order, 12 Hz, damping 0.7) low-frequency delay tau_s = 2 zeta /
    # omega_n = 18.6 ms, da ~ -K (p - tau_s dp/dt):
    #     p = f (2V / (d (-C_l_p))) (C_l_0 - I_x dp/dt / (q S d) + K C_l_da tau_s dp/dt).
    # Compared in the boost up to 1.4 s (M < 0.6): with L_p = -12.3/s and K L_da = 54.4/s
    # at 1 s the third-order loop with the servo passes Routh's test (a2 a1 = 8.2e5 >
    # a0 = 3.8e5); past about M 0.6 this gain with this servo does not (at M 0.73,
    # a2 a1 = 1.1e6 < a0 = 1.5e6) and the rate limit holds the roll in a limit cycle.
    # Tolerances: open loop 1e-4 as above (its fins sit near zero incidence in steady
    # roll). Closed loop 1e-2: the canards fly at 2.3 deg of incidence, where the smooth
    # fin stall (fin_stall_deg 20, stall tanh(a / stall)) takes (a / stall)^2 / 3 =
    # (0.040 / 0.349)^2 / 3 = 0.4 % off their moment, left out (measured 0.35 %); the
    # servo's next delay term ((4 zeta^2 - 1) / omega_n^2) d2p/dt2 moves da by 1e-6 rad.
    from hil.config.flight_setup import build_controller

    replace = (
        (
            'roll_offset_deg = 45.0\ncontrol = "flap"',
            'roll_offset_deg = 45.0\ncant_deg = 0.5\ncontrol = "flap"',
        ),
        ("elevation_deg = 86.0", "elevation_deg = 90.0"),
        ("deadband_deg = 0.1", "deadband_deg = 0.0"),
        ("backlash_deg = 0.2", "backlash_deg = 0.0"),
    )
    rocket = load_rocket(rocket_copy(tmp_path, "canard-controlled.toml", replace=replace))
    gain = rocket.control.roll_gain
    assert gain == 0.015
    d = rocket.airframe.diameter
    s_ref = math.pi * d * d / 4
    can_cn1, can_k, can_y, can_area, can_j = fin_set_by_hand(CANARDS, d)
    tail_cn1, tail_k, tail_y, tail_area, tail_j = fin_set_by_hand(CANARD_TAIL, d)
    assert (can_cn1(0.0), tail_cn1(0.0)) == pytest.approx((1.06064, 4.87275), abs=1e-5)

    def coefficients(mach):
        c_l0 = 4 * tail_k * tail_cn1(mach) * tail_y * math.radians(0.5) / d
        c_lda = 4 * can_k * can_cn1(mach) * can_y / d
        c_lp = -2 * 4 * (can_cn1(mach) * s_ref / can_area) * can_j / (s_ref * d * d)
        c_lp -= 2 * 4 * (tail_cn1(mach) * s_ref / tail_area) * tail_j / (s_ref * d * d)
        return c_l0, c_lda, c_lp

    assert coefficients(0.0) == pytest.approx((0.22408, 4.7204, -49.6862), abs=2e-4)
    tau_s = 2 * 0.7 / (2 * math.pi * 12.0)
    flights = {}
    for law in ("none", "roll-damping"):
        sim = simulation(rocket)  # no wind field: still air
        controller = build_controller(rocket, law)
        rows = fly(
            sim, dt=0.001, free_dt=None, descent_dt=None, controller=controller, max_time=1.5
        )
        flights[law] = (sim, rows)
    for t in (1.0, 1.4):
        got = {}
        for law, (sim, rows) in flights.items():
            i = min(range(len(rows)), key=lambda k: abs(rows[k].t - t))
            row, before, after = rows[i], rows[i - 1], rows[i + 1]
            pdot = (after.s[sv.P] - before.s[sv.P]) / (after.t - before.t)
            v, qbar = row.airspeed, row.qbar
            c_l0, c_lda, c_lp = coefficients(row.mach)
            ixx = sim.model.mass.state(row.t)[2]
            forcing = c_l0 - ixx * pdot / (qbar * s_ref * d)
            factor = 1.0
            if law != "none":
                factor = 1.0 / (1.0 + gain * c_lda * 2 * v / (d * -c_lp))
                forcing += gain * c_lda * tau_s * pdot
            got[law] = (row.s[sv.P], factor * 2 * v * forcing / (d * -c_lp), factor)
        (p_open, want_open, _), (p_closed, want_closed, factor) = got["none"], got["roll-damping"]
        assert p_open > 5.0 and 0.1 < factor < 0.25
        assert p_open == pytest.approx(want_open, rel=1e-4)
        assert p_closed == pytest.approx(want_closed, rel=1e-2)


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

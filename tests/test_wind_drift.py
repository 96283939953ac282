"""What a steady wind does to a flight, against closed forms: the drift under a chute and
the point the weathercocking moment is taken about (the landing prediction rests on both;
README "What the landing point rests on")."""

import math

import pytest

from dynamics import state as sv
from dynamics.flight import FREE, PhysicsOptions
from dynamics.wind import WindField, WindModel
from tests.flight_helpers import rocket_from_text, simulation
from tests.rocket_text import VALID, replace

G = 9.80665
CDA = 0.5  # m^2, the chute's drag area, open at once
H0 = 700.0  # m above a pad at sea level: a fall of 49 s, before the late motor lights
WIND = 3.0  # m/s from the west: blowing toward +east

# the motor never lights (ignition at 60 s): the mass is constant, 5 + 0.6 + 0.5 kg
LATE = replace(VALID, "nozzle_position = 1.7", "nozzle_position = 1.7\nignition_delay = 60.0")
CHUTE = (
    "\n[launch]\naltitude = 0.0\nelevation_deg = 90.0\n"
    '\n[recovery.main]\ncd_area = 0.5\ntrigger = "command"\nopen_time = 0.0\n'
)
MASS = 6.1


def isa_density(h: float) -> float:
    """ISA troposphere by hand: geopotential height, T = 288.15 - 0.0065 H,
    rho = 1.225 (T / 288.15)^(g0 / (R L) - 1), R = 287.053, L = 0.0065."""
    hg = 6356766.0 * h / (6356766.0 + h)
    return 1.225 * ((288.15 - 0.0065 * hg) / 288.15) ** (G / (287.053 * 0.0065) - 1.0)


def terminal_speed(h: float) -> float:
    """V_t(h) = sqrt(2 m g / (rho(h) CdA)): drag equals weight."""
    return math.sqrt(2.0 * MASS * G / (isa_density(h) * CDA))


def _descend(tmp_path, wind_speed: float):
    """Under the open chute from H0 at terminal speed, no horizontal ground speed, in a
    constant wind from the west; steps of 0.05 s to the ground. (t, east) at touchdown,
    by linear interpolation in the last step, and the east ground speed there."""
    rocket = rocket_from_text(tmp_path, LATE + CHUTE)
    wind = WindField(WindModel(speed=wind_speed, direction_deg=270.0), 1)
    # aerodynamics off: the chute alone drags (the body's own drag would add to CdA)
    sim = simulation(rocket, PhysicsOptions(aerodynamics=False, uniform_gravity=G), wind)
    assert sim.model.mass.state(0.0)[0] == pytest.approx(MASS)
    sim.phase = FREE
    sim.s[sv.D] = -H0
    # nose up (elevation 90: body x = NED up), so falling at V_t is u = -V_t
    sim.s[sv.VELOCITY] = [-terminal_speed(H0), 0.0, 0.0]
    assert sim.fire_chute("main")
    t0 = sim.t
    prev = (sim.t, -sim.s[sv.D], sim.s[sv.E])
    while -sim.s[sv.D] > 0.0:
        prev = (sim.t, -sim.s[sv.D], sim.s[sv.E])
        sim.step(0.05)
    t1, h1, e1 = sim.t, -sim.s[sv.D], sim.s[sv.E]
    f = prev[1] / (prev[1] - h1)
    return prev[0] + f * (t1 - prev[0]) - t0, prev[2] + f * (e1 - prev[2]), sim.velocity_ned()


def test_descent_drift_is_wind_times_descent_time_less_the_relaxation_lag(tmp_path):
    # Closed form of a chute in a steady wind W. Vertically the rocket falls at V_t(h)
    # (it starts at it; the density grows by 7 % over the fall, so it lags V_t by
    # tau dV_t/dt ~ 0.1 %): the descent time is T = integral_0^H0 dh / V_t(h).
    # Horizontally the air-relative velocity u_r = v_east - W obeys
    # m du_r/dt = -1/2 rho CdA |v_rel| u_r; with |v_rel| ~ V_t (W/V_t = 0.2: |v_rel| is
    # within 2 % of V_t while u_r matters) it decays as exp(-t / tau) with
    # tau = m / (1/2 rho CdA V_t) = V_t / g (as 1/2 rho CdA V_t^2 = m g), about 1.5 s here.
    # From v_east = 0 at the top: v_east = W (1 - exp(-t/tau)), so the drift is
    # x(T) = W (T - tau (1 - exp(-T/tau))) ~ W (T - tau): wind x time less a lag of
    # W tau ~ 4.5 m. Tolerances: 0.2 % on T, 0.3 m on the drift (a fifteenth of the lag,
    # so an instant relaxation or a tau off by 10 % fails), 1 mm/s on the final speed.
    n = 10_000
    dh = H0 / n
    t_closed = sum(
        0.5 * (1.0 / terminal_speed(k * dh) + 1.0 / terminal_speed((k + 1) * dh)) * dh
        for k in range(n)
    )
    tau = terminal_speed(H0) / G
    drift_closed = WIND * (t_closed - tau * (1.0 - math.exp(-t_closed / tau)))
    t, east, (vn, ve, vd) = _descend(tmp_path, WIND)
    assert t == pytest.approx(t_closed, rel=2e-3)
    assert east == pytest.approx(drift_closed, abs=0.3)
    assert abs(east - WIND * t_closed) > 4.0  # the lag is there, not an instant follow
    assert ve == pytest.approx(WIND, abs=1e-3) and abs(vn) < 1e-9  # blows FROM the west
    assert vd == pytest.approx(terminal_speed(0.0), rel=2e-3)


def test_calm_descent_is_straight_down(tmp_path):
    # the same fall in calm air: no drift at all, the same time
    t, east, (vn, ve, _) = _descend(tmp_path, 0.0)
    assert abs(east) < 1e-9 and abs(vn) < 1e-9 and abs(ve) < 1e-9


def test_pitch_moment_is_about_the_current_centre_of_mass(tmp_path):
    # Weathercocking is the aerodynamic moment about the centre of mass turning the nose
    # into the relative wind. While the motor burns the centre of mass moves forward; at
    # the same air-relative state the aerodynamic normal force F_z is the same, and the
    # moment about a point at station X_cg (from the nose, positive aft) of a force F_z
    # at X_cp is M_y = (X_cp - X_cg) F_z (FRD: body x = -(X - X_cg)), so between two
    # times  M_y(t1) - M_y(t2) = -(X_cg(t1) - X_cg(t2)) F_z  exactly, whatever X_cp is.
    # A moment taken about the dry mass centre (or carried to the centre of mass with the
    # offset's sign reversed, as RocketPy 1.13's default equations do) breaks it.
    # At zero body rates M_y = I_yy dq/dt (diagonal inertia: no gyroscopic term).
    rocket = rocket_from_text(tmp_path)
    sim = simulation(rocket)
    sim.phase = FREE
    sim.s[sv.D] = -200.0
    alpha = math.radians(4.0)
    sim.s[sv.VELOCITY] = [60.0 * math.cos(alpha), 0.0, 60.0 * math.sin(alpha)]
    got = {}
    for t in (0.3, 1.9):  # both within the burn (thrust on, 500 and 450 N)
        sim.t = t
        obs = sim.observe()
        az, qdot = obs.specific_force[2], obs.angular_accel[1]
        m, x_cg, _, iyy = sim.model.mass.state(t)[:4]
        got[t] = (x_cg, m * az, iyy * qdot)
    (x1, fz1, m1), (x2, fz2, m2) = got[0.3], got[1.9]
    assert x1 - x2 > 0.02  # the burn moved the centre of mass forward by over 2 cm
    assert fz1 == pytest.approx(fz2, rel=1e-9) and fz1 < 0.0  # normal force toward -z
    assert m1 - m2 == pytest.approx(-(x1 - x2) * fz1, rel=1e-6)
    assert m1 < 0.0  # nose down: into the relative wind (alpha > 0)


def test_weathercock_turn_at_rail_exit_from_the_static_derivative(tmp_path):
    # Leaving a vertical rail in a crosswind W the rocket meets the air at
    # alpha = atan(W / V) with no body rate yet, so the only moment is the static one:
    # I_yy |dw/dt| = qbar S d |C_m_alpha(M, X_cg(t))| sin(alpha), with C_m_alpha the
    # Barrowman sum of the derivative module about the CG of that instant of the burn
    # (the damping term C_m_q q d / 2V is zero at zero rate). The rocket leaves the rail
    # at 16.9 m/s: a 0.3 m/s wind gives alpha = 1.0 deg, where the fins' stall
    # saturation (tanh(a / 20 deg)) takes about 0.1 % off the linear moment (1.5 % at
    # 3.4 deg, 20 % at 13 deg): tolerance 0.5 %.
    from dynamics.aero.derivatives import aero_derivatives
    from dynamics.quaternion import body_to_ned, dcm

    text = VALID + "\n[launch]\nelevation_deg = 90.0\nrail_length = 2.0\naltitude = 0.0\n"
    rocket = rocket_from_text(tmp_path, text)
    sim = simulation(rocket, wind=WindField(WindModel(speed=0.3, direction_deg=90.0), 1))
    while sim.phase == "rail":
        sim.step(0.0005)
    m = sim.model
    _, x_cg, _, iyy = m.mass.state(sim.t)[:4]
    r = dcm(*sim.s[sv.QUATERNION])
    u, v, w = sim.s[sv.VELOCITY]
    vn, ve, vd = body_to_ned(r, u, v, w)
    air = (vn, ve + 0.3, vd)  # the air moves west: the relative velocity points east
    speed = math.sqrt(sum(c * c for c in air))
    alpha = math.acos(-vd / speed)  # the body axis is straight up
    _, _, rho, a_snd, _ = m.atmosphere.at(-sim.s[sv.D])
    der = aero_derivatives(rocket.airframe, speed / a_snd, x_cg)
    qbar = 0.5 * rho * speed * speed
    want = qbar * m.sref * rocket.airframe.diameter * abs(der.Cm_alpha) * math.sin(alpha) / iyy
    p_dot, q_dot, r_dot = sim.observe().angular_accel
    assert math.degrees(alpha) == pytest.approx(1.0, abs=0.1)
    assert math.hypot(q_dot, r_dot) == pytest.approx(want, rel=5e-3)
    assert abs(p_dot) < 1e-9
    # into the wind, which comes from the east: the angular acceleration as a NED vector
    # is about +north, and d(up)/dt = north x up = north x (-down) = +east: nose east
    spin = body_to_ned(r, p_dot, q_dot, r_dot)
    assert spin[0] > 0.0 and abs(spin[1]) < 1e-6 * spin[0]

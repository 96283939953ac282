"""Offline flight: the same physics with larger steps ending on every known breakpoint.

Steps end exactly at thrust-curve breakpoints, ignition and burnout (so RK4 never
straddles a kink of the thrust curve), grow in free flight and under a chute as far as
the error allows, and the state-dependent events (rail exit, apogee, landing) are
located inside the step by interpolation (cubic Hermite for apogee). The real-time loop
uses the same ``Simulation.step``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from dynamics import state as sv
from dynamics.aero.derivatives import aero_derivatives
from dynamics.flight import DESCENT, LANDED, RAIL
from dynamics.simulation import Event, Sample, Simulation
from dynamics.wind import MIN_AIRSPEED, dryden_parameters

Controller = Callable[[float, list[float]], tuple[float, ...]]


def breakpoints(sim: Simulation) -> list[float]:
    """The motor's thrust-curve times and burnout, where a step should land."""
    motor = sim.model.motor
    return sorted(set(motor.breakpoints) | {motor.burnout_time})


STABILITY = 1.6  # largest |lambda| h: inside RK4's region (2.8); apogee within 0.004 % (3 rockets)
STABILITY_UNSTABLE = 0.8  # the same for a negative static margin (the bound before 1.6)


class StepBound:
    """Largest safe step from the rocket's fastest rigid-body modes at the current flight
    condition: pitch/yaw oscillation sqrt(qbar S d C_N_alpha SM / I_y), pitch damping
    qbar S d^2 |C_m_q| / (2 V I_y), roll damping qbar S d^2 |C_l_p| / (2 V I_x), and the
    body rate |omega| itself. Coefficients are tabulated against Mach once (damping about
    the lift-off CG), C_N_alpha and X_cp as the flight reaches each 0.01 of Mach (the bound
    is a safety margin, not a load: the nearest tabulated Mach is close enough).
    """

    def __init__(self, sim: Simulation) -> None:
        model = sim.model
        self.aero = model.aero
        self.mass = model.mass
        self.airframe = model.airframe
        self.sd = model.sref * model.airframe.diameter
        self.d = model.airframe.diameter
        self.x_cg0 = model.mass.state(0.0)[1]
        self.step_m = 0.25
        self._static: dict[int, tuple[float, float]] = {}  # Mach / 0.01 -> (CN_alpha, X_cp)
        self.damping: list[tuple[float, float] | None] = [None] * 17  # as Mach reaches them

    def _damping(self, i: int) -> tuple[float, float]:
        der = aero_derivatives(self.airframe, i * self.step_m, self.x_cg0)
        value = self.damping[i] = (abs(der.Cm_q), abs(der.Cl_p))
        return value

    def __call__(self, row: Sample) -> float:
        if row.airspeed < 1.0:
            return math.inf
        m, x_cg, ixx, iyy = self.mass.state(row.t)[:4]
        i = min(int(row.mach / self.step_m + 0.5), len(self.damping) - 1)
        cmq, clp = self.damping[i] or self._damping(i)
        qsd = row.qbar * self.sd
        j = int(row.mach * 100.0 + 0.5)
        static = self._static.get(j)
        if static is None:
            m = 0.01 * j
            static = self._static[j] = (self.aero.cn_alpha_total(m), self.aero.x_cp(m))
        margin = (static[1] - x_cg) / self.d
        k = qsd * static[0] * abs(margin)
        half_v = 2.0 * row.airspeed
        # the body rate itself: a spinning rocket's pitch and yaw modes turn at about p in
        # body axes (a canted-fin rocket at 20 rev/s needs a step under 20 ms)
        lam = max(
            math.sqrt(k / iyy),
            qsd * self.d * cmq / (half_v * iyy),
            qsd * self.d * clp / (half_v * ixx),
            math.hypot(row.s[sv.P], row.s[sv.Q], row.s[sv.R]),
        )
        if lam <= 0.0:
            return math.inf
        # an unstable airframe's mode grows and then tumbles through high alpha, where the
        # linear rate above understates the loads: it keeps the conservative bound
        return (STABILITY if margin >= 0.0 else STABILITY_UNSTABLE) / lam


def _density(sim: Simulation) -> float:
    """Air density at the CG now (kg/m^3)."""
    return sim.model.density_at(sim.model.site.altitude + sim.altitude())


def _descent_bound(sim: Simulation) -> float:
    """Under a chute the velocity relaxes at rate rho V (CdA_total) / m."""
    row = sim.last
    cda = sum(c.cd_area for c in sim.recovery.chutes()) + 0.5 * sim.model.sref
    lam = _density(sim) * max(row.airspeed, 1.0) * cda / row.mass
    return STABILITY / lam


# Under a chute (after apogee) the step may grow past ``fly``'s dt: the body is a point
# mass with its attitude held, relaxing toward the terminal velocity at rate
# lambda = rho V CdA / m (= 2 g / V_terminal at terminal speed: 0.8 /s under a 25 m/s
# drogue, 3.3 /s under a 6 m/s main). RK4's error on that slow manifold is set by how
# fast V_terminal and the mean wind change along the descent, not by lambda, so the step
# is held to DESCENT_ACCURACY / lambda, inside RK4's stability interval (2.78) with room
# for lambda to grow within a step (it is taken with every fired chute fully open). A
# transient such as an inflation decays by RK4's 0.270 per step at lambda h = 1.6 where
# exp(-1.6) = 0.202: off by 7 % of an amplitude that is itself down to a quarter after
# the step, and gone in a few steps. The step is also held to a fifth of the shortest
# Dryden time constant L / V (the gust is held over a step), and ends just past every
# altitude the flight must meet exactly: an altitude trigger and the ground. Measured
# (tests/test_descent_step.py): the landing point within 4 cm of a 0.01 s descent.
G0 = 9.80665  # m/s^2: standard gravity, for the terminal speed of a step bound
DEFAULT_DT = 0.02  # s: fly's step, at which the bounds below hold as they are
DESCENT_MAX_STEP = 2.0  # s at DEFAULT_DT
DESCENT_ACCURACY = 1.6  # largest lambda h under a chute (RK4 is stable to 2.78)
GUST_FRACTION = 0.2  # largest step as a share of the turbulence's L / V
CROSSING_MARGIN = 1e-3  # a crossing step overshoots its prediction by this share (+1 us)

# In free flight the step grows past ``fly``'s dt too, to the smallest of: FREE_MAX_STEP;
# the stability bound of the rigid-body modes (``StepBound``: 1.6 / lambda, where RK4
# damps a neutral oscillation by 8 % a step, an added damping ratio of about 0.05, the
# order of a rocket's own: it shortens a ringing transient, not the trajectory);
# SPEED_FRACTION V / a, with a the specific force (thrust and aerodynamics), so that the
# airspeed changes by at most a tenth per step (the boost, where the dynamic pressure and
# with it the modes' rates grow within a step); and in turbulence the gust bound above.
# The motor's breakpoints still end steps. Measured (tests/test_step_convergence.py, the
# shipped rockets, turbulence off): apogee within 0.003 % and landing within 0.12 m of
# the dt -> 0 flight, in a quarter of the steps of the fixed 0.02 s ascent.
FREE_MAX_STEP = 0.5  # s at DEFAULT_DT
SPEED_FRACTION = 0.1  # largest share of the airspeed a free-flight step may change it by
RAIL_FRACTION = 1.0  # the rail step is dt times this: the exit is found within the step


def _gust_step(sim: Simulation, speed: float, scale: float) -> float:
    """In turbulence, GUST_FRACTION of the shortest Dryden time constant L / V (the gust is
    held over a step); without it no bound."""
    wind = sim.wind
    if wind is None or wind.model.turbulence_w20 <= 0.0:
        return math.inf
    lengths = dryden_parameters(max(sim.altitude(), 0.0), wind.model.turbulence_w20)[:3]
    return scale * GUST_FRACTION * min(lengths) / max(speed, MIN_AIRSPEED)


def _free_step(sim: Simulation, bound: StepBound, h_max: float, scale: float) -> float:
    """Step in free flight: see the comment above; ``scale`` as for the descent."""
    stable = min(scale, 1.0)  # a larger dt never takes the step past the stability bound
    row = sim.last
    h = min(h_max, stable * bound(row))
    fx, fy, fz = row.fx, row.fy, row.fz
    accel = math.sqrt(fx * fx + fy * fy + fz * fz) / row.mass
    speed = max(row.airspeed, 1.0)
    if accel > 0.0:
        h = min(h, scale * SPEED_FRACTION * speed / accel)
    return min(h, _gust_step(sim, speed, scale))


def _long_descent_step(sim: Simulation, h_max: float, scale: float = 1.0) -> float:
    """Step under a chute after apogee: see the comment above. ``scale`` multiplies the
    accuracy and gust bounds (``fly`` passes dt / 0.02 s, so a smaller --dt refines the
    descent too; a larger one does not take lambda h past DESCENT_ACCURACY)."""
    row = sim.last
    fired = sim.record.chute_fired  # the chutes out (fully open: the largest rate)
    cda = sum(c.cd_area for c in sim.recovery.chutes() if c.name in fired)
    cda += 0.5 * sim.model.sref
    speed = max(row.airspeed, 1.0)
    rho = _density(sim)
    # below the terminal speed (just after apogee) the rate grows as the body falls: take
    # it at the terminal speed sqrt(2 m g / (rho CdA)), lambda = sqrt(2 g rho CdA / m)
    lam = max(rho * speed * cda / row.mass, math.sqrt(2.0 * G0 * rho * cda / row.mass))
    h = min(h_max, min(scale, 1.0) * DESCENT_ACCURACY / lam)
    h = min(h, _gust_step(sim, speed, scale))
    alt = sim.altitude()
    v_down = sim.velocity_ned()[2]
    if v_down > 0.0:
        for target in sim.altitudes_ahead():
            if target < alt:
                h = min(h, (alt - target) / v_down * (1.0 + CROSSING_MARGIN) + 1e-6)
    return h


def _rail_exit_step(sim: Simulation) -> float:
    """Step that ends (just past) the rail's end, from u and the along-rail acceleration."""
    row = sim.last
    if row is None or sim.s[sv.U] <= 0.0:
        return math.inf
    u = sim.s[sv.U]
    from dynamics.quaternion import dcm

    model = sim.model
    g_x = dcm(*sim.s[sv.QUATERNION])[6] * model.gravity_at(model.site.altitude + sim.altitude())
    a = row.fx / row.mass + g_x
    rem = sim.rail_remaining()
    disc = u * u + 2.0 * a * rem
    h = (-u + math.sqrt(disc)) / a if a > 1e-9 and disc > 0.0 else rem / u
    return h * (1.0 + 1e-6) + 1e-9


class FlightDiverged(ValueError):
    """The integration lost the flight: a state not finite or beyond any rocket's speed."""

    def __init__(self, t: float, reason: str) -> None:
        self.t = t
        self.reason = reason
        super().__init__(f"the flight diverged at t = {t:.3f} s ({reason})")


SPEED_LIMIT = 30_000.0  # m/s: four times orbital speed; beyond it the numbers are lost


def check_state(sim: Simulation) -> None:
    """Raise ``FlightDiverged`` when the state is not finite or beyond SPEED_LIMIT."""
    s = sim.s
    total = sum(s)  # finite when every element is (an overflow only means: look closer)
    if total - total != 0.0 and not all(math.isfinite(x) for x in s):
        raise FlightDiverged(sim.t, "the state is not finite")
    u, v, w = s[sv.U], s[sv.V], s[sv.W]
    speed = math.sqrt(u * u + v * v + w * w)  # not ** 2: that raises on overflow
    if speed > SPEED_LIMIT:
        raise FlightDiverged(sim.t, f"speed {speed:.3g} m/s")


MAX_ROWS = 100_000  # rows kept by ``fly``: beyond this the kept rows are thinned by 2
MAX_STEPS = 2_000_000  # steps of one flight: far above any flight's ~20,000


def fly(
    sim: Simulation,
    until: str = "ground",
    dt: float = DEFAULT_DT,
    rail_dt: float | None = None,
    controller: Controller | None = None,
    max_time: float = 1800.0,
    progress: Callable[[Simulation], None] | None = None,
    record: bool = True,
    on_step: Callable[[Sample], None] | None = None,
    max_rows: int = MAX_ROWS,
    descent_dt: float | None = DESCENT_MAX_STEP,
    free_dt: float | None = FREE_MAX_STEP,
) -> list[Sample]:
    """Fly until ``apogee`` or ``ground`` (or ``max_time``); return the logged samples.

    Bounded: at most ``max_time`` s of flight and ``MAX_STEPS`` steps; a rocket resting on
    the rail after burnout ends the flight ("rail_stuck" event). The rows kept are every
    step's up to ``max_rows``; a longer flight keeps every 2nd, 4th... step (the last
    always), so memory stays bounded. ``on_step`` sees every step's sample (for figures
    that must not depend on the thinning, e.g. ``FlightStats.update``). A flight the
    integration loses (a state not finite, beyond 30 km/s) raises ``FlightDiverged``.

    ``dt`` sets the scale of every step: on the rail the step is ``rail_dt`` (default
    ``dt``; the step that leaves the rail ends just past its end). In free flight it grows
    up to ``free_dt`` where the error allows (``_free_step``), under a chute after apogee
    up to ``descent_dt`` (``_long_descent_step``, ending on the altitude trigger and on
    the ground); every bound of both scales with ``dt`` / 0.02 s (the stability bounds
    only down), so ``dt`` refines the whole flight. ``free_dt=None`` / ``descent_dt=None``
    hold the step to ``dt`` there (below the stability bound): a trajectory sampled at a
    fixed rate. With a ``controller`` the free-flight step stays ``dt``: the controller
    samples at that rate and holds its commands over the step, so its step is part of
    the closed loop.
    """
    rows: list[Sample] = []
    stride = 1
    marks = breakpoints(sim)
    k = 0
    n_steps = 0
    rail_dt = rail_dt if rail_dt is not None else RAIL_FRACTION * dt
    scale = dt / DEFAULT_DT
    next_progress = 0.0
    bound = StepBound(sim)
    burnout = sim.model.motor.burnout_time
    while sim.phase != LANDED and sim.t < max_time:
        if until == "apogee" and sim.record.t_apogee is not None:
            break
        if sim.phase == RAIL and sim.t > burnout and sim.s[sv.U] <= 0.0:
            sim.events.append(Event(sim.t, "rail_stuck", "at rest on the rail after burnout"))
            break
        if n_steps >= MAX_STEPS:
            sim.events.append(Event(sim.t, "step_limit", f"{MAX_STEPS} steps"))
            break
        if sim.phase == RAIL:
            h = min(rail_dt, _rail_exit_step(sim))
        elif sim.last is None:
            h = dt
        elif sim.phase == DESCENT and sim.record.t_apogee is not None and descent_dt:
            h = _long_descent_step(sim, descent_dt * scale, scale)
        elif sim.phase == DESCENT:
            h = min(dt, _descent_bound(sim))
        elif free_dt and controller is None:
            h = _free_step(sim, bound, free_dt * scale, scale)
        else:
            h = min(dt, bound(sim.last))
        while k < len(marks) and marks[k] <= sim.t + 1e-12:
            k += 1
        if k < len(marks) and marks[k] < sim.t + h:
            h = marks[k] - sim.t
        for t_event in sim.pending_times():
            if t_event < sim.t + h:
                h = t_event - sim.t
        commands = controller(sim.t, sim.s) if controller is not None else None
        t0 = sim.t
        try:
            sim.step(h, commands)
        except (ArithmeticError, ValueError) as exc:  # inf or nan met in the physics
            raise FlightDiverged(t0, f"{type(exc).__name__}: {exc}") from None
        check_state(sim)
        n_steps += 1
        last = sim.last
        if last is not None:
            if on_step is not None:
                on_step(last)
            if record and n_steps % stride == 0:
                rows.append(last)
                if len(rows) >= max_rows:
                    rows = rows[1::2]
                    stride *= 2
        if progress is not None and sim.t >= next_progress:
            progress(sim)
            next_progress = sim.t + 5.0
    if record and stride > 1 and sim.last is not None and rows and rows[-1] is not sim.last:
        rows.append(sim.last)
    return rows

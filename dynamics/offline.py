"""Offline flight: the same physics, its steps chosen by an error estimate.

Each step is a Dormand-Prince 5(4) step (``Simulation.try_step``) whose length follows
its own error estimate against a relative tolerance ``rtol`` of the state: a step whose
error is beyond it is refused and flown again shorter, so a fast motion (a spin, coning,
a chute's opening, a light rocket's small inertia) shortens the steps by itself
(docs/equations.md, "Step control and the energy audit"). Steps also end exactly at
thrust-curve breakpoints, ignition and burnout (no step straddles a kink of the thrust
curve), at chute timers, just past the rail's end, the altitude triggers and the ground;
the state-dependent events (rail exit, apogee, landing) are located inside the step by
interpolation (cubic Hermite for apogee). ``fixed_step`` flights (and the real-time loop)
take classical RK4 steps of a fixed length instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from dynamics import state as sv
from dynamics.aero.derivatives import aero_derivatives
from dynamics.flight import DESCENT, FREE, LANDED, RAIL
from dynamics.integrators import step_exponent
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
        motions, margin = self.motions(row)
        rate = max(motions)[0] if motions else 0.0
        if rate <= 0.0:
            return math.inf
        # an unstable airframe's mode grows and then tumbles through high alpha, where the
        # linear rate above understates the loads: it keeps the conservative bound
        return (STABILITY if margin >= 0.0 else STABILITY_UNSTABLE) / rate

    def motions(self, row: Sample) -> tuple[tuple[tuple[float, str], ...], float]:
        """((rate in rad/s, which motion) for each of the motions above, the static margin
        in calibres) at the flight condition of ``row``; none below 1 m/s airspeed."""
        if row.airspeed < 1.0:
            return (), 0.0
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
        qsdv = qsd * self.d / (2.0 * row.airspeed)
        # the body rate itself: a spinning rocket's pitch and yaw modes turn at about p in
        # body axes (a canted-fin rocket at 20 rev/s needs a step under 20 ms)
        s = row.s
        return (
            (math.sqrt(k / iyy), OSCILLATION),
            (qsdv * cmq / iyy, "pitch damping"),
            (qsdv * clp / ixx, "roll damping"),
            (math.hypot(s[sv.P], s[sv.Q], s[sv.R]), SPIN),
        ), margin


OSCILLATION, SPIN = "pitch/yaw oscillation", "body rate"


# Largest lambda h of a fixed RK4 step (the HIL loop's): 0.3 rad a step for a motion
# that turns (an oscillation, a spin: RK4's phase error, ~(lambda h)^5 / 120 a step, adds
# up over the flight), 1.0 for one that decays (a damping rate: its error decays with it;
# RK4 is stable to 2.78).
FIXED_STEP_LIMITS = {OSCILLATION: 0.3, SPIN: 0.3}
FIXED_STEP_DAMPING_LIMIT = 1.0


def fixed_step_check(sim: Simulation, dt: float) -> str | None:
    """Whether classical RK4 at a fixed ``dt`` (the HIL loop's step) can follow this
    rocket: its flight to apogee (error-controlled, no controller) is scanned for the
    fastest rigid-body motions of ``StepBound``; the warning naming the worst one past its
    limit, else None. ``sim`` must not have flown yet: it is flown here."""
    bound = StepBound(sim)
    worst = (0.0, 0.0, 0.0, "")  # (rate h / limit, rate, t, what)

    def scan(row: Sample) -> None:
        nonlocal worst
        if row.phase != FREE:
            return
        for rate, what in bound.motions(row)[0]:
            share = rate * dt / FIXED_STEP_LIMITS.get(what, FIXED_STEP_DAMPING_LIMIT)
            if share > worst[0]:
                worst = (share, rate, row.t, what)

    try:
        fly(sim, until="apogee", record=False, on_step=scan, rtol=1e-4)
    except FlightDiverged:
        return None  # the run says so itself when it happens
    share, rate, t, what = worst
    if share <= 1.0:
        return None
    limit = FIXED_STEP_LIMITS.get(what, FIXED_STEP_DAMPING_LIMIT)
    return (
        f"the {1 / dt:g} Hz physics step may not follow this rocket: its {what} reaches "
        f"{rate:.0f} rad/s at t = {t:.1f} s (offline flight), {rate * dt:.2f} rad a step "
        f"where RK4 wants at most {limit:g}; raise [hil] rate_hz (run --rate) above "
        f"{rate / limit:.0f} Hz, or check [mass] inertia and the fins' cant"
    )


def _density(sim: Simulation) -> float:
    """Air density at the CG now (kg/m^3)."""
    return sim.model.density_at(sim.model.site.altitude + sim.altitude())


def _descent_bound(sim: Simulation) -> float:
    """Under a chute the velocity relaxes at rate rho V (CdA_total) / m; below the
    terminal speed (just after apogee) the rate grows as the body falls: it is taken at
    no less than the terminal speed sqrt(2 m g / (rho CdA)), lambda = sqrt(2 g rho CdA / m).
    """
    row = sim.last
    cda = sum(c.cd_area for c in sim.recovery.chutes()) + 0.5 * sim.model.sref
    rho = _density(sim)
    lam = rho * max(row.airspeed, 1.0) * cda / row.mass
    lam = max(lam, math.sqrt(2.0 * G0 * rho * cda / row.mass))
    return STABILITY / lam


# The error-controlled step (``fly``, docs/equations.md "Step control and the energy
# audit"): each step's Dormand-Prince error estimate, the RMS over the state's components
# each against its group's size (position, velocity, attitude, rates; at least 1 in SI
# units), is held to RTOL (per unit step below integrators.ERROR_STEP); a refused step is
# flown again at h * max(0.1, 0.9 (err/tol)^-k), an accepted one proposes the next by PI
# control (k = 1/5, 1/4 per unit step). Beside the error the step is held to:
# FREE_MAX_STEP in flight and DESCENT_MAX_STEP under a chute after apogee (both at
# DEFAULT_DT, in proportion to ``dt``), DP5_STABLE / lambda of the fastest rigid-body mode
# in free flight, a fifth of the shortest Dryden time constant L / V in turbulence (the
# gust is held over a step), the motor's breakpoints, chute timers, just past the rail's
# end, and just past every altitude the descent must meet exactly (an altitude trigger,
# the ground). Measured (tests/test_step_convergence.py): every shipped rocket and canted,
# spinning, light and heavy variants within 0.05 % in apogee and time to apogee of the
# same flight at fixed 0.5 ms RK4 steps.
RTOL = 1e-6  # the error-controlled step's relative tolerance (fly --rtol)
G0 = 9.80665  # m/s^2: standard gravity, for a terminal speed
MIN_STEP = 1e-7  # s: a step refused even this short means the physics cannot be followed
DEFAULT_DT = 0.02  # s: fly's step, at which the bounds below hold as they are
DESCENT_MAX_STEP = 2.0  # s at DEFAULT_DT
GUST_FRACTION = 0.2  # largest step as a share of the turbulence's L / V
CROSSING_MARGIN = 1e-3  # a crossing step overshoots its prediction by this share (+1 us)
FREE_MAX_STEP = 0.5  # s at DEFAULT_DT
RAIL_FRACTION = 1.0  # the rail step is dt times this: the exit is found within the step


def _gust_step(sim: Simulation, speed: float, scale: float) -> float:
    """In turbulence, GUST_FRACTION of the shortest Dryden time constant L / V (the gust is
    held over a step); without it no bound."""
    wind = sim.wind
    if wind is None or wind.model.turbulence_w20 <= 0.0:
        return math.inf
    lengths = dryden_parameters(max(sim.altitude(), 0.0), wind.model.turbulence_w20)[:3]
    return scale * GUST_FRACTION * min(lengths) / max(speed, MIN_AIRSPEED)


DP5_STABLE = 2.5  # largest lambda h of a rigid-body mode (Dormand-Prince is stable to ~3.3)


def _stable_step(bound: StepBound, row: Sample) -> float:
    """A free-flight step inside Dormand-Prince's stability region for the rocket's
    fastest rigid-body mode (its pitch/yaw frequency and damping rates, not the spin,
    which is a rotation and no stiffness): where a mode sits at rest (a symmetric rocket
    in still air) its error estimate is zero, and the step must not grow past where the
    mode would go unstable and rise out of the rounding."""
    motions = bound.motions(row)[0]
    lam = max((r for r, what in motions if what != SPIN), default=0.0)
    return DP5_STABLE / lam if lam > 0.0 else math.inf


def _crossing_step(sim: Simulation) -> float:
    """After apogee, a step that ends just past the next altitude the descent must meet
    exactly (an altitude trigger, the ground), at the present sink rate."""
    h = math.inf
    alt = sim.altitude()
    v_down = sim.velocity_ned()[2]
    if v_down > 0.0:
        for target in sim.altitudes_ahead():
            if target < alt:
                h = min(h, (alt - target) / v_down * (1.0 + CROSSING_MARGIN) + 1e-6)
    return h


def _reach(t: float, target: float) -> float:
    """The step from ``t`` whose end is ``target`` or the float just past it (never just
    short: a step ending 1e-16 s before burnout would see thrust there, and the next one a
    jump in the base drag as the power goes off)."""
    h = target - t
    while t + h < target:
        h = math.nextafter(h, math.inf)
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
    rtol: float = RTOL,
) -> list[Sample]:
    """Fly until ``apogee`` or ``ground`` (or ``max_time``); return the logged samples.

    Bounded: at most ``max_time`` s of flight and ``MAX_STEPS`` steps; a rocket resting on
    the rail after burnout ends the flight ("rail_stuck" event). The rows kept are every
    step's up to ``max_rows``; a longer flight keeps every 2nd, 4th... step (the last
    always), so memory stays bounded. ``on_step`` sees every step's sample (for figures
    that must not depend on the thinning, e.g. ``FlightStats.update``). A flight the
    integration loses (a state not finite, beyond 30 km/s, or a step refused down to
    ``MIN_STEP``) raises ``FlightDiverged``.

    The steps are error-controlled (see the comment above ``RTOL``): each within ``rtol``
    of the state, at most ``rail_dt`` (default ``dt``) on the rail, ``free_dt`` in flight
    and ``descent_dt`` under a chute after apogee, both in proportion to ``dt`` / 0.02 s.
    With a ``controller`` its commands are sampled every ``dt`` and held in between, so
    its rate is part of the closed loop while the steps still follow the error.
    ``free_dt=None`` flies classical RK4 steps of ``dt`` instead (below the stability
    bound of the rigid-body modes; under a chute below its own, and of ``descent_dt``
    after apogee where that is given): a trajectory sampled at a fixed rate, and the
    fixed-step reference of the convergence tests.
    """
    rows: list[Sample] = []
    stride = 1
    marks = breakpoints(sim)
    k = 0
    n_steps = 0
    rail_dt = rail_dt if rail_dt is not None else RAIL_FRACTION * dt
    scale = dt / DEFAULT_DT
    fixed = free_dt is None
    bound = StepBound(sim)
    h_next = rail_dt  # the error control's proposal
    t_control = -math.inf  # when the controller is sampled next
    held: tuple[float, tuple[float, ...]] | None = None  # (t, commands) sampled there
    err_prev, rejected = 1.0, False
    n_taken = 0
    next_progress = 0.0
    burnout = sim.model.motor.burnout_time
    model = sim.model
    while sim.phase != LANDED and sim.t < max_time:
        if until == "apogee" and sim.record.t_apogee is not None:
            break
        if sim.model is not model:  # a stage dropped away: the new body's breakpoints
            model = sim.model
            marks, k, bound = breakpoints(sim), 0, StepBound(sim)
            burnout = model.motor.burnout_time
        if sim.phase == RAIL and sim.t > burnout and sim.s[sv.U] <= 0.0:
            sim.events.append(Event(sim.t, "rail_stuck", "at rest on the rail after burnout"))
            break
        if n_steps >= MAX_STEPS:
            sim.events.append(Event(sim.t, "step_limit", f"{MAX_STEPS} steps"))
            break
        after_apogee = sim.record.t_apogee is not None
        if sim.phase == RAIL:
            h_max = min(rail_dt, _rail_exit_step(sim))
        elif sim.last is None:
            h_max = dt
        elif fixed and sim.phase == DESCENT:
            h_fixed = descent_dt if after_apogee and descent_dt else dt
            h_max = min(h_fixed, _descent_bound(sim))
        elif fixed:
            h_max = min(dt, bound(sim.last))
        else:
            under_chute = sim.phase == DESCENT and after_apogee and descent_dt
            h_max = (descent_dt if under_chute else free_dt) * scale
            h_max = min(h_max, _gust_step(sim, max(sim.last.airspeed, 1.0), scale))
            if sim.phase == FREE:
                h_max = min(h_max, _stable_step(bound, sim.last))
            if after_apogee:
                h_max = min(h_max, _crossing_step(sim))
        while k < len(marks) and marks[k] <= sim.t + 1e-12:
            k += 1
        if k < len(marks) and marks[k] < sim.t + h_max:
            h_max = _reach(sim.t, marks[k])
        for t_event in sim.pending_times():
            if t_event < sim.t + h_max:
                h_max = _reach(sim.t, t_event)
        commands = None
        if controller is not None:
            if sim.t >= t_control - 1e-9:  # sampled once per instant, a refused step or not
                if held is None or held[0] != sim.t:
                    held = (sim.t, controller(sim.t, sim.s))
                commands = held[1]
                t_control = sim.t + dt
            if not fixed:
                h_max = min(h_max, t_control - sim.t)
        t0 = sim.t
        n_steps += 1
        if fixed:
            try:
                sim.step(h_max, commands)
            except (ArithmeticError, ValueError) as exc:  # inf or nan met in the physics
                raise FlightDiverged(t0, f"{type(exc).__name__}: {exc}") from None
        else:
            h = min(h_next, h_max)
            order = step_exponent(h)
            try:
                ratio = sim.try_step(h, rtol, commands)
            except (ArithmeticError, ValueError) as exc:  # the state itself is lost
                raise FlightDiverged(t0, f"{type(exc).__name__}: {exc}") from None
            if ratio > 1.0:
                if h <= MIN_STEP:
                    raise FlightDiverged(
                        t0,
                        f"the step control cannot follow it: a {h:.1e} s step's error is "
                        f"{ratio:.3g} times its tolerance",
                    )
                h_next = max(MIN_STEP, h * max(0.1, 0.9 * ratio**-order))
                rejected = True
                if commands is not None:
                    t_control = t0  # the same instant again
                continue
            # PI control (Gustafsson): the last accepted error damps the proposal's swings
            r = max(ratio, 1e-4)
            grow = min(5.0, max(0.2, 0.9 * r ** (-0.85 * order) * err_prev ** (0.2 * order)))
            if rejected:
                grow = min(grow, 1.0)
            err_prev = r
            # a step cut short by a bound says little about the next: keep the proposal
            h_next = max(h * grow, h_next) if h < h_next else h * grow
            rejected = False
        n_taken += 1
        check_state(sim)
        last = sim.last
        if last is not None:
            if on_step is not None:
                on_step(last)
            if record and n_taken % stride == 0:
                rows.append(last)
                if len(rows) >= max_rows:
                    rows = rows[1::2]
                    stride *= 2
        if progress is not None and sim.t >= next_progress:
            progress(sim)
            next_progress = sim.t + 5.0
    if record and stride > 1 and sim.last is not None and rows and rows[-1] is not sim.last:
        rows.append(sim.last)
    if sim.staging is not None and until == "ground":
        # each stage that dropped away: its own flight to the ground, from its separation
        for body in sim.staging.dropped:
            if body.sim.phase != LANDED and not body.rows:
                body.rows = fly(
                    body.sim,
                    "ground",
                    dt,
                    rail_dt,
                    None,
                    max_time,
                    None,
                    record,
                    None,
                    max_rows,
                    descent_dt,
                    free_dt,
                    rtol,
                )
    return rows

"""``fly``'s grown steps against the dt -> 0 flight, found by convergence.

``fly(dt=...)`` scales every step bound (rail, free flight, descent) with dt / 0.02 s, so
a smaller dt refines the whole flight. The dt -> 0 limit is estimated by the 2.5 ms and
1.25 ms flights: RK4's global error goes as h^4 where the solution is smooth, and at
worst as h where an event is located by interpolation, so halving the step at least
halves the error: the 1.25 ms flight is within |f(2.5 ms) - f(1.25 ms)| = D of the
limit. Measured on the high-power rocket: D = 2e-7 of the apogee and 2 mm of the landing
point, far inside the tolerances, which therefore bound the default flight's own error.
Turbulence is off: each step size draws another gust realisation, so only the mean
flight has a step-independent limit (the turbulent case is checked statistically in the
README).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from dynamics.offline import fly
from hil.config import load_rocket
from hil.flight_setup import build_simulation

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def _calm(name: str, wind_speed: float | None = None):
    r = load_rocket(CONFIGS / f"{name}.toml")
    wind = dataclasses.replace(r.wind, turbulence_w20=0.0)
    if wind_speed is not None:
        wind = dataclasses.replace(wind, speed=wind_speed)
    return dataclasses.replace(r, wind=wind)


def _fly(rocket, **kw):
    sim = build_simulation(rocket, seed=1)
    steps = [0]

    def count(_row):
        steps[0] += 1

    fly(sim, record=False, on_step=count, **kw)
    rec = sim.record
    return rec.apogee_m, rec.landing_ne, rec.t_landing, steps[0]


CASES = [
    ("highpower-transonic", None),  # its 4 m/s log-profile wind
    ("highpower-transonic", 6.0),  # the steady 6 m/s
    ("model-subsonic", None),  # a chute out before apogee (the drogue at burnout + 3 s)
]


@pytest.mark.parametrize(("name", "wind"), CASES)
def test_default_step_is_within_tolerance_of_the_converged_flight(name, wind):
    rocket = _calm(name, wind)
    apo, land, t_land, steps = _fly(rocket)
    apo_a, land_a, t_a, _ = _fly(rocket, dt=0.0025)
    apo_b, land_b, t_b, fine_steps = _fly(rocket, dt=0.00125)
    # the reference pair agrees far inside the tolerances: the reference is the limit
    d_apo = abs(apo_a - apo_b) / apo_b
    d_land = math.dist(land_a, land_b)
    assert d_apo < 2e-5 and d_land < 0.05, (d_apo, d_land)
    # the default flight: apogee within 0.01 % (the aim is 0.05 %; measured 0.0023 %,
    # 0.0027 % and 0.0017 %), landing within 0.5 m (measured 0.04, 0.11 and 0.003 m
    # after 1.5 km, 1.9 km and 0.1 km of drift) and 0.05 s
    assert abs(apo - apo_b) / apo_b < 1e-4 + d_apo
    assert math.dist(land, land_b) < 0.5 + d_land
    assert abs(t_land - t_b) < 0.05
    # every bound scales with dt: a sixteenth of the step, about 16 times the steps
    # (measured 15.4 on the high-power rocket; fewer where events fix some steps)
    assert steps * 10 < fine_steps


def test_the_default_takes_a_quarter_of_the_fixed_step_flight():
    # the fixed step: 2 ms on the rail, 20 ms in free flight (free_dt=None), the descent
    # grown as by default: 1,985 steps; the grown free-flight step: 464 (measured)
    rocket = _calm("highpower-transonic")
    *_, grown = _fly(rocket)
    *_, fixed = _fly(rocket, rail_dt=0.002, free_dt=None)
    assert grown * 3 < fixed


def test_a_larger_dt_keeps_the_stability_bounds():
    # dt 0.2 s scales the accuracy bounds up tenfold but not the stability bounds (the
    # rigid-body modes at lambda h <= 1.6, the chute's relaxation likewise): the flight
    # stays bounded and near the converged one (measured: apogee 0.0006 %, landing 5 m)
    rocket = _calm("highpower-transonic")
    apo, land, _, _ = _fly(rocket, dt=0.2)
    apo_ref, land_ref, _, _ = _fly(rocket, dt=0.0025)
    assert abs(apo - apo_ref) / apo_ref < 1e-3
    assert math.dist(land, land_ref) < 20.0


def test_max_alpha_takes_the_cut_at_20_mps_inside_a_step():
    # near apogee alpha grows as the airspeed falls; max_alpha_deg counts it above 20 m/s.
    # A step from 30 m/s at 5 deg to 10 m/s at 15 deg crosses 20 m/s halfway in airspeed:
    # alpha there is 5 + 0.5 (15 - 5) = 10 deg, whatever the step's length (a fixed 20 ms
    # step would have sampled just above the cut)
    import math as m

    from dynamics.simulation import Sample
    from dynamics.summary import FlightStats

    sim = build_simulation(_calm("highpower-transonic"))
    stats = FlightStats(sim)
    state = tuple(sim.s)

    def row(t, airspeed, alpha_deg):
        a = m.radians(alpha_deg)
        return Sample(t, state, "free", (), (), 7.0, 1.0, 0.0, airspeed, 0.1, a, 0.0, 1.0, 0, 0, 0)

    stats.update(row(28.0, 30.0, 5.0))
    stats.update(row(28.5, 10.0, 15.0))
    assert stats.max_alpha == pytest.approx(10.0, abs=1e-9)

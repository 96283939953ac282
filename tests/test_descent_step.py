"""The offline descent step: larger steps under a chute, converged to the small-step flight.

Under a chute (after apogee) ``fly`` lets the error-controlled step grow up to
``descent_dt`` (2 s by default) and ends it on the altitude trigger and on the ground.
The reference here is the same flight with the descent step held to 0.01 s: the
Dormand-Prince step's local error goes as h^6 (the body is a point mass relaxing at
lambda = rho V CdA / m <= 3.3 /s, lambda h <= 0.033), so it stands for dt -> 0. The
ascent is not touched, so the apogee must be bit for bit the default flight's.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from dynamics.offline import fly
from hil.config import load_rocket
from hil.config.flight_setup import build_simulation

ROCKET = Path(__file__).resolve().parent.parent / "configs" / "highpower-transonic.toml"


def _calm_rocket():
    # turbulence off: a gust realisation is drawn per step, so only the mean flight has a
    # step-independent limit to converge to
    r = load_rocket(ROCKET)
    return dataclasses.replace(r, wind=dataclasses.replace(r.wind, turbulence_w20=0.0))


def _fly(rocket, **kw):
    sim = build_simulation(rocket, seed=1)
    steps = []
    fly(sim, record=False, on_step=lambda row: steps.append(row.phase), **kw)
    return sim.record, steps


@pytest.fixture(scope="module")
def flights():
    rocket = _calm_rocket()
    return {
        "long": _fly(rocket),  # the default descent step
        "ref": _fly(rocket, descent_dt=0.01),
    }


def test_landing_converges_to_the_small_step_flight(flights):
    long, _ = flights["long"]
    ref, _ = flights["ref"]
    # tolerance: 10 cm and 5 ms over a 230 s, 1.5 km drift, the error-controlled step's
    # tolerance of 1e-6 of the state a step over ~150 steps: 1.5 km x 1.5e-4 = 0.2 m at
    # the very worst, errors of one sign; the main fires within 2 ms of its crossing
    dn = long.landing_ne[0] - ref.landing_ne[0]
    de = long.landing_ne[1] - ref.landing_ne[1]
    assert math.hypot(dn, de) < 0.1
    assert abs(long.t_landing - ref.t_landing) < 0.005
    assert abs(long.chute_fired["main"] - ref.chute_fired["main"]) < 0.002


def test_apogee_and_ascent_unchanged(flights):
    long, _ = flights["long"]
    ref, _ = flights["ref"]
    assert long.apogee_m == ref.apogee_m
    assert long.t_apogee == ref.t_apogee
    assert long.chute_fired["drogue"] == ref.chute_fired["drogue"]


def test_descent_takes_a_tenth_of_the_steps(flights):
    # the reference's 0.01 s steps over ~230 s of descent: ~23,000; the default's follow
    # the error up to 2 s
    _, long_steps = flights["long"]
    _, ref_steps = flights["ref"]
    assert long_steps.count("descent") * 10 < ref_steps.count("descent")
    assert long_steps.count("free") == ref_steps.count("free")


def test_main_fires_at_its_altitude():
    # the step ends just past 400 m (0.1 % past the predicted crossing time): the main
    # fires within a few centimetres below it; a fixed 0.02 s step under a 30 m/s drogue
    # fires it anywhere down to 0.6 m below
    for fixed, low in ((False, 0.05), (True, 0.7)):
        sim = build_simulation(_calm_rocket(), seed=1)
        out = []

        def watch(_row, sim=sim, out=out):
            if "main" in sim.record.chute_fired and not out:
                out.append(sim.altitude())  # the end of the step that fired it

        kw = {"free_dt": None, "descent_dt": None} if fixed else {"descent_dt": 1.0}
        fly(sim, record=False, on_step=watch, **kw)
        assert 400.0 - low < out[0] <= 400.0, (fixed, out[0])


def test_a_tighter_tolerance_refines_the_descent_too(flights):
    # rtol 1e-8 instead of 1e-6: the landing moves toward the reference, within 2 cm and
    # 1 ms of it (a hundredth of the default's tolerance, 5th order: 100^(1/5) = 2.5 times
    # shorter steps, errors down ~100 times)
    tight, tight_steps = _fly(_calm_rocket(), rtol=1e-8)
    _, long_steps = flights["long"]
    ref, _ = flights["ref"]
    assert tight_steps.count("descent") > long_steps.count("descent")
    dn = tight.landing_ne[0] - ref.landing_ne[0]
    de = tight.landing_ne[1] - ref.landing_ne[1]
    assert math.hypot(dn, de) < 0.02 and abs(tight.t_landing - ref.t_landing) < 0.001

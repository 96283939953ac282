"""The offline descent step: larger steps under a chute, converged to the small-step flight.

Under a chute (after apogee) ``fly`` lets the step grow up to ``descent_dt`` (2 s by
default) where the error allows and ends it on the altitude trigger and on the ground.
The reference here is the same flight with the descent step held to 0.01 s: RK4's global
error goes as h^4, so from the 1 s flight's error E the 0.01 s reference is off by about
E (0.01 / 2)^4 = 6e-10 E (measured on this rocket: 0.004 s and 0.001 s references agree
to 5e-9 s and 4e-5 m), i.e. it stands for dt -> 0. The ascent is not touched, so the
apogee must be bit for bit the fixed-descent flight's.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from dynamics.offline import fly
from hil.config import load_rocket
from hil.flight_setup import build_simulation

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
        "fixed": _fly(rocket, descent_dt=None),  # the descent at fly's dt (0.02 s)
    }


def test_landing_converges_to_the_small_step_flight(flights):
    long, _ = flights["long"]
    ref, _ = flights["ref"]
    # tolerance: 10 cm and 5 ms over a 230 s, 1.5 km drift (measured 4.2 cm and 2.0 ms at
    # lambda h <= 1.6 and 2 s; 1.4 cm and 0.7 ms at the earlier 0.8 and 1 s, for twice
    # the descent steps); the fixed 0.02 s step is off by 0.22 m and 34 ms (its main fires
    # at the first step end below 400 m), so the long step is both faster and closer
    dn = long.landing_ne[0] - ref.landing_ne[0]
    de = long.landing_ne[1] - ref.landing_ne[1]
    assert math.hypot(dn, de) < 0.1
    assert abs(long.t_landing - ref.t_landing) < 0.005
    assert abs(long.chute_fired["main"] - ref.chute_fired["main"]) < 0.002


def test_apogee_and_ascent_unchanged(flights):
    long, _ = flights["long"]
    fixed, _ = flights["fixed"]
    assert long.apogee_m == fixed.apogee_m
    assert long.t_apogee == fixed.t_apogee
    assert long.chute_fired["drogue"] == fixed.chute_fired["drogue"]


def test_descent_takes_a_tenth_of_the_steps(flights):
    _, long_steps = flights["long"]
    _, fixed_steps = flights["fixed"]
    assert long_steps.count("descent") * 10 < fixed_steps.count("descent")
    assert long_steps.count("free") == fixed_steps.count("free")


def test_main_fires_at_its_altitude():
    # the step ends just past 400 m (0.1 % past the predicted crossing time): the main
    # fires within a few centimetres below it; a fixed 0.02 s step under a 30 m/s drogue
    # fires it anywhere down to 0.6 m below
    for descent_dt, low in ((1.0, 0.05), (None, 0.7)):
        sim = build_simulation(_calm_rocket(), seed=1)
        out = []

        def watch(_row, sim=sim, out=out):
            if "main" in sim.record.chute_fired and not out:
                out.append(sim.altitude())  # the end of the step that fired it

        fly(sim, record=False, on_step=watch, descent_dt=descent_dt)
        assert 400.0 - low < out[0] <= 400.0, (descent_dt, out[0])


def test_a_smaller_dt_refines_the_descent_too(flights):
    # every descent bound scales with dt / 0.02 s: halving dt about doubles the descent
    # steps (the crossing steps near the trigger and the ground do not scale: "about")
    # and the landing stays near the reference: within 0.1 m and 0.01 s of descent time,
    # looser than above because the 0.01 s ascent is not the reference's 0.02 s one (its
    # lift-off and apogee differ by a millisecond and centimetres: the main fires 9 ms off)
    half, half_steps = _fly(_calm_rocket(), dt=0.01)
    _, long_steps = flights["long"]
    ref, _ = flights["ref"]
    ratio = half_steps.count("descent") / long_steps.count("descent")
    assert 1.7 < ratio < 2.3
    dn = half.landing_ne[0] - ref.landing_ne[0]
    de = half.landing_ne[1] - ref.landing_ne[1]
    descent, ref_descent = half.t_landing - half.t_apogee, ref.t_landing - ref.t_apogee
    assert math.hypot(dn, de) < 0.1 and abs(descent - ref_descent) < 0.01

"""The envelope users fly, as variants of the shipped rockets: fin cant and roll offset,
static margin, mass (light to heavy), short and long burns, chutes or none.

``variant(base, ...)`` returns a ``RocketFile`` changed from a shipped one through its
validated dataclasses; ``flight(rocket, reference=...)`` flies it by default (the error
control) or at the fixed 0.5 ms RK4 reference and returns the figures compared.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from dynamics.offline import fly
from dynamics.summary import FlightStats
from hil.config import load_rocket
from hil.config.flight_setup import build_simulation

ROOT = Path(__file__).resolve().parent.parent
BASES = {
    "highpower": ROOT / "configs" / "highpower-transonic.toml",
    "canard": ROOT / "configs" / "canard-controlled.toml",
    "model": ROOT / "configs" / "model-subsonic.toml",
    "light": ROOT / "tests" / "fixtures" / "light-3fnc.toml",
}
REFERENCE_DT = 0.0005  # s: the fixed RK4 step of the reference flights ...
# ... and under a chute after apogee, where the body is a point mass relaxing at rate
# lambda = rho V CdA / m <= 3.3 /s (a 6 m/s main): lambda h <= 0.033, RK4's error
# (lambda h)^5 / 120 = 3e-10 a step
REFERENCE_DESCENT_DT = 0.01


def base(name: str, wind_speed: float = 0.0):
    """A base rocket in steady wind (no turbulence: each step size would draw another
    gust realisation, so only a steady flight has a step-independent limit)."""
    r = load_rocket(BASES[name])
    return dataclasses.replace(
        r, wind=dataclasses.replace(r.wind, turbulence_w20=0.0, speed=wind_speed)
    )


def variant(
    rocket,
    cant_deg: float = 0.0,
    roll_offset_deg: float = 0.0,
    margin_cal: float | None = None,
    mass_scale: float = 1.0,
    burn_scale: float = 1.0,
    chutes: bool = True,
):
    """``rocket`` with its fixed fins canted by ``cant_deg`` and turned by
    ``roll_offset_deg``, its structure's mass and inertia times ``mass_scale``, its
    thrust curve stretched in time by ``burn_scale`` at the same impulse, its structure
    CG moved so the lift-off static margin at Mach 0.3 is ``margin_cal``, its chutes
    kept or removed."""
    from dynamics.aero.model import AeroModel

    fins = tuple(
        f
        if f.movable
        else dataclasses.replace(
            f, cant_deg=f.cant_deg + cant_deg, roll_offset_deg=f.roll_offset_deg + roll_offset_deg
        )
        for f in rocket.airframe.fins
    )
    airframe = dataclasses.replace(rocket.airframe, fins=fins)
    st = rocket.structure
    st = dataclasses.replace(
        st,
        mass=st.mass * mass_scale,
        inertia=tuple(tuple(x * mass_scale for x in row) for row in st.inertia),
    )
    motor = rocket.motor
    if burn_scale != 1.0:
        motor = dataclasses.replace(
            motor, thrust=tuple((t * burn_scale, f / burn_scale) for t, f in motor.thrust)
        )
    if margin_cal is not None:
        # x_cg = (m_s x_s + m_m x_m) / m at lift-off: solve for the structure's x_s
        x_cp = AeroModel(airframe).x_cp(0.3)
        m_m = motor.propellant_mass + motor.dry_mass
        x_cg = x_cp - margin_cal * airframe.diameter
        x_s = (x_cg * (st.mass + m_m) - m_m * motor.position) / st.mass
        st = dataclasses.replace(st, cg=x_s)
    out = dataclasses.replace(rocket, airframe=airframe, structure=st, motor=motor)
    if not chutes:
        out = dataclasses.replace(
            out, recovery=dataclasses.replace(rocket.recovery, drogue=None, main=None)
        )
    return out


def flight(rocket, until: str = "apogee", reference: bool = False, **kw) -> dict:
    """Fly ``rocket`` by default (or at the fixed reference step) and return its figures:
    apogee, time to apogee, landing point and time, the energy audit, the steps taken."""
    sim = build_simulation(rocket, seed=1)
    stats = FlightStats(sim)
    steps = [0]

    def on(row):
        steps[0] += 1
        stats.update(row)

    if reference:
        kw = dict(
            dt=REFERENCE_DT,
            rail_dt=REFERENCE_DT,
            free_dt=None,
            descent_dt=REFERENCE_DESCENT_DT,
            **kw,
        )
    fly(sim, until=until, record=False, on_step=on, **kw)
    rec = sim.record
    out = stats.result()
    out["steps"] = steps[0]
    out["landing_ne"] = rec.landing_ne if rec.t_landing is not None else None
    return out


def agreement(a: dict, ref: dict) -> dict:
    """The default flight's differences from the reference: relative in apogee and time
    to apogee, and the landing point's distance relative to its distance from the pad
    (or in metres where it lands within 500 m)."""
    out = {
        "apogee": abs(a["apogee_m"] - ref["apogee_m"]) / ref["apogee_m"],
        "t_apogee": abs(a["t_apogee_s"] - ref["t_apogee_s"]) / ref["t_apogee_s"],
    }
    if ref.get("landing_ne") is not None and a.get("landing_ne") is not None:
        miss = math.dist(a["landing_ne"], ref["landing_ne"])
        out["landing_m"] = miss
        out["landing_rel"] = miss / max(math.hypot(*ref["landing_ne"]), 1e-9)
    return out

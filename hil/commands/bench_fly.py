"""`bench`'s offline flights: `fly`'s time to apogee and its error against the same flight
at fixed 0.5 ms RK4 steps, for the shipped examples, canted too."""

from __future__ import annotations

import dataclasses
import time

REFERENCE_DT = 0.0005  # s: the fixed RK4 step of the reference flight

# (name, shipped file, tail cant in deg added to every fixed fin set)
EXAMPLES = (
    ("highpower", "highpower-transonic.toml", 0.0),
    ("highpower-cant0.2", "highpower-transonic.toml", 0.2),
    ("highpower-cant2", "highpower-transonic.toml", 2.0),
    ("canard", "canard-controlled.toml", 0.0),
    ("model", "model-subsonic.toml", 0.0),
    ("model-cant1", "model-subsonic.toml", 1.0),
)


def canted(rocket, cant_deg: float):
    """``rocket`` in calm air (turbulence off: each step would draw another gust) with
    ``cant_deg`` added to the cant of every fixed fin set."""
    fins = tuple(
        f if f.movable else dataclasses.replace(f, cant_deg=f.cant_deg + cant_deg)
        for f in rocket.airframe.fins
    )
    return dataclasses.replace(
        rocket,
        airframe=dataclasses.replace(rocket.airframe, fins=fins),
        wind=dataclasses.replace(rocket.wind, turbulence_w20=0.0),
    )


def fly_to_apogee(rocket, **kw) -> tuple[float, float, float, int]:
    """(wall s, apogee m, time to apogee s, steps) of one flight, setup included."""
    from dynamics.offline import fly
    from hil.config.flight_setup import build_simulation

    steps = [0]

    def count(_row) -> None:
        steps[0] += 1

    t0 = time.perf_counter()
    sim = build_simulation(rocket)
    fly(sim, until="apogee", record=False, on_step=count, **kw)
    wall = time.perf_counter() - t0
    return wall, sim.record.apogee_m, sim.record.t_apogee, steps[0]


def reference(rocket, dt: float = REFERENCE_DT) -> tuple[float, float, float, int]:
    """The same flight at fixed ``dt`` (0.5 ms) RK4 steps."""
    return fly_to_apogee(rocket, dt=dt, rail_dt=dt, free_dt=None, descent_dt=None)


def examples(names: list[str], progress) -> list[dict]:
    """Each example's default flight (the median of 3) against its reference."""
    import statistics

    from hil.config.configs_path import shipped_config
    from hil.openrocket.rocket_source import load_rocket

    out = []
    for name, file, cant in EXAMPLES:
        if name not in names:
            continue
        progress(f"fly {name} to apogee, and at fixed {REFERENCE_DT * 1e3:g} ms steps ...")
        rocket = canted(load_rocket(shipped_config(file)), cant)
        runs = [fly_to_apogee(rocket) for _ in range(3)]
        wall = statistics.median(r[0] for r in runs)
        _, apogee, t_apogee, steps = runs[0]
        _, ref_apogee, ref_t, ref_steps = reference(rocket)
        out.append(
            {
                "example": name,
                "config": file,
                "cant_deg_added": cant,
                "wall_s": wall,
                "steps": steps,
                "apogee_m": apogee,
                "t_apogee_s": t_apogee,
                "reference_apogee_m": ref_apogee,
                "reference_t_apogee_s": ref_t,
                "reference_steps": ref_steps,
                "apogee_error_pct": 100.0 * abs(apogee - ref_apogee) / ref_apogee,
                "t_apogee_error_pct": 100.0 * abs(t_apogee - ref_t) / ref_t,
            }
        )
    return out


def parse_names(text: str) -> list[str]:
    """``--examples``: all, none, or names from EXAMPLES separated by commas."""
    from hil.errors import UserError

    known = [e[0] for e in EXAMPLES]
    if text == "all":
        return known
    if text == "none":
        return []
    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in known]
    if bad:
        raise UserError(
            f"--examples {text!r}: unknown {', '.join(bad)}; expected all, none or some of "
            + ", ".join(known)
        )
    return names

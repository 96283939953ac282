"""Where the wind moves the landing point, phase by phase: rocket-hil against RocketPy.

    pip install -e '.[bench]'          # RocketPy: needed by this script only
    python benchmarks/wind_drift.py [ROCKET.toml] [--wind 6] [--from 270]
                                    [--profile constant] [--json]

Each tool flies the rocket file to the ground twice, in calm air and in the wind (the
file's profile replaced by ``--profile``, turbulence off), with the file's chutes; the
wind's effect on a phase is that phase's downwind displacement in the wind minus the same
in calm air, so everything the wind does not cause (the rail's tilt, RocketPy's Coriolis
force) drops out. Phases: the ascent (pad to apogee: weathercocking, and the air mass
carrying the rocket along), the drogue (apogee to the main's trigger), the main (its
trigger to the ground). RocketPy flies four ways: as shipped; with its free flight
starting after our rail travel (it frees the rocket when the upper button leaves the
rail, ours when the last one does); with that and the sign of its centre-of-mass offset
corrected (``fix_rocketpy_com``); and with all that and our chute convention
(``summed_main``). Beside the descents, the closed form of a chute in a steady wind: the
descent time at the terminal speed V_t(h) = sqrt(2 m g / (rho(h) CdA)), and a drift of
wind x time less the relaxation lag.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from rocketpy_compare import rocketpy_flight_factory, rocketpy_installed  # noqa: E402

from dynamics.offline import fly  # noqa: E402
from hil.config import load_rocket  # noqa: E402
from hil.config.flight_setup import build_simulation  # noqa: E402


def fix_rocketpy_com(rp) -> None:
    """RocketPy 1.13's default equations of motion (``u_dot_generalized``) take moments
    about the dry mass centre (CDM) and move them to the centre of mass with ``F x r_CM``,
    which needs r_CM from the CDM to the centre of mass. They are handed
    ``com_to_cdm_function``, the opposite vector (-(x_prop - x_cdm) m_prop / m: positive,
    i.e. forward, when the propellant sits aft), so during the burn the aerodynamic pitch
    moment acts about a point 2 |r_CM| ahead of the centre of mass: a static margin too
    large by 2 |r_CM| / d. ``nozzle_to_cdm`` runs the other way too. Both negated, as
    RocketPy's open issue #1186 and pull request #1196 propose."""
    rp.com_to_cdm_function = -1 * rp.com_to_cdm_function
    rp.nozzle_to_cdm = -rp.nozzle_to_cdm


def _downwind(from_deg: float) -> tuple[float, float]:
    r = math.radians(from_deg)
    return -math.cos(r), -math.sin(r)  # (north, east) unit vector the wind blows toward


def fly_ours(rocket) -> dict:
    """Our flight to the ground: times and (north, east) at the phase boundaries."""
    sim = build_simulation(rocket)
    rows = fly(sim, until="ground")
    ev = {e.name: e.t for e in sim.events}
    by_t = {r.t: r for r in rows}

    def at(t):
        r = by_t.get(t) or min(rows, key=lambda r: abs(r.t - t))
        return (r.s[0], r.s[1])

    rec = sim.record
    return {
        "rail_exit_speed": rec.rail_exit_speed,
        "t": {"apogee": rec.t_apogee, "main": ev["main_deploy"], "ground": rec.t_landing},
        "ne": {"apogee": at(rec.t_apogee), "main": at(ev["main_deploy"]), "ground": rec.landing_ne},
        "apogee_m": rec.apogee_m,
    }


def fly_rocketpy(rocket, same_rail_exit: bool, com_fix: bool) -> dict:
    """RocketPy's flight to the ground, the same figures."""
    run = rocketpy_flight_factory(rocket, until="ground", same_rail_exit=same_rail_exit)
    if com_fix:
        fix_rocketpy_com(run.rocket)
    f = run()
    main = next(t for t, chute in f.parachute_events if chute.name == "main")
    return {
        "rail_exit_speed": float(f.out_of_rail_velocity),
        "t": {"apogee": float(f.apogee_time), "main": float(main), "ground": float(f.t_final)},
        "ne": {
            "apogee": (float(f.y(f.apogee_time)), float(f.x(f.apogee_time))),
            "main": (float(f.y(main)), float(f.x(main))),
            "ground": (float(f.y_impact), float(f.x_impact)),
        },
        "apogee_m": float(f.apogee - rocket.launch.altitude),
    }


def summed_main(rocket):
    """The rocket with its main's drag area made the drogue's plus the main's: RocketPy
    flies the main alone once it is out, ours keeps the drogue (both on one shock cord)."""
    rec = rocket.recovery
    if rec.drogue is None or rec.main is None:
        return rocket
    main = replace(rec.main, cd_area=rec.main.cd_area + rec.drogue.cd_area)
    return replace(rocket, recovery=replace(rec, main=main))


def terminal_descent_time(rocket, cd_area: float, h_top: float, h_bottom: float) -> float:
    """Closed form: the time to fall from h_top to h_bottom (m above the pad) at the
    terminal speed V_t(h) = sqrt(2 m g / (rho(h) CdA)) of the burnt-out rocket, by the
    trapezoid rule over 1 m slices."""
    from hil.config.flight_setup import build_model

    model = build_model(rocket)
    m = model.mass.state(model.motor.burnout_time + 1.0)[0]
    n = max(1, int(h_top - h_bottom))
    total = 0.0
    prev = None
    for k in range(n + 1):
        h = h_bottom + (h_top - h_bottom) * k / n
        alt = rocket.launch.altitude + h
        rho = model.atmosphere.at(alt)[2]
        inv_v = 1.0 / math.sqrt(2.0 * m * model.gravity.at(alt) / (rho * cd_area))
        if prev is not None:
            total += 0.5 * (prev + inv_v) * (h_top - h_bottom) / n
        prev = inv_v
    return total


def phases(calm: dict, windy: dict, unit: tuple[float, float]) -> dict:
    """Each phase's duration in the wind and its downwind displacement less calm air's."""

    def along(d, a, b):
        (n0, e0), (n1, e1) = d["ne"].get(a, (0.0, 0.0)), d["ne"][b]  # "pad": the origin
        return (n1 - n0) * unit[0] + (e1 - e0) * unit[1]

    out = {}
    spans = (("ascent", "pad", "apogee"), ("drogue", "apogee", "main"), ("main", "main", "ground"))
    for name, a, b in spans:
        out[name] = {
            "drift_m": along(windy, a, b) - along(calm, a, b),
            "duration_s": windy["t"][b] - windy["t"].get(a, 0.0),
        }
    (n, e), (nc, ec) = windy["ne"]["ground"], calm["ne"]["ground"]
    out["landing_shift_m"] = math.hypot(n - nc, e - ec)
    out["rail_exit_speed_mps"] = windy["rail_exit_speed"]
    out["apogee_m"] = windy["apogee_m"]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rocket", nargs="?", default=str(ROOT / "configs/highpower-transonic.toml"))
    ap.add_argument("--wind", type=float, default=6.0, help="wind speed, m/s (default 6)")
    ap.add_argument("--from", dest="from_deg", type=float, default=270.0, help="from, deg")
    ap.add_argument("--profile", default="constant", help="wind profile (default constant)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if not rocketpy_installed():
        return 2
    base = load_rocket(args.rocket)

    def with_wind(speed):
        w = replace(
            base.wind,
            profile=args.profile,
            speed=speed,
            direction_deg=args.from_deg,
            turbulence_w20=0.0,
        )
        return replace(base, wind=w)

    calm, windy = with_wind(0.0), with_wind(args.wind)
    unit = _downwind(args.from_deg)
    tools = {
        "rocket-hil": fly_ours,
        "rocketpy": lambda r: fly_rocketpy(r, False, False),
        "rocketpy_same_rail_exit": lambda r: fly_rocketpy(r, True, False),
        "rocketpy_same_rail_exit_com_fixed": lambda r: fly_rocketpy(r, True, True),
        "rocketpy_same_rail_exit_com_fixed_chutes": lambda r: fly_rocketpy(
            summed_main(r), True, True
        ),
    }
    result = {"rocket": args.rocket, "wind_mps": args.wind, "from_deg": args.from_deg}
    result["profile"] = args.profile
    for name, run in tools.items():
        print(f"flying {name} ...", file=sys.stderr)
        result[name] = phases(run(calm), run(windy), unit)
    # closed forms of the descents: ours carries the body's zero-lift drag beside the chute
    from hil.config.flight_setup import build_model

    model = build_model(base)
    body_cda = model.drag.cd0(0.1, 2e6, False) * model.sref
    chutes = {c.name: c for c in base.recovery.chutes()}
    h_main = chutes["main"].altitude
    apogee = result["rocket-hil"]["apogee_m"]
    closed = {}
    drogue, main_cda = chutes["drogue"].cd_area, chutes["main"].cd_area
    # under the main ours keeps the drogue's drag (both out, as on one shock cord) and
    # the body's; RocketPy flies the main's drag area alone
    for name, extra, kept in (("rocket-hil", body_cda, drogue), ("rocketpy", 0.0, 0.0)):
        closed[name] = {
            "drogue_s": terminal_descent_time(base, drogue + extra, apogee, h_main),
            "main_s": terminal_descent_time(base, main_cda + kept + extra, h_main, 0.0),
        }
    result["closed_form_descent"] = closed
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(
        f"{Path(args.rocket).name}: {args.wind:g} m/s from {args.from_deg:g} deg, "
        f"{args.profile} profile; downwind drift caused by the wind (m), phase time (s)"
    )
    names = ("rail exit", "ascent", "drogue", "main", "landing")
    heads = zip(names, (9, 8, 15, 14, 8), strict=True)
    print(f"{'':42s} " + " ".join(f"{h:>{w}s}" for h, w in heads))
    for name in tools:
        p = result[name]
        print(
            f"{name:42s} {p['rail_exit_speed_mps']:7.2f}   {p['ascent']['drift_m']:8.1f} "
            f"{p['drogue']['drift_m']:7.1f} {p['drogue']['duration_s']:6.1f}s "
            f"{p['main']['drift_m']:6.1f} {p['main']['duration_s']:6.1f}s "
            f"{p['landing_shift_m']:8.1f}"
        )
    for name, c in closed.items():
        print(
            f"closed form, {name:23s} drogue {c['drogue_s']:6.1f} s, main {c['main_s']:5.1f} s "
            f"(terminal speed all the way; wind x time: {args.wind * c['drogue_s']:6.1f} m, "
            f"{args.wind * c['main_s']:5.1f} m)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

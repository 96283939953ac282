"""Fly one of our rocket files in RocketPy and in rocket-hil, in one process; compare.

    pip install -e '.[bench]'          # RocketPy: needed by this script only
    python benchmarks/rocketpy_compare.py [ROCKET.toml] [--runs N] [--dt S] [--json]

The RocketPy rocket is built from the same file: the nose, tube and boattail, the
trapezoidal fins, the dry mass, CG and inertia, the motor's thrust curve, masses and
grain envelope (one hollow grain burning from the inside out, as ours), the launch rail,
elevation and heading, the site's altitude and our standard atmosphere with the file's
temperature offset, the file's mean wind profile (sampled densely near the ground, where
a log profile bends), and our zero-lift drag (power off and on, tabulated against Mach
at the Reynolds number of each Mach at the pad). Turbulence is off in both. Timed:
RocketPy's ``Flight()`` to apogee (its default tolerances), and ours,
``build_simulation`` plus ``fly`` to apogee (the figure of ``rocket-hil bench``); each
the median of ``--runs`` runs. Printed: both apogees, their difference, both times and
the ratio ours / RocketPy. ``benchmarks/wind_drift.py`` flies both to the ground.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dynamics.aero.drag import zero_lift_drag  # noqa: E402
from dynamics.atmosphere import Atmosphere  # noqa: E402
from dynamics.offline import fly  # noqa: E402
from dynamics.wind import WindField  # noqa: E402
from hil.config import load_rocket  # noqa: E402
from hil.config.flight_setup import build_simulation  # noqa: E402

# RocketPy's nose kinds for ours (a tangent ogive is RocketPy's "ogive")
NOSE_KIND = {"ogive": "ogive", "cone": "conical", "conical": "conical", "vonkarman": "von karman"}


def profile_heights() -> list[float]:
    """Heights above the pad (m) at which the atmosphere and the mean wind are handed to
    RocketPy, which interpolates linearly between them: dense near the ground, where a log
    or power profile bends most (every 250 m alone would give a log profile's 5.2 m/s at
    5 m AGL as 0.2 m/s, the wind the rocket meets as it leaves the rail), then every 250 m."""
    near = [0.0, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 50.0]
    return near + [75.0, 100.0, 150.0, 200.0] + [float(h) for h in range(250, 20001, 250)]


def rocketpy_flight_factory(rocket, until: str = "apogee", same_rail_exit: bool = False):
    """A function that runs RocketPy's Flight() on the file's rocket, to ``apogee`` or to
    the ``ground`` (then with the file's chutes: see ``add_chutes``). ``same_rail_exit``:
    RocketPy's rail lengthened so that its free flight starts where ours does."""
    from rocketpy import Environment, Flight, Rocket, SolidMotor

    af, ms, mo, site = rocket.airframe, rocket.structure, rocket.motor, rocket.launch
    atm = Atmosphere(rocket.environment.temperature_offset)
    heights = [site.altitude + dz for dz in profile_heights()]
    wind = WindField(replace(rocket.wind, turbulence_w20=0.0), 0)
    env = Environment(latitude=site.latitude, longitude=site.longitude, elevation=site.altitude)
    # (north, east) toward which the wind blows -> RocketPy's wind_u (east), wind_v (north)
    winds = [wind.mean(h - site.altitude) for h in heights]
    env.set_atmospheric_model(
        type="custom_atmosphere",
        pressure=[(h, atm.at(h)[1]) for h in heights],
        temperature=[(h, atm.at(h)[0]) for h in heights],
        wind_u=[(h, w[1]) for h, w in zip(heights, winds, strict=True)],
        wind_v=[(h, w[0]) for h, w in zip(heights, winds, strict=True)],
    )

    # zero-lift drag against Mach at the pad's Reynolds number for that Mach
    _, _, rho0, a0, mu0 = atm.at(site.altitude)
    nozzle_area = math.pi * (0.5 * mo.diameter * 0.8) ** 2  # as dynamics.flight
    machs = [0.01 * i for i in range(1, 301)]

    def drag(area: float) -> list[tuple[float, float]]:
        return [(m, zero_lift_drag(af, m, rho0 * m * a0 / mu0, area).cd0) for m in machs]

    radius = 0.5 * mo.diameter
    motor = SolidMotor(
        # ours starts the curve at (0, 0) when the file does not
        thrust_source=([] if mo.thrust[0][0] == 0.0 else [[0.0, 0.0]])
        + [list(p) for p in mo.thrust],
        dry_mass=mo.dry_mass,
        # our casing: a thin-walled tube of the dry mass (about its own centre)
        dry_inertia=(
            mo.dry_mass * (0.5 * radius**2 + mo.length**2 / 12.0),
            mo.dry_mass * (0.5 * radius**2 + mo.length**2 / 12.0),
            mo.dry_mass * radius**2,
        ),
        nozzle_radius=0.8 * radius,
        grain_number=1,
        grain_density=mo.propellant_mass / (math.pi * radius**2 * mo.length),
        grain_outer_radius=radius,
        grain_initial_inner_radius=1e-4 * radius,
        grain_initial_height=mo.length,
        grain_separation=0.0,
        grains_center_of_mass_position=0.0,
        center_of_dry_mass_position=0.0,
        nozzle_position=-(mo.nozzle_position - mo.position),
        burn_time=mo.thrust[-1][0],
        throat_radius=0.4 * radius,
        coordinate_system_orientation="nozzle_to_combustion_chamber",
    )
    inertia = ms.inertia
    rp = Rocket(
        radius=0.5 * af.diameter,
        mass=ms.mass,
        inertia=(inertia[1][1], inertia[2][2], inertia[0][0]),
        power_off_drag=drag(0.0),
        power_on_drag=drag(nozzle_area),
        center_of_mass_without_motor=ms.cg,
        coordinate_system_orientation="nose_to_tail",
    )
    rp.add_motor(motor, position=mo.position)
    for sec in af.body:
        if sec.kind == "nose":
            rp.add_nose(length=sec.length, kind=NOSE_KIND.get(sec.shape, "ogive"), position=0.0)
        elif sec.kind == "transition":
            rp.add_tail(
                top_radius=0.5 * sec.d_fore,
                bottom_radius=0.5 * sec.d_aft,
                length=sec.length,
                position=sec.x_fore,
            )
    for fs in af.fins:
        rp.add_trapezoidal_fins(
            n=fs.count,
            root_chord=fs.root_chord,
            tip_chord=fs.tip_chord,
            span=fs.span,
            position=fs.position,
            sweep_length=fs.sweep_length,
            cant_angle=fs.cant_deg,
        )
    rail_length = site.rail_length
    if site.rail_buttons:
        upper, lower = sorted(site.rail_buttons)[:2]
        rp.set_rail_buttons(upper_button_position=upper, lower_button_position=lower)
        if same_rail_exit:
            # RocketPy frees the rocket when its upper button leaves the rail (a travel of
            # rail_length - |nozzle - upper|), ours when the last (aft) one does; a longer
            # RocketPy rail makes both start free flight after the same travel
            rail_length = site.rail_travel(af.length) + abs(mo.nozzle_position - upper)

    if until == "ground":
        add_chutes(rp, rocket)

    def run():
        return Flight(
            rocket=rp,
            environment=env,
            rail_length=rail_length,
            inclination=site.elevation_deg,
            heading=site.azimuth_deg,
            terminate_on_apogee=until == "apogee",
            max_time=1800,
        )

    run.rocket = rp  # the RocketPy rocket, for scripts that look inside it
    return run


def add_chutes(rp, rocket) -> None:
    """The file's chutes on the RocketPy rocket. RocketPy opens a chute fully at once,
    ``lag`` s after its trigger; ours inflates linearly over ``open_time`` after ``delay``:
    the same drag impulse (to first order) is a lag of delay + open_time / 2."""
    for chute in rocket.recovery.chutes():
        if chute.trigger == "apogee":
            trigger = "apogee"
        elif chute.trigger == "altitude":
            trigger = float(chute.altitude)  # RocketPy: height above ground level
        else:
            raise ValueError(f"chute {chute.name}: trigger {chute.trigger!r} not mapped")
        delay = chute.delay if chute.trigger == "apogee" else 0.0
        rp.add_parachute(
            chute.name,
            cd_s=chute.cd_area,
            trigger=trigger,
            sampling_rate=100,
            lag=delay + 0.5 * chute.open_time,
        )


def median_time(f, runs: int):
    """(wall median, min, max, CPU-time median, last result); the CPU time of the process
    is the steadier figure on a shared machine."""
    walls, cpus, out = [], [], None
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        out = f()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), min(walls), max(walls), statistics.median(cpus), out


def rocketpy_installed() -> bool:
    """Whether RocketPy can be imported; if not, says how to install it (stderr)."""
    try:
        import rocketpy  # noqa: F401
    except ImportError:
        print("RocketPy is not installed: pip install -e '.[bench]'", file=sys.stderr)
        return False
    return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rocket", nargs="?", default=str(ROOT / "configs/highpower-transonic.toml"))
    ap.add_argument("--runs", type=int, default=5, help="timed runs of each (median)")
    ap.add_argument("--dt", type=float, default=0.2, help="our largest step (as bench)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if not rocketpy_installed():
        return 2
    from importlib.metadata import version

    rp_version = version("rocketpy")

    rocket = load_rocket(args.rocket)
    rocket = replace(rocket, wind=replace(rocket.wind, turbulence_w20=0.0))

    def ours():
        sim = build_simulation(rocket)
        fly(sim, until="apogee", dt=args.dt, record=False)
        return sim

    print("building the RocketPy rocket ...", file=sys.stderr)
    rp_run = rocketpy_flight_factory(rocket)
    rp_run()  # warm-up: RocketPy builds its functions lazily on first use
    ours()
    print(f"timing {args.runs} flights of each ...", file=sys.stderr)
    rp_med, rp_min, rp_max, rp_cpu, rp_flight = median_time(rp_run, args.runs)
    our_med, our_min, our_max, our_cpu, sim = median_time(ours, args.runs)
    rp_apogee = rp_flight.apogee - rocket.launch.altitude  # above the pad
    our_apogee = sim.record.apogee_m
    out = {
        "rocket": args.rocket,
        "rocketpy_version": rp_version,
        "runs": args.runs,
        "rocketpy_flight_s": {"median": rp_med, "min": rp_min, "max": rp_max, "cpu": rp_cpu},
        "ours_flight_s": {"median": our_med, "min": our_min, "max": our_max, "cpu": our_cpu},
        "ratio": our_med / rp_med,
        "ratio_cpu": our_cpu / rp_cpu,
        "rocketpy_apogee_m": rp_apogee,
        "ours_apogee_m": our_apogee,
        "apogee_difference_pct": 100.0 * (our_apogee - rp_apogee) / rp_apogee,
        "rocketpy_t_apogee_s": rp_flight.apogee_time,
        "ours_t_apogee_s": sim.record.t_apogee,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"rocket       {Path(args.rocket).name} (RocketPy {rp_version})")
    print(
        f"RocketPy     Flight() {rp_med * 1e3:7.1f} ms median of {args.runs} "
        f"({rp_min * 1e3:.1f}..{rp_max * 1e3:.1f}), apogee {rp_apogee:8.1f} m "
        f"at {rp_flight.apogee_time:.2f} s"
    )
    print(
        f"rocket-hil   fly      {our_med * 1e3:7.1f} ms median of {args.runs} "
        f"({our_min * 1e3:.1f}..{our_max * 1e3:.1f}), apogee {our_apogee:8.1f} m "
        f"at {sim.record.t_apogee:.2f} s"
    )
    print(
        f"ratio        {out['ratio']:.3f} wall, {out['ratio_cpu']:.3f} CPU time "
        "(ours / RocketPy; aim <= 0.10)"
    )
    print(f"apogee diff  {out['apogee_difference_pct']:+.2f} % (ours - RocketPy)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

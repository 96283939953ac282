"""Linearise a rocket about a flight condition: A, B, modes, transfer functions, margins.

The condition is a point of the rocket's trajectory (``--t``), flown in still air with the
fins neutral (the open-loop plant: the file's wind and control law are not used), or a
user-given one (``--mach`` and ``--altitude``). Both the numerical Jacobian (reported)
and the model from the aerodynamic derivatives (``--analytic`` to report it instead) are
computed.
"""

from __future__ import annotations

import argparse
import json
import sys

from hil.errors import UserError

EXPORT_SUFFIXES = (".mat", ".json")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("config", help="rocket file (TOML)")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--t", type=float, metavar="T", help="time on the trajectory (s)")
    where.add_argument("--mach", type=float, metavar="M", help="user-given Mach number")
    p.add_argument("--altitude", type=float, metavar="H", help="with --mach: m above the pad")
    p.add_argument(
        "--pitch",
        type=float,
        default=90.0,
        metavar="DEG",
        help="with --mach: body axis above the horizon (default 90, vertical)",
    )
    p.add_argument("--heading", type=float, default=0.0, metavar="DEG", help="with --mach")
    p.add_argument(
        "--cg-time",
        type=float,
        metavar="T",
        help="with --mach: mass, CG and thrust of the motor at T s (default burnout: coast)",
    )
    p.add_argument("--fins", metavar="NAME", help="movable fin set driven by de, da, dr")
    p.add_argument("--tvc", action="store_true", help="add TVC pitch and yaw inputs")
    p.add_argument(
        "--loop-gain",
        type=float,
        default=None,
        metavar="K",
        help="margins of every channel at this loop gain (default: the rate and attitude "
        "loops, each at a gain that puts its crossover at a stated frequency)",
    )
    add_loop_arguments(p)
    p.add_argument(
        "--export",
        metavar="FILE",
        help="write A, B, C, D (accelerometer outputs at the IMU included), the reference "
        "state, eigenvectors and the ZOH model at --rate to FILE.mat (scipy.io) or FILE.json",
    )
    p.add_argument("--analytic", action="store_true", help="report the analytic model")
    p.add_argument("--json", action="store_true", help="print the model as one JSON object")
    p.add_argument("--plot", metavar="DIR", help="write pole map, Bode plots, root loci (PNG)")
    p.add_argument(
        "--all-loci",
        action="store_true",
        help="with --plot: a root locus for every channel (default: the loops with margins)",
    )
    p.add_argument("--dt", type=float, default=0.02, help="trajectory step in s (default 0.02)")


DEFAULT_RATE_HZ = 50.0  # fly's control rate: its controller is sampled every --dt 0.02 s
DEFAULT_PADE = 2


def add_loop_arguments(p: argparse.ArgumentParser) -> None:
    """The options of the loop as flown: servo, delay, the flight computer's rate."""
    p.add_argument(
        "--rate",
        type=float,
        default=DEFAULT_RATE_HZ,
        metavar="HZ",
        help="flight computer's control rate: margins of the loop sampled and held (ZOH) "
        f"at HZ (default {DEFAULT_RATE_HZ:g}, fly's: --dt 0.02 s); 0 for the continuous loop",
    )
    p.add_argument(
        "--delay",
        type=float,
        default=0.0,
        metavar="S",
        help="compute delay in s, added to the IMU's latency ([sensors.imu] latency_s)",
    )
    p.add_argument(
        "--pade",
        type=int,
        default=DEFAULT_PADE,
        metavar="N",
        help=f"order of the delay's Pade approximant (default {DEFAULT_PADE}; 0 leaves the "
        "delay out)",
    )
    p.add_argument(
        "--no-servo", action="store_true", help="leave the fin servo ([servo]) out of the loop"
    )
    p.add_argument(
        "--successive",
        action="store_true",
        help="close each attitude loop around its rate loop (closed at its own gain) "
        "instead of attitude feedback alone",
    )
    p.add_argument(
        "--plant-only",
        action="store_true",
        help="margins of the bare plant (no servo, delay or sampling)",
    )


def loop_setup(rocket, args: argparse.Namespace):
    """The ``LoopSetup`` of the options: the rocket's servo, the IMU latency plus --delay,
    --rate; the bare plant with --plant-only."""
    import math

    from dynamics.linear.loop import LoopSetup, Servo

    rate = getattr(args, "rate", DEFAULT_RATE_HZ)
    delay = getattr(args, "delay", 0.0)
    pade = getattr(args, "pade", DEFAULT_PADE)
    if not (math.isfinite(rate) and 0.0 <= rate <= 1e5):
        raise UserError(f"--rate {rate:g}: expected a rate in 0..100000 Hz (0: continuous)")
    if not (math.isfinite(delay) and 0.0 <= delay <= 1.0):
        raise UserError(f"--delay {delay:g}: expected a delay in 0..1 s")
    if not 0 <= pade <= 8:
        raise UserError(f"--pade {pade}: expected an order in 0..8 (0: no delay)")
    if getattr(args, "plant_only", False):
        return LoopSetup(None, 0.0, 0, None)
    servo = None
    if not getattr(args, "no_servo", False):
        p = rocket.servo
        source = "[servo]" if "servo" in rocket.raw else "the default servo (no [servo] table)"
        if p.order == 2:
            servo = Servo(2, 2.0 * math.pi * p.natural_freq_hz, p.damping, source=source)
        else:
            servo = Servo(1, tau_s=p.time_constant_s, source=source)
    latency = rocket.hil.sensors.imu.latency_s + delay
    return LoopSetup(servo, latency, pade, rate or None)


def plant(rocket, dt: float = 0.02):
    """(flight model, trajectory to apogee) of the open-loop rocket in still air."""
    from dynamics.offline import DEFAULT_DT, fly
    from dynamics.simulation import Simulation

    if not 1e-4 <= dt <= 0.2:
        raise UserError(f"--dt {dt}: expected a step in 0.0001..0.2 s")
    model = _model(rocket)
    sim = Simulation(model, rocket.recovery, None, None)
    # error-controlled steps of at most dt (free_dt at fly's 0.02 s scale is dt itself):
    # the reference state at any time is interpolated linearly between rows <= dt apart
    return model, fly(sim, until="apogee", dt=dt, rail_dt=dt / 10.0, free_dt=DEFAULT_DT)


def controls_for(rocket, fins: str | None, tvc: bool):
    """The control inputs of a rocket's movable fin sets and TVC."""
    from dynamics.linear.inputs import control_inputs

    try:
        return control_inputs(rocket.airframe, fins, tvc)
    except ValueError as exc:
        raise UserError(f"--fins: {exc}") from None


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    import numpy as np

    from dynamics.linear.analytic import analytic_model
    from dynamics.linear.jacobian import numerical_model
    from dynamics.linear.loop_design import plan_loops
    from dynamics.linear.modes import modes
    from dynamics.linear.outputs import output_matrices
    from dynamics.linear.transfer import channel_transfer_functions
    from dynamics.linear.trim import ConditionError, reference_at_time, user_reference
    from hil.openrocket.rocket_source import load_rocket
    from hil.reports.linear_export import export_model, export_report, model_arrays
    from hil.reports.linear_output import format_report, model_report

    if args.mach is not None and args.altitude is None:
        raise UserError("--mach needs --altitude H (m above the pad)")
    if args.t is not None and args.altitude is not None:
        raise UserError("--altitude goes with --mach, not with --t")
    if args.export and not args.export.endswith(EXPORT_SUFFIXES):
        raise UserError(
            f"--export {args.export}: expected a {' or '.join(EXPORT_SUFFIXES)} file name"
        )
    rocket = load_rocket(args.config)
    controls = controls_for(rocket, args.fins, args.tvc)
    try:
        if args.t is not None:
            model, rows = plant(rocket, args.dt)
            ref = reference_at_time(rows, args.t)
        else:
            model = _model(rocket)
            ref = user_reference(
                model, args.mach, args.altitude, args.pitch, args.heading, args.cg_time
            )
    except ConditionError as exc:
        raise UserError(str(exc)) from None
    num = numerical_model(model, ref, controls)
    ana = analytic_model(model, ref, controls)
    lin, other = (ana, num) if args.analytic else (num, ana)
    found = modes(lin)
    tfs = channel_transfer_functions(lin)
    setup = loop_setup(rocket, args)
    plan = plan_loops(lin, tfs, found, args.loop_gain, setup, args.successive)
    rep = model_report(
        lin, found, tfs, other, args.loop_gain, args.t is None, setup=setup, plan=plan
    )
    lever = rocket.hil.sensors.imu.lever_arm_m
    names, c, d = output_matrices(lin, model, ref, controls, lever)
    arrays = model_arrays(lin, ref, names, c, d, 1.0 / args.rate if args.rate else None)
    rep.update(export_report(arrays, lever))
    rolls, mix = controls.mixing()
    if mix:
        arrays["mixing"] = np.array(mix)
        rep["fin_mixing"] = {
            "fin_set": controls.fin_set,
            "fin_roll_deg": list(rolls),
            "inputs": ["de", "da", "dr"],
            "matrix": mix,
            "rule": "delta_k = da - de cos(phi_k) - dr sin(phi_k)",
        }
    if args.export:
        export_model(args.export, arrays)
    if args.plot:
        from hil.reports.linear_plots import plot_all

        c = lin.condition
        stamp = f"t {c.t:.2f} s, Mach {c.mach:.3f}, q {c.qbar / 1e3:.2f} kPa, {c.altitude:.0f} m"
        if args.t is None:
            stamp = (
                f"given condition: Mach {c.mach:.3f}, q {c.qbar / 1e3:.2f} kPa, {c.altitude:.0f} m"
            )
        plot_all(
            found,
            tfs,
            args.plot,
            rocket.airframe.name,
            plan=plan,
            setup=setup,
            stamp=stamp,
            all_loci=args.all_loci,
        )
    if args.json:
        json.dump(rep, sys.stdout, indent=1, allow_nan=False)
        print()
    else:
        print(format_report(rep))
    return 0


def _model(rocket):
    from hil.config.flight_setup import build_model

    return build_model(rocket)

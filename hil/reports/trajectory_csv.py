"""The trajectory as CSV: one row per step, SI units, column names carry the unit.

``alpha_deg`` and ``beta_deg`` are empty below 20 m/s of airspeed (on the pad, early on
the rail, near a vertical apogee): there the angle is the wind's, not the flight's, and
at zero airspeed it is undefined (the summary's ``max_alpha_deg`` uses the same cut).
"""

from __future__ import annotations

import csv
import math

from dynamics import state as sv
from dynamics.quaternion import to_euler
from dynamics.simulation import Sample, Simulation
from dynamics.summary import ALPHA_MIN_AIRSPEED
from hil.errors import UserError

BASE_COLUMNS = [
    "t_s",
    "north_m",
    "east_m",
    "altitude_m",
    "speed_mps",
    "mach",
    "alpha_deg",
    "beta_deg",
    "p_dps",
    "q_dps",
    "r_dps",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "mass_kg",
    "x_cg_m",
    "static_margin_cal",
    "thrust_n",
    "qbar_pa",
    "phase",
]


def fin_columns(sim: Simulation) -> list[str]:
    """The trajectory CSV's per-fin column names: ``delta_<set>_<k>_deg``, k from 0 as
    the fin is ``<set>[k]`` everywhere (docs/vocabulary.md)."""
    cols = []
    for fins in sim.model.airframe.fins:
        for k in range(fins.count):
            cols.append(f"delta_{fins.name}_{k}_deg")
    return cols


def row_values(row: Sample, sim: Simulation) -> list:
    """One trajectory CSV row from a flight sample."""
    s = row.s
    roll, pitch, yaw = to_euler(s[sv.Q0], s[sv.Q1], s[sv.Q2], s[sv.Q3])
    speed = math.sqrt(s[sv.U] ** 2 + s[sv.V] ** 2 + s[sv.W] ** 2)
    deg = math.degrees
    sm = sim.model.aero.static_margin(row.mach, row.x_cg)
    defined = row.airspeed > ALPHA_MIN_AIRSPEED
    return [
        row.t,
        s[sv.N],
        s[sv.E],
        -s[sv.D],
        speed,
        row.mach,
        deg(row.alpha) if defined else "",
        deg(row.beta) if defined else "",
        deg(s[sv.P]),
        deg(s[sv.Q]),
        deg(s[sv.R]),
        deg(roll),
        deg(pitch),
        deg(yaw),
        row.mass,
        row.x_cg,
        sm,
        row.thrust,
        row.qbar,
        row.phase,
        *(deg(d) for d in row.deflections),
    ]


def write_csv(path: str, rows: list[Sample], sim: Simulation) -> None:
    """Write a flight's trajectory as CSV."""
    try:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(BASE_COLUMNS + fin_columns(sim))
            for row in rows:
                w.writerow(
                    [f"{v:.9g}" if isinstance(v, float) else v for v in row_values(row, sim)]
                )
    except OSError as exc:
        raise UserError(f"cannot write {path}: {exc.strerror or exc}") from None

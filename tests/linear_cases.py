"""Shared flights for the linear-model tests: shipped rockets flown open loop in still air."""

from __future__ import annotations

import functools
from pathlib import Path

from dynamics.offline import fly
from dynamics.simulation import Simulation
from hil.config import load_rocket
from hil.config.flight_setup import build_model

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@functools.cache
def plant(name: str = "canard-controlled"):
    """(rocket file, flight model, trajectory to apogee) of ``configs/<name>.toml``."""
    rocket = load_rocket(CONFIGS / f"{name}.toml")
    model = build_model(rocket)
    sim = Simulation(model, rocket.recovery, None, None)
    rows = fly(sim, until="apogee", dt=0.02, rail_dt=0.002, free_dt=None)  # as linearize's
    return rocket, model, tuple(rows)

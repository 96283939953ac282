"""Build flights for physics tests from rocket-file text (no mocks: the real loader)."""

from __future__ import annotations

from dynamics.flight import PhysicsOptions
from dynamics.simulation import Simulation
from hil.config import load_rocket
from hil.config.flight_setup import build_model
from tests.rocket_text import VALID


def rocket_from_text(tmp_path, text: str = VALID, name: str = "r.toml"):
    p = tmp_path / name
    p.write_text(text)
    return load_rocket(p)


def simulation(rocket, options: PhysicsOptions = PhysicsOptions(), wind=None) -> Simulation:  # noqa: B008
    return Simulation(build_model(rocket, options), rocket.recovery, rocket.servo_map(), wind)

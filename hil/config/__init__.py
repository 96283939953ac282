"""Configuration: TOML files validated once into frozen dataclasses."""

from hil.config.rocket_file import RocketFile, load_rocket, rocket_from_data

__all__ = ["RocketFile", "load_rocket", "rocket_from_data"]

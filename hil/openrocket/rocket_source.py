"""A rocket from a rocket file or an OpenRocket design: what every command, mission and
campaign that takes a rocket calls (the config room reads TOML only; the design is read
here, above it)."""

from __future__ import annotations

import sys
from pathlib import Path

from hil.config.reader import load_toml
from hil.config.rocket_file import RocketFile, rocket_from_data
from hil.errors import UserError

_ORK_WARNED: set[str] = set()


def rocket_data(path: str | Path, motor: str | Path | None = None) -> dict:
    """The plain data of a rocket file: its TOML, or an OpenRocket design imported (its
    motor's curve ``motor``, else found beside it or in ``motors/`` there)."""
    path = Path(path)
    if path.suffix.lower() == ".ork":
        return _ork_data(path, motor)
    if motor is not None:
        raise UserError(
            f"--motor {motor}: goes with an OpenRocket design (.ork); the rocket file {path} "
            "names its motor in [motor] thrust_curve"
        )
    return load_toml(path)


def load_rocket(path: str | Path, motor: str | Path | None = None) -> RocketFile:
    """Load and validate a rocket file; every problem is a ConfigError naming key and value.

    An OpenRocket design (``.ork``) is imported first, its motor's ``.eng`` file ``motor``
    or found beside it or in ``motors/`` there (as ``rocket-hil import`` does)."""
    return rocket_from_data(rocket_data(path, motor), path)


def _ork_data(path: Path, motor: str | Path | None = None) -> dict:
    from hil.openrocket.design import import_design

    imported = import_design(path, path, motor)
    if str(path) not in _ORK_WARNED:  # once per design, however often it is loaded
        _ORK_WARNED.add(str(path))
        for w in imported.warnings:
            print(f"rocket-hil: WARNING: {path.name}: {w}", file=sys.stderr, flush=True)
    return imported.data

"""A rocket from a rocket file or an OpenRocket design: what every command, mission and
campaign that takes a rocket calls (the config room reads TOML only; the design is read
here, above it)."""

from __future__ import annotations

import sys
from pathlib import Path

from hil.config.reader import load_toml
from hil.config.rocket_file import RocketFile, rocket_from_data

_ORK_WARNED: set[str] = set()


def rocket_data(path: str | Path) -> dict:
    """The plain data of a rocket file: its TOML, or an OpenRocket design imported."""
    path = Path(path)
    return _ork_data(path) if path.suffix.lower() == ".ork" else load_toml(path)


def load_rocket(path: str | Path) -> RocketFile:
    """Load and validate a rocket file; every problem is a ConfigError naming key and value.

    An OpenRocket design (``.ork``) is imported first, its motor's ``.eng`` file found
    beside it (as ``rocket-hil import`` does without ``--motor``)."""
    return rocket_from_data(rocket_data(path), path)


def _ork_data(path: Path) -> dict:
    from hil.openrocket.design import import_design

    imported = import_design(path, path)
    if str(path) not in _ORK_WARNED:  # once per design, however often it is loaded
        _ORK_WARNED.add(str(path))
        for w in imported.warnings:
            print(f"rocket-hil: WARNING: {path.name}: {w}", file=sys.stderr, flush=True)
    return imported.data

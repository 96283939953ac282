"""Where the shipped configs live: inside the installed package, or the source tree."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from hil.errors import UserError


def configs_dir() -> Path:
    """The folder of the shipped rocket files, motors and missions."""
    try:
        root = Path(str(resources.files("hil.configs")))
        if (root / "motors").is_dir():
            return root
    except ModuleNotFoundError:
        pass
    source = Path(__file__).resolve().parents[2] / "configs"  # from hil/config/: the tree
    if source.is_dir():
        return source
    raise UserError("the shipped configs are missing from this installation")


def shipped_config(name: str) -> Path:
    """The path of a shipped config by name."""
    path = configs_dir() / name
    if not path.is_file():
        raise UserError(f"no shipped config named {name!r} in {configs_dir()}")
    return path

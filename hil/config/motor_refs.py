"""The motor files a rocket file names: the one-stage ``[motor]`` and each stage's
``[stages.motor]`` / ``[[stages.motors]]`` ``thrust_curve``, relative to the file."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path


def motor_tables(raw: dict) -> Iterator[dict]:
    """Every motor table of a rocket file's data (those with a ``thrust_curve`` or not)."""
    if isinstance(raw.get("motor"), dict):
        yield raw["motor"]
    stages = raw.get("stages")
    for st in stages if isinstance(stages, list) else ():
        if not isinstance(st, dict):
            continue
        if isinstance(st.get("motor"), dict):
            yield st["motor"]
        motors = st.get("motors")
        for m in motors if isinstance(motors, list) else ():
            if isinstance(m, dict):
                yield m


def motor_files(raw: dict) -> list[str]:
    """The ``thrust_curve`` paths a rocket file names, each once, in file order."""
    out: list[str] = []
    for t in motor_tables(raw):
        rel = t.get("thrust_curve")
        if isinstance(rel, str) and rel not in out:
            out.append(rel)
    return out


def resolve_motor_files(raw: dict, base: Path) -> None:
    """Make every ``thrust_curve`` of ``raw`` absolute, from ``base`` (in place)."""
    for t in motor_tables(raw):
        rel = t.get("thrust_curve")
        if isinstance(rel, str):
            t["thrust_curve"] = str((base / rel).resolve())

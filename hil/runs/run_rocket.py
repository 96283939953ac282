"""The rocket a run flew, from its folder's snapshot (a mission's effective rocket, or
the rocket file's copy in ``config/``, its motor file copied beside it)."""

from __future__ import annotations

import json
import shutil
import tempfile
import tomllib
from pathlib import Path

from hil.config import RocketFile, load_rocket
from hil.errors import UserError
from hil.runs.run_folder import RunRecord


def recorded_rocket(rec: RunRecord) -> RocketFile:
    """The rocket the run flew, from its snapshot (the effective rocket of a mission)."""
    eff = rec.meta.get("effective_rocket")
    if eff is not None and not isinstance(eff, str):
        raise UserError(f"{rec.dir}/run.json: effective_rocket = {eff!r}; expected a path")
    if eff:
        return load_snapshot(rec.dir / eff, rec.dir / "config")
    name = rec.meta.get("rocket_file")
    configs = rec.meta.get("configs", [])
    configs = configs if isinstance(configs, list) else []
    copies = [str(c.get("copy", "")) for c in configs if isinstance(c, dict)]
    copy = next((c for c in copies if Path(c).name == name), copies[0] if copies else None)
    if not copy or not (rec.dir / copy).is_file():
        raise UserError(f"{rec.dir}: the rocket file snapshot ({name}) is missing from config/")
    return load_snapshot(rec.dir / copy, rec.dir / "config")


def load_snapshot(path: Path, config_dir: Path) -> RocketFile:
    """Load a rocket-file copy whose motor file was copied beside it (not at its path)."""
    if not path.is_file():
        raise UserError(f"{path}: the rocket file snapshot is missing")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not a valid rocket file: {exc}") from None
    rel = raw.get("motor", {}).get("thrust_curve")
    if not rel or (path.parent / rel).is_file():
        return load_rocket(path)
    motor = config_dir / Path(rel).name
    if not motor.is_file():
        raise UserError(f"{path}: its motor file {rel} was not copied into {config_dir}")
    text = path.read_text()
    for literal in (json.dumps(rel), f"'{rel}'"):
        text = text.replace(literal, json.dumps(str(motor.resolve())))
    tmp = Path(tempfile.mkdtemp(prefix="rocket-hil-replay-"))
    try:
        fixed = tmp / path.name
        fixed.write_text(text)
        return load_rocket(fixed)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

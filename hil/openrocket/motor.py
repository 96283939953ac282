"""The motor of the chosen flight configuration, and its RASP ``.eng`` curve.

An ``.ork`` names its motor (manufacturer, designation, delay, a digest of the curve) but
does not carry the curve: ``--motor FILE.eng``, else an ``.eng`` file beside the design or
in a ``motors/`` folder there whose header names the designation (loosely: "L540" matches
"2800CC172L-L540").
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from hil.errors import ConfigError, UserError
from hil.openrocket import values as v
from hil.openrocket.tree import Component, Tree


@dataclass(frozen=True)
class MotorChoice:
    """The motor the chosen flight configuration names, its mount, overhang and delays."""

    designation: str
    manufacturer: str
    delay: float | None  # ejection delay after burnout, s; None = plugged
    mount: Component
    overhang: float
    ignition_delay: float
    config_id: str
    ignition_event: str = "automatic"  # OpenRocket's: automatic, launch, ejection, burnout...
    count: int = 1  # the mount's cluster: motors, centres' distance from the axis, roll
    radial_position: float = 0.0
    roll_deg: float = 0.0


def _mounts(tree: Tree) -> list[tuple[Component, ET.Element]]:
    out = []
    for c in tree.all:
        mm = c.el.find("motormount")
        if mm is not None and c.kind in ("bodytube", "innertube"):
            out.append((c, mm))
    return out


def configuration(tree: Tree, sim: ET.Element | None) -> str:
    """The id of the simulation's flight configuration (else the default one; "" for none)."""
    config = (v.text(sim.find("conditions"), "configid", "") or "") if sim is not None else ""
    if not config:
        rocket = tree.doc.root.find("rocket")
        defaults = [m for m in rocket.findall("motorconfiguration") if m.get("default") == "true"]
        if defaults:
            config = defaults[0].get("configid", "")
    return config


def _per_config(el: ET.Element, tag: str, config: str) -> ET.Element:
    """The ``<tag configid=config>`` child holding this configuration's values, else ``el``
    itself (the component's defaults)."""
    for c in el.findall(tag):
        if config and c.get("configid") == config:
            return c
    return el


def stage_motors(tree: Tree, config: str) -> list[MotorChoice]:
    """Every motor mount of the stage with a motor in configuration ``config``: one
    ``MotorChoice`` (with its cluster layout and ignition event) each."""
    from hil.openrocket.cluster import layout

    out = []
    for c, mm in _mounts(tree):
        for m in mm.findall("motor"):
            if config and m.get("configid") != config:
                continue
            ign = _per_config(mm, "ignitionconfiguration", config)
            if ign is mm or ign.find("ignitionevent") is None:
                ign = mm
            delay_raw = (v.text(m, "delay", "none") or "none").lower()
            delay = None if delay_raw in ("none", "nan", "") else v.number(m, "delay")
            lay = layout(c.el, c.name) if c.kind == "innertube" else None
            out.append(
                MotorChoice(
                    designation=v.text(m, "designation", "") or "",
                    manufacturer=v.text(m, "manufacturer", "") or "",
                    delay=delay,
                    mount=c,
                    overhang=v.number(mm, "overhang", 0.0),
                    ignition_delay=max(v.number(ign, "ignitiondelay", 0.0), 0.0),
                    config_id=config,
                    ignition_event=(v.text(ign, "ignitionevent", "automatic") or "").lower(),
                    count=lay.count if lay else 1,
                    radial_position=lay.radial_position if lay else 0.0,
                    roll_deg=lay.roll_deg if lay else 0.0,
                )
            )
            if not config:
                break  # a design with no configurations: the mount's first motor
    return out


def motor_choice(tree: Tree, sim: ET.Element | None) -> MotorChoice:
    """The motor of a one-stage design's simulation's flight configuration (else the
    default one)."""
    config = configuration(tree, sim)
    found = stage_motors(tree, config)
    if not found:
        raise UserError(
            f"{tree.doc.path}: no motor in the flight configuration {config or '(default)'}: "
            "give one in OpenRocket or with --motor FILE.eng"
        )
    if len(found) > 1:
        raise UserError(
            f"{tree.doc.path}: {len(found)} motor mounts with motors in one flight "
            "configuration of a one-stage design (several mounts are flown in staged "
            "designs only)"
        )
    if found[0].count > 1:
        raise UserError(
            f"<innertube> {found[0].mount.name!r}: a cluster of {found[0].count} motors in a "
            "one-stage design is not supported (clusters are flown in staged designs only)"
        )
    return found[0]


def _norm(s: str) -> str:
    return re.sub(r"[^A-Z0-9]", "", s.upper())


def matches(designation: str, header_name: str) -> int:
    """2 for the same name (case and punctuation aside), 1 for one inside the other (the
    delay suffix of "C6-3" dropped), 0 for no match."""
    d, n = _norm(designation), _norm(header_name)
    if not d or not n:
        return 0
    if d == n:
        return 2
    bare = _norm(re.sub(r"-(\d+|P|PLUGGED)$", "", designation.strip(), flags=re.IGNORECASE))
    return 1 if d in n or (bare and bare in n) or n in d else 0


def _candidates(path: Path):
    from hil.config.motor_file import parse_eng
    from hil.config.reader import read_text_file

    try:
        return parse_eng(read_text_file(path, "a RASP .eng motor file"), str(path))
    except ConfigError:
        return []


def _pick(designation: str, files: list[Path]):
    best = None
    for f in files:
        for m in _candidates(f):
            score = matches(designation, m.name)
            if score and (best is None or score > best[0]):
                best = (score, f, m)
    return best


def find_motor(
    choice: MotorChoice, tree: Tree, ork: Path, out: Path, given, w: list[str], x0: float = 0.0
) -> dict:
    """The ``[motor]`` table: curve file, motor name, position and nozzle (stations from
    ``x0``, a stage's fore end)."""
    from hil.config.motor_file import load_eng

    des = choice.designation
    if given is not None:
        gpath = Path(given)
        try:
            motors = [load_eng(gpath)]
        except ConfigError as exc:
            raise UserError(f"--motor {given}: {exc.problem}") from None
        best = _pick(des, [gpath]) if des else None
        if best is None:
            eng_file, eng = gpath, motors[0]
            if des:
                w.append(
                    f"--motor {given}: no motor named like {des!r} in it; its first motor "
                    f"{eng.name!r} is flown"
                )
        else:
            _, eng_file, eng = best
    else:
        files = [
            p
            for d in (ork.parent, ork.parent / "motors")
            if d.is_dir()
            for p in sorted(d.iterdir())
            if p.suffix.lower() == ".eng"
        ]
        best = _pick(des, files) if des else None
        if best is None:
            who = " ".join(x for x in (choice.manufacturer, repr(des)) if x)
            raise UserError(
                f"{ork}: the motor {who} has no thrust curve here: give --motor FILE.eng, "
                f"or put a RASP .eng file whose header names {des!r} beside the design "
                f"({ork.parent}) or in {ork.parent / 'motors'}"
            )
        _, eng_file, eng = best
    several = len(_candidates(eng_file)) > 1
    rel = os.path.relpath(eng_file.resolve(), out.resolve().parent)
    table: dict = {"thrust_curve": rel}
    if several:
        table["motor_name"] = eng.name
    length = tree.length
    mount = choice.mount
    aft = mount.x + mount.length + choice.overhang
    centre = aft - eng.length_m / 2.0
    fore = aft - eng.length_m
    if fore < 0 or fore >= length:
        raise UserError(
            f"the motor {eng.name!r} ({eng.length_m:g} m, aft end at {aft:g} m) does not fit: "
            f"its fore end must lie in the body (0..{length:g} m)"
        )
    table["position"] = float(f"{centre - x0:.9g}")
    table["nozzle_position"] = float(f"{aft - x0:.9g}")
    if choice.ignition_delay > 0:
        table["ignition_delay"] = choice.ignition_delay
    return table

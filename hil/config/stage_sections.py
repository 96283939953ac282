"""[[stages]] of a rocket file: each stage's body, fins, mass, motor clusters and chutes.

Stages are listed from the top (the sustainer first, as OpenRocket orders them). Every
station inside a stage (fins, mass, motors) is measured from the stage's own fore end;
the loader moves them to the stack's stations (from the nose tip). docs/formats/
rocket-file.md, "Stages and clusters".
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from dynamics.aero.body import section_radius
from dynamics.recovery import Recovery
from dynamics.rocket import BodySection, MotorCluster, Stage
from dynamics.staging import shifted
from hil.config import flight_sections as fs
from hil.config.reader import Table

MAX_STAGES = 4
MAX_CLUSTER = 8  # motors in one cluster
CANT_MAX_DEG = 20.0
SEPARATION_IMPULSE_MAX = 1e5  # N s
# keys a staged file gives per stage, not at the top
STAGE_KEYS = ("body", "fins", "mass", "motor", "motors", "recovery", "launch_lug", "rail_buttons")


def stages(top: Table, path: Path, diameter: float) -> tuple[Stage, ...]:
    """The [[stages]] of a rocket file, validated, in the stack's stations."""
    from hil.config import rocket_file as rf

    for key in STAGE_KEYS:
        if top.has(key):
            top.raw(key)
            raise top.error(
                key,
                "a staged rocket gives it per stage",
                None,
                f"[[stages]] tables each with their own {key} (or no [[stages]])",
            )
    tables = top.tables("stages", required=True)
    if not 2 <= len(tables) <= MAX_STAGES:
        raise top.error(
            "stages", f"{len(tables)} stage(s)", None, f"2 to {MAX_STAGES} [[stages]], top first"
        )
    out: list[Stage] = []
    x0, d_prev = 0.0, 0.0
    names: set[str] = set()
    for i, t in enumerate(tables):
        last = i == len(tables) - 1
        default = "sustainer" if i == 0 else "booster" if last else f"stage {i + 1}"
        name = t.get("name", str, default)
        if name in names:
            raise t.error("name", "duplicate stage name", name, "a unique name")
        names.add(name)
        body = rf.body_sections(t.tables("body", required=True), diameter, t, d_prev, nose=i == 0)
        length = body[-1].x_aft
        fins = tuple(rf._fins(f, body) for f in t.tables("fins"))
        rf._unique_names(fins, t)
        structure = rf._structure(t.table("mass", required=True), length, diameter)
        motors = _clusters(t, path, body)
        recovery = fs.recovery(t.table("recovery"))
        landing = structure.mass + sum(c.count * c.motor.dry_mass for c in motors)
        rf._check_chutes(t, recovery, landing)
        sep_delay = sep_impulse = ign_delay = 0.0
        if not last:
            ign_delay = t.get("ignition_delay_s", float, 0.0, nonneg=True, hi=60.0, unit="s")
        if i > 0:
            sep_delay = t.get("separation_delay_s", float, 0.0, nonneg=True, hi=60.0, unit="s")
            sep_impulse = t.get(
                "separation_impulse_ns",
                float,
                0.0,
                nonneg=True,
                hi=SEPARATION_IMPULSE_MAX,
                unit="N s",
            )
        t.finish()
        stage = Stage(
            name=name,
            body=body,
            fins=fins,
            structure=structure,
            motors=motors,
            recovery=recovery if recovery.chutes() else Recovery(),
            separation_delay=sep_delay,
            separation_impulse=sep_impulse,
            ignition_delay=ign_delay,
        )
        out.append(shifted(stage, x0))
        x0 += length
        d_prev = body[-1].d_aft
    return tuple(out)


def _clusters(t: Table, path: Path, body: tuple[BodySection, ...]) -> tuple[MotorCluster, ...]:
    """[[stages.motors]] (or one [stages.motor]): clusters of identical motors."""
    if t.has("motor") and t.has("motors"):
        raise t.error("motors", "give [stages.motor] or [[stages.motors]], not both")
    tables = [t.table("motor")] if t.has("motor") else t.tables("motors", required=True)
    if not tables:
        raise t.error("motors", "a stage needs at least one motor", None, "[[stages.motors]]")
    return tuple(_cluster(m, path, body) for m in tables)


def _cluster(t: Table, path: Path, body: tuple[BodySection, ...]) -> MotorCluster:
    from hil.config import rocket_file as rf

    count = t.get("count", int, 1, lo=1, hi=MAX_CLUSTER)
    radius = t.get("radial_position", float, 0.0, nonneg=True, hi=1.0, unit="m from the axis")
    roll = t.get("roll_offset_deg", float, 0.0, lo=-360.0, hi=360.0, unit="deg")
    cant = t.get("cant_deg", float, 0.0, lo=-CANT_MAX_DEG, hi=CANT_MAX_DEG, unit="deg")
    motor = rf._motor(t, path, body[-1].x_aft)  # reads the [motor] keys, then finishes
    half = 0.5 * motor.diameter
    fore = motor.position - 0.5 * motor.length
    r_body = min(_radius_at(body, fore), _radius_at(body, min(motor.position, body[-1].x_aft)))
    if radius + half > r_body + 1e-9:
        raise t.error(
            "radial_position",
            "the motor is outside the body",
            radius,
            f"radial_position + diameter/2 <= the body radius {r_body:g} m there",
        )
    if count > 1 and 2.0 * radius * math.sin(math.pi / count) < motor.diameter - 1e-9:
        least = motor.diameter / (2.0 * math.sin(math.pi / count))
        raise t.error(
            "radial_position",
            f"the {count} motors overlap",
            radius,
            f">= {least:.4g} m for {count} motors of {motor.diameter:g} m",
        )
    return MotorCluster(replace(motor), count, radius, roll, cant)


def _radius_at(body: tuple[BodySection, ...], x: float) -> float:
    for sec in body:
        if sec.x_fore - 1e-12 <= x <= sec.x_aft + 1e-12:
            return section_radius(sec, x - sec.x_fore)
    return 0.0

"""The rocket file: TOML -> validated, frozen ``RocketFile`` (geometry, mass, motor, aero...)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from dynamics.actuators import ServoParams
from dynamics.aero.body import section_radius
from dynamics.launch import LaunchSite
from dynamics.recovery import Recovery
from dynamics.rocket import (
    FIN_CONTROLS,
    FIN_PROFILES,
    NOSE_SHAPES,
    AeroOptions,
    Airframe,
    BodySection,
    FinSet,
    LaunchLug,
    MotorSpec,
    RailButtons,
    Stage,
    StructureMass,
)
from dynamics.wind import WindModel
from hil.config import flight_sections as fs
from hil.config import hil_sections as hs
from hil.config.can_section import can_config
from hil.config.reader import Table, in_range, load_toml, range_text
from hil.errors import ConfigError
from links.can.config import CanConfig


@dataclass(frozen=True)
class RocketFile:
    """Everything a rocket file says, validated."""

    path: str
    airframe: Airframe
    structure: StructureMass
    motor: MotorSpec
    launch: LaunchSite
    recovery: Recovery
    servo: ServoParams
    control: fs.ControlSpec
    wind: WindModel
    environment: fs.Environment
    hil: hs.HilSpec
    can: CanConfig | None
    raw: dict
    stages: tuple[Stage, ...] = ()  # a staged rocket's [[stages]], top first; () for one

    def servo_map(self) -> dict[int, ServoParams]:
        """Servo parameters for every movable fin, by index in the flat deflection tuple."""
        out: dict[int, ServoParams] = {}
        i = 0
        for fins in self.airframe.fins:
            for _ in range(fins.count):
                if fins.movable:
                    out[i] = self.servo
                i += 1
        return out


def load_rocket(path: str | Path) -> RocketFile:
    """Load and validate a TOML rocket file; every problem is a ConfigError naming key and
    value. (A rocket that may be an OpenRocket design: ``hil.openrocket.rocket_source``.)"""
    return rocket_from_data(rocket_data(path), path)


def rocket_from_data(
    data: dict, path: str | Path, defaults: dict[str, object] | None = None
) -> RocketFile:
    """Validate a rocket file's parsed TOML ``data`` as if read from ``path`` (files it
    names are relative to it). ``defaults``, when given, collects every optional scalar
    key the data leaves out, with the default used (its full dotted key: ``fins[0].
    cant_deg``)."""
    path = Path(path)
    top = Table(data, path, defaults=defaults)
    rocket = top.table("rocket", required=True)
    name = rocket.get("name", str, path.stem)
    diameter = rocket.get("diameter", float, lo=0.005, hi=2.0, unit="m")
    rocket.finish()
    stages: tuple[Stage, ...] = ()
    if top.has("stages"):
        from hil.config.stage_sections import stages as read_stages

        stages = read_stages(top, path, diameter)
        body = tuple(sec for st in stages for sec in st.body)
        check_reference_diameter(top, body, diameter)
        fins = tuple(f for st in stages for f in st.fins)
    else:
        body = _body(top.tables("body", required=True), diameter, top)
        fins = tuple(_fins(t, body) for t in top.tables("fins"))
    length = body[-1].x_aft
    _unique_names(fins, top)
    aero = _aero(top.table("aero"))
    launch = fs.launch_site(top.table("launch"), length)
    lugs = tuple(_lug(t, i, body, diameter) for i, t in enumerate(top.tables("launch_lug")))
    buttons = (
        _rail_buttons(top.table("rail_buttons"), length, launch)
        if top.has("rail_buttons")
        else None
    )
    airframe = Airframe(
        name=name,
        diameter=diameter,
        body=body,
        fins=fins,
        aero=aero,
        lugs=lugs,
        rail_buttons=buttons,
    )
    if stages:
        structure, motor, recovery = _stack_parts(top, stages, launch)
    else:
        structure = _structure(top.table("mass", required=True), length, diameter)
        motor = _motor(top.table("motor", required=True), path, length)
        _check_lift_off(top, structure, motor, launch)
        recovery = fs.recovery(top.table("recovery"))
        _check_chutes(top, recovery, structure.mass + motor.dry_mass)
    servo = fs.servo(top.table("servo"))
    control = fs.control(top.table("control"), airframe)
    wind = fs.wind(top.table("wind"))
    env = fs.environment(top.table("environment"), launch.altitude)
    hil = hs.hil_spec(top, airframe, staged=bool(stages))
    can = can_config(top.table("can"), airframe)
    top.finish()
    return RocketFile(
        path=str(path),
        airframe=airframe,
        structure=structure,
        motor=motor,
        launch=launch,
        recovery=recovery,
        servo=servo,
        control=control,
        wind=wind,
        environment=env,
        hil=hil,
        can=can,
        raw=data,
        stages=stages,
    )


def _stack_parts(top: Table, stages: tuple[Stage, ...], launch: LaunchSite):
    """A staged rocket's stand-ins for the one-stage fields: the structures of all stages
    as one (parallel-axis sum), the bottom stage's first motor, the top stage's chutes;
    its lift-off checked on the whole stack."""
    from dynamics.propulsion import Propulsion, StackMass, parallel_axis_sum

    parts = [(st.structure.mass, st.structure.cg, 0.0, 0.0, st.structure.inertia) for st in stages]
    m, x_cg, ixx, iyy, izz, ixy, ixz, iyz = parallel_axis_sum(parts)
    inertia = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
    riding = tuple(c for st in stages[:-1] for c in st.motors)
    mass = StackMass(tuple(st.structure for st in stages), Propulsion(stages[-1].motors, riding))
    check_lift_off(top, mass, launch)
    return StructureMass(m, x_cg, inertia), stages[-1].motors[0].motor, stages[0].recovery


def rocket_data(path: str | Path) -> dict:
    """The plain data of a TOML rocket file (an OpenRocket design is read by
    ``hil.openrocket.rocket_source``, which calls this for TOML)."""
    path = Path(path)
    if path.suffix.lower() == ".ork":
        raise ConfigError(
            f"{path}: an OpenRocket design; hil.openrocket.rocket_source.load_rocket reads it"
        )
    return load_toml(path)


def _body(tables: list[Table], diameter: float, top: Table) -> tuple[BodySection, ...]:
    sections = body_sections(tables, diameter, top)
    check_reference_diameter(top, sections, diameter)
    return sections


def check_reference_diameter(
    top: Table, sections: tuple[BodySection, ...], diameter: float
) -> None:
    """Refuse a rocket.diameter no body section reaches (it is the maximum diameter)."""
    if max(s.d_aft for s in sections) < diameter - 1e-9:
        raise top.error(
            "rocket.diameter",
            "no body section reaches the reference diameter",
            diameter,
            "the maximum body diameter",
        )


def body_sections(
    tables: list[Table], diameter: float, top: Table, d_start: float = 0.0, nose: bool = True
) -> tuple[BodySection, ...]:
    """The [[body]] sections from station 0: the nose first when ``nose`` (the top of
    the rocket), else a stage below whose first section meets ``d_start``."""
    if not tables:
        raise top.error("body", "at least one [[body]] section is required")
    sections: list[BodySection] = []
    x = 0.0
    d_prev = d_start
    for i, t in enumerate(tables):
        kind = t.get("kind", str, choices=("nose", "tube", "transition"))
        if not nose and kind == "nose":
            raise t.error("kind", "only the top stage has a nose", kind, "tube or transition")
        if nose and (kind == "nose") != (i == 0):
            raise t.error("kind", "the first section must be the nose, and only the first", kind)
        length = t.get("length", float, positive=True, lo=0.001, hi=20.0, unit="m")
        param = 0.0
        shape = "cone"
        if kind == "nose":
            shape = t.get("shape", str, "ogive", choices=NOSE_SHAPES)
            if shape == "power":
                param = t.get("power", float, 0.5, positive=True, hi=1.0)
            elif shape == "parabolic":
                param = t.get("parabolic_k", float, 1.0, lo=0.0, hi=1.0)
            elif shape == "haack":
                param = t.get("haack_c", float, 1.0 / 3.0, lo=0.0, hi=2.0 / 3.0)
            d_fore = 0.0
            d_aft = t.get("diameter", float, diameter, positive=True, lo=0.001, unit="m")
        elif kind == "tube":
            d_fore = d_aft = t.get("diameter", float, d_prev, positive=True, lo=0.001, unit="m")
            if abs(d_fore - d_prev) > 1e-9:
                raise t.error(
                    "diameter",
                    "a tube must match the diameter where the last section "
                    "ended (use a transition)",
                    d_fore,
                    f"{d_prev} m",
                )
        else:
            d_fore = d_prev
            d_aft = t.get("aft_diameter", float, positive=True, lo=0.001, unit="m")
        if d_aft > diameter + 1e-9:
            raise t.error(
                "diameter" if kind != "transition" else "aft_diameter",
                "larger than rocket.diameter, which must be the maximum body diameter",
                d_aft,
                f"<= {diameter} m",
            )
        t.finish()
        sections.append(BodySection(kind, shape, x, length, d_fore, d_aft, param))
        x += length
        d_prev = d_aft
    return tuple(sections)


def _radius_at(body: tuple[BodySection, ...], x: float) -> float:
    for sec in body:
        if sec.x_fore - 1e-12 <= x <= sec.x_aft + 1e-12:
            return section_radius(sec, x - sec.x_fore)
    return 0.0


def _fins(t: Table, body: tuple[BodySection, ...]) -> FinSet:
    name = t.get("name", str)
    count = t.get("count", int, lo=1, hi=12)
    root = t.get("root_chord", float, positive=True, lo=0.001, hi=5.0, unit="m")
    tip = t.get("tip_chord", float, nonneg=True, hi=5.0, unit="m")
    span = t.get("span", float, positive=True, lo=0.001, hi=5.0, unit="m")
    if t.has("sweep_length") and t.has("sweep_deg"):
        raise t.error("sweep_deg", "give sweep_length or sweep_deg, not both")
    if t.has("sweep_deg"):
        sweep_deg = t.get("sweep_deg", float, lo=-89.0, hi=89.0, unit="deg")
        sweep = span * math.tan(math.radians(sweep_deg))
    else:
        sweep = t.get("sweep_length", float, 0.0, lo=-5.0, hi=5.0, unit="m")
    # A fin with no area: a tip leading edge so far forward of the root that the trailing
    # edge at the tip lies ahead of the root leading edge is a self-crossing planform.
    if sweep + tip < 0.0 and sweep < -root:
        raise t.error(
            "sweep_length",
            "the sweep makes a self-crossing fin with no area",
            sweep,
            "tip trailing edge aft of the root leading edge",
        )
    thickness = t.get("thickness", float, 0.003, positive=True, lo=1e-4, hi=0.2, unit="m")
    if thickness >= root:
        raise t.error("thickness", "thicker than the root chord", thickness, f"< {root} m")
    profile = t.get("profile", str, "square", choices=FIN_PROFILES)
    position = t.get("position", float, lo=-100.0, hi=100.0, unit="m (root leading-edge station)")
    _check_on_body(t, body, position, root, "the fin root", "a root")
    r_le = _radius_at(body, position)
    r_te = _radius_at(body, position + root)
    if min(r_le, r_te) <= 0.0:
        raise t.error("position", "the fin root is on the nose tip (zero body radius)", position)
    control = t.get("control", str, "fixed", choices=FIN_CONTROLS)
    flap = t.get("flap_chord_ratio", float, 0.25, lo=0.01, hi=1.0)
    hinge = t.get("hinge", float, 0.5, lo=0.0, hi=1.0)
    max_defl = t.get("max_deflection_deg", float, 15.0, positive=True, hi=45.0, unit="deg")
    fin = FinSet(
        name=name,
        count=count,
        root_chord=root,
        tip_chord=tip,
        span=span,
        sweep_length=sweep,
        thickness=thickness,
        position=position,
        body_radius=r_te,  # r_t: body radius at the fin trailing-edge station (5.1)
        profile=profile,
        roll_offset_deg=t.get("roll_offset_deg", float, 0.0, lo=-360.0, hi=360.0, unit="deg"),
        cant_deg=t.get("cant_deg", float, 0.0, lo=-15.0, hi=15.0, unit="deg"),
        dihedral_deg=t.get("dihedral_deg", float, 0.0, lo=-45.0, hi=45.0, unit="deg"),
        control=control,
        flap_chord_ratio=flap,
        hinge=hinge,
        max_deflection_deg=max_defl,
    )
    t.finish()
    return fin


def _check_on_body(
    t: Table, body: tuple[BodySection, ...], position: float, length: float, part: str, noun: str
) -> None:
    """Refuse ``position`` (key "position") when ``part``, ``length`` m long from there, does
    not lie along the body."""
    end = body[-1].x_aft
    if position < 0.0 or position + length > end + 1e-9:
        raise t.error(
            "position",
            f"{part} is off the body",
            position,
            f"{noun} from {position:g} to {position + length:g} m within 0..{end:g} m",
        )


def _lug(t: Table, i: int, body: tuple[BodySection, ...], diameter: float) -> LaunchLug:
    """[[launch_lug]]: a tube on the body, its drag only."""
    name = t.get("name", str, f"launch lug {i + 1}")
    length = t.get("length", float, positive=True, lo=0.001, hi=5.0, unit="m")
    outer = t.get("outer_diameter", float, positive=True, lo=0.0005, hi=diameter, unit="m")
    inner = t.get("inner_diameter", float, nonneg=True, hi=diameter, unit="m (0: solid)")
    if inner >= outer:
        raise t.error(
            "inner_diameter", "the bore is not inside the lug", inner, f"< outer_diameter {outer} m"
        )
    position = t.get("position", float, lo=-100.0, hi=100.0, unit="m (fore end station)")
    _check_on_body(t, body, position, length, "the lug", "a lug")
    if _radius_at(body, position) <= 0.0:
        raise t.error("position", "the lug is on the nose tip (zero body radius)", position)
    lug = LaunchLug(
        name=name,
        length=length,
        outer_diameter=outer,
        inner_diameter=inner,
        position=position,
        count=t.get("count", int, 1, lo=1, hi=12),
    )
    t.finish()
    return lug


# OpenRocket's default rail button (a 1010-size button): flange, web, height, web height
RAIL_BUTTON_DEFAULT = (0.0097, 0.008, 0.0097, 0.0057)


def _rail_buttons(t: Table, length: float, launch: LaunchSite) -> RailButtons:
    """[rail_buttons]: the buttons' size and stations, for their drag."""
    od, idia, h, ih = RAIL_BUTTON_DEFAULT
    if t.has("stations") or launch.rail_buttons is None:
        stations = t.numbers("stations", lo=-100.0, hi=100.0, unit="m (button stations)")
        if not 1 <= len(stations) <= 16 or not all(0.0 < x <= length for x in stations):
            raise t.error(
                "stations",
                "buttons must be 1 to 16 stations on the body",
                list(stations),
                f"stations in 0..{length:g} m (default: launch.rail_buttons)",
            )
    else:
        stations = tuple(launch.rail_buttons)
    outer = t.get("outer_diameter", float, od, positive=True, lo=0.001, hi=0.1, unit="m")
    inner = t.get("inner_diameter", float, idia, positive=True, hi=0.1, unit="m (the web)")
    if inner > outer:
        raise t.error("inner_diameter", "the web is wider than the flange", inner, f"<= {outer} m")
    height = t.get("height", float, h, positive=True, lo=0.001, hi=0.1, unit="m off the body")
    inner_h = t.get("inner_height", float, min(ih, height), nonneg=True, hi=0.1, unit="m")
    if inner_h > height:
        raise t.error(
            "inner_height", "the web is taller than the button", inner_h, f"<= height {height} m"
        )
    t.finish()
    return RailButtons(tuple(stations), outer, inner, height, inner_h)


def _unique_names(fins: tuple[FinSet, ...], top: Table) -> None:
    seen: set[str] = set()
    for i, f in enumerate(fins):
        if f.name in seen:
            raise top.error(f"fins[{i}].name", "duplicate fin set name", f.name, "a unique name")
        seen.add(f.name)


def _aero(t: Table) -> AeroOptions:
    cd_table: tuple[tuple[float, float], ...] = ()
    drag = t.get("drag", str, "buildup", choices=("buildup", "table"))
    if t.has("cd_table") or drag == "table":
        drag = "table"
        cd_table = t.rows("cd_table", 2, columns=(("mach", 0.0, 10.0), ("cd", 0.0, 100.0)))
        for i, (m, cd) in enumerate(cd_table):
            if cd <= 0 or (i and m <= cd_table[i - 1][0]):
                raise t.error(
                    f"cd_table[{i}]",
                    "bad row",
                    [m, cd],
                    "[mach 0..10, 0 < cd <= 100] with mach increasing",
                )
    opts = AeroOptions(
        drag=drag,
        cd_table=cd_table,
        roughness=t.get("roughness", float, 60e-6, nonneg=True, hi=0.01, unit="m"),
        fin_slope=t.get("fin_slope", str, "diederich", choices=("diederich", "global-beta")),
        roll_damping_slope=t.get(
            "roll_damping_slope", str, "finite-span", choices=("finite-span", "2d")
        ),
        body_pitch_damping=t.get("body_pitch_damping", float, 0.0, lo=0.0, hi=2.0),
        vortex_lift=t.get("vortex_lift", float, 0.0, lo=0.0, hi=5.0),
        mach_lo=t.get("mach_lo", float, 0.9, lo=0.5, hi=0.99),
        mach_hi=t.get("mach_hi", float, 1.5, lo=1.01, hi=2.5),
        fin_stall_deg=t.get("fin_stall_deg", float, 20.0, lo=5.0, hi=60.0, unit="deg"),
        drag_scale=t.get("drag_scale", float, 1.0, nonneg=True, hi=DRAG_SCALE_MAX),
    )
    t.finish()
    return opts


MASS_MAX = 1e5  # kg: a structure, a propellant load or a casing of 100 t
# kg: a sanity floor under any airframe (a 10 g model's tube and fins weigh grams). Not 0:
# [mass] holds the body whose CG and inertia the file gives, and after burnout, with a
# casing of 0 (counted here), it is the whole rocket's mass
STRUCTURE_MASS_MIN = 1e-4
DRAG_SCALE_MAX = 10.0  # aero.drag_scale: 0 (no zero-lift drag) .. 10 times C_D0
THRUST_SCALE_MIN = 0.1  # motor.thrust_scale: the thrust curve times 0.1 .. 10
THRUST_SCALE_MAX = 10.0

INERTIA_MIN = 1e-9  # kg m^2: a 1 g, 2 mm-radius rod has 2e-9 about its axis
INERTIA_MAX = 1e7  # kg m^2: a 100 t, 40 m sounding rocket has about 1.3e7 transverse
_INERTIA_COLUMNS = tuple((f"column {i} (kg m^2)", -INERTIA_MAX, INERTIA_MAX) for i in range(3))


def _inertia(t: Table, name: str):
    raw = t.raw(name)
    if isinstance(raw, list) and len(raw) == 3 and all(isinstance(r, list) for r in raw):
        m = t.rows(name, 3, columns=_INERTIA_COLUMNS)
        for i in range(3):
            for j in range(3):
                if abs(m[i][j] - m[j][i]) > 1e-9 * max(1.0, abs(m[i][j])):
                    raise t.error(name, "inertia tensor is not symmetric", raw)
    else:
        ixx, iyy, izz = t.numbers(name, length=3, lo=-INERTIA_MAX, hi=INERTIA_MAX, unit="kg m^2")
        m = ((ixx, 0.0, 0.0), (0.0, iyy, 0.0), (0.0, 0.0, izz))
    ixx, iyy, izz = m[0][0], m[1][1], m[2][2]
    if min(ixx, iyy, izz) < INERTIA_MIN:
        raise t.error(
            name, "moments of inertia must be positive", raw, f"kg m^2 >= {INERTIA_MIN:g}"
        )
    if ixx + iyy < izz or iyy + izz < ixx or izz + ixx < iyy:
        raise t.error(
            name,
            "physically impossible inertia (triangle inequality fails)",
            raw,
            "each principal moment <= the sum of the other two",
        )
    return m


INERTIA_SPREAD = 0.01  # the least fraction of a uniform body's inertia a structure has


def _check_inertia_spread(t: Table, mass: float, m, diameter: float, length: float) -> None:
    """A structure's inertia cannot be far below that of its mass spread over the body:
    at least 1 % of m (d/2)^2 in roll and of m L^2/12 in pitch and yaw (a real airframe
    has 10..100 %). Less is a point mass, whose rates the integration cannot follow."""
    roll = INERTIA_SPREAD * mass * (diameter / 2.0) ** 2
    pitch = INERTIA_SPREAD * mass * length * length / 12.0
    for i, (name, least) in enumerate((("Ixx", roll), ("Iyy", pitch), ("Izz", pitch))):
        if m[i][i] < least:
            raise t.error(
                "dry_inertia",
                f"{name} is too small for a {mass:g} kg structure on a {length:g} m body "
                "(a point mass)",
                m[i][i],
                f"{name} >= {least:.3g} kg m^2 (1 % of a uniform body's: m (d/2)^2 in roll, "
                "m L^2/12 in pitch and yaw)",
            )


def _structure(t: Table, length: float, diameter: float) -> StructureMass:
    mass = t.get("dry_mass", float, positive=True, lo=STRUCTURE_MASS_MIN, hi=MASS_MAX, unit="kg")
    cg = t.get("dry_cg", float, lo=-100.0, hi=100.0, unit="m (station)")
    if not 0.0 < cg < length:
        raise t.error("dry_cg", "the CG is outside the body", cg, f"a station in 0..{length:g} m")
    inertia = _inertia(t, "dry_inertia")
    _check_inertia_spread(t, mass, inertia, diameter, length)
    t.finish()
    return StructureMass(mass=mass, cg=cg, inertia=inertia)


G0 = 9.80665
# m^2 of drag area per kg of landing mass. A canopy is part of the landing mass and weighs
# at least 4 g per m^2 of cloth (a 3 um film; the thinnest chutes, 6 um Mylar, weigh 8),
# and its Cd on that cloth is at most 2 (every canopy type's is about 1 or less), so
# CdA / m <= 2 / 0.004: a terminal speed of 0.18 m/s at sea level. Parachute-duration
# contest models, the floatiest real rockets, carry some tens of m^2 per kg.
CHUTE_AREA_PER_KG = 500.0


def _check_chutes(top: Table, recovery: Recovery, landing_mass: float) -> None:
    """Refuse chutes larger than their own mass allows: a canopy's cloth is part of the
    landing mass, so no landing mass carries more than CHUTE_AREA_PER_KG m^2 per kg."""
    limit = CHUTE_AREA_PER_KG * landing_mass
    total = 0.0
    for chute in recovery.chutes():
        total += chute.cd_area
        if total > limit:
            v_t = math.sqrt(2.0 * landing_mass * G0 / (1.225 * total))
            raise top.error(
                f"recovery.{chute.name}.cd_area",
                f"the chutes would hold the rocket aloft (terminal speed {v_t:.2g} m/s at "
                f"sea level for its {landing_mass:g} kg): their cloth alone would weigh more",
                chute.cd_area,
                f"chutes totalling <= {limit:g} m^2 ({CHUTE_AREA_PER_KG:g} m^2 per kg of "
                "landing mass: a canopy weighs >= 4 g/m^2 of cloth, its Cd <= 2)",
            )


def _check_lift_off(top: Table, structure: StructureMass, motor: MotorSpec, site) -> None:
    """Refuse a rocket whose thrust never exceeds its weight along the rail: it would sit
    on the pad for the whole flight time."""
    from dynamics.mass import MassModel

    check_lift_off(top, MassModel(structure, motor), site)


def check_lift_off(top: Table, mass, site) -> None:
    """``_check_lift_off`` for a mass model (``MassModel`` or a stack's ``StackMass``)."""
    m = mass.motor
    along = math.sin(math.radians(site.elevation_deg))
    pts = sorted(set(m.breakpoints))
    times = pts + [0.5 * (a + b) for a, b in zip(pts, pts[1:], strict=False)]
    best = max(times, key=lambda t: m.thrust(t) - mass.mass(t) * G0 * along)
    thrust, weight = m.thrust(best), mass.mass(best) * G0 * along
    if thrust <= weight:
        raise top.error(
            "motor",
            "the rocket cannot leave the rail: its thrust is below its weight at every "
            f"instant (best {thrust:.4g} N against {weight:.4g} N along the rail at "
            f"t = {best:.3g} s)",
            None,
            "a motor whose thrust exceeds the lift-off weight (typically 5 times it), or a "
            "lighter rocket",
        )


def _check_impulse(t: Table, points, where: str) -> None:
    """A thrust curve must push: a positive total impulse, inside the physical ranges."""
    impulse = sum(
        0.5 * (f0 + f1) * (t1 - t0) for (t0, f0), (t1, f1) in zip(points, points[1:], strict=False)
    )
    if not impulse > 0.0:
        raise ConfigError(
            t.file,
            where,
            "the thrust curve has no impulse (thrust 0 at every point)",
            None,
            "a curve with some thrust > 0 N",
        )


def _motor(t: Table, rocket_path: Path, length: float) -> MotorSpec:
    from hil.config.motor_file import load_eng, thrust_table

    if t.has("thrust_curve") and t.has("thrust"):
        raise t.error("thrust", "give thrust_curve or thrust, not both")
    eng = None
    if t.has("thrust_curve"):
        rel = t.get("thrust_curve", str)
        motor_name = t.get("motor_name", str, None)
        try:
            eng = load_eng(rocket_path.parent / rel, motor_name)
        except ConfigError as exc:
            if exc.key == "motor" and exc.problem.startswith("cannot read"):
                raise t.error(
                    "thrust_curve",
                    f"{exc.problem.replace('the file', 'the motor file ' + exc.file)}",
                    rel,
                    "a RASP .eng file (its path relative to the rocket file)",
                ) from None
            raise t.error("thrust_curve", str(exc)) from None
        points = eng.points
        where = f"{t.key('thrust_curve')} ({rel})"
    else:
        points = thrust_table(t.raw("thrust"), str(rocket_path), t.key("thrust"))
        where = t.key("thrust")
    scale = t.get("thrust_scale", float, 1.0, lo=THRUST_SCALE_MIN, hi=THRUST_SCALE_MAX)
    if scale != 1.0:  # the same burn time and propellant: a higher exhaust velocity
        points = tuple((tp, f * scale) for tp, f in points)
    _check_impulse(t, points, where)

    def from_eng(
        key: str, attr: str, lo: float | None, hi: float, unit: str, zero: bool = False
    ) -> float:
        """The key, or the .eng header's value; > 0 (>= 0 with ``zero``), lo..hi."""
        default = getattr(eng, attr) if eng is not None else None
        if default is None and not t.has(key):
            raise t.error(key, "missing required key (no .eng file to take it from)", None, unit)
        sign = {"nonneg": True} if zero else {"positive": True}
        value = t.get(key, float, default, lo=lo, hi=hi, unit=unit, **sign)
        if not t.has(key) and not in_range(value, lo, hi, **sign):  # from the .eng header
            raise t.error(
                key,
                f"the motor file's value is out of range (give {t.key(key)} to override)",
                value,
                f"{unit}, {range_text(key, lo, hi, **sign)}",
            )
        return value

    # propellant > 0: thrust from no propellant is an infinite exhaust velocity. The casing
    # may be 0: counted in [mass] (RASP's total mass minus propellant may be 0 too)
    prop = from_eng("propellant_mass", "propellant_kg", None, MASS_MAX, "kg")
    dry = from_eng("dry_mass", "dry_kg", None, MASS_MAX, "kg (0: counted in [mass])", zero=True)
    mlen = from_eng("length", "length_m", 0.01, 20.0, "m")
    mdia = from_eng("diameter", "diameter_m", 0.005, 2.0, "m")
    position = t.get(
        "position", float, length - mlen / 2.0, lo=-100.0, hi=100.0, unit="m (motor centre station)"
    )
    # The fore end must be in the body; the aft end may overhang it (OpenRocket's motor
    # overhang, common in real designs), by up to the motor's length.
    if position - mlen / 2.0 < -1e-9 or position - mlen / 2.0 > length - 1e-9:
        raise t.error(
            "position",
            "the motor does not fit in the body (its fore end must be inside it)",
            position,
            f"a centre station in {mlen / 2:g}..{length + mlen / 2:g} m",
        )
    aft_end = max(length, position + mlen / 2.0)
    nozzle = t.get(
        "nozzle_position", float, position + mlen / 2.0, lo=-100.0, hi=100.0, unit="m (station)"
    )
    if not position <= nozzle <= aft_end + 1e-9:
        raise t.error(
            "nozzle_position",
            "the nozzle must be aft of the motor centre, on the body or the motor",
            nozzle,
            f"a station in {position:g}..{aft_end:g} m",
        )
    delay = t.get("ignition_delay", float, 0.0, nonneg=True, hi=60.0, unit="s")
    t.finish()
    name = eng.name if eng is not None else "table"
    return MotorSpec(
        name=name,
        thrust=points,
        propellant_mass=prop,
        dry_mass=dry,
        position=position,
        length=mlen,
        diameter=mdia,
        nozzle_position=nozzle,
        ignition_delay=delay,
    )


__all__ = ["RocketFile", "load_rocket", "rocket_from_data", "ConfigError"]

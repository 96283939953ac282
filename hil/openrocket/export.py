"""Our rocket file as an OpenRocket design (format 1.8, a ZIP holding ``rocket.ork``).

Geometry, fins, the motor mount (an inner tube where our motor sits), launch lugs and
rail buttons,
parachutes and one simulation (rail, site, wind) are written; the dry mass and CG go in
as the stage's mass and CG overrides over components of one nominal material, so
OpenRocket flies our mass (its inertia is its own estimate). The motor is named by its
``.eng`` name: OpenRocket must find that motor in its own database.
"""

from __future__ import annotations

import io
import math
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from hil.openrocket.design import FINISH_ROUGHNESS, PARACHUTE_AUTO_CD

VERSION = "1.8"
DENSITY = 1250.0  # kg/m^3, a nominal plastic; the stage override sets the real mass
SHAPES_OUT = {
    "cone": ("conical", 0.0),
    "ogive": ("ogive", 1.0),
    "elliptical": ("ellipsoid", 0.0),
    "vonkarman": ("haack", 0.0),
}
CONFIG_ID = "rocket-hil-1"


def _num(x: float) -> str:
    return repr(float(x))


def _sub(parent: ET.Element, tag: str, text=None, **attrs) -> ET.Element:
    el = ET.SubElement(parent, tag, attrs)
    if text is not None:
        el.text = text if isinstance(text, str) else _num(text)
    return el


def _component(parent: ET.Element, tag: str, name: str) -> ET.Element:
    box = parent.find("subcomponents")
    if box is None:
        box = _sub(parent, "subcomponents")
    el = _sub(box, tag)
    _sub(el, "name", name)
    return el


def _absolute(el: ET.Element, x: float) -> None:
    _sub(el, "axialoffset", x, method="absolute")
    _sub(el, "position", x, type="absolute")


def _material(el: ET.Element, kind: str = "bulk", density: float = DENSITY) -> None:
    _sub(el, "material", "rocket-hil nominal", type=kind, density=_num(density))


def _finish(roughness: float) -> str:
    return min(
        (k for k in FINISH_ROUGHNESS if k != "finishpolished"),
        key=lambda k: abs(math.log(FINISH_ROUGHNESS[k]) - math.log(max(roughness, 1e-7))),
    )


def export_design(rocket, warnings: list[str]) -> bytes:
    """The ``.ork`` ZIP bytes for a loaded ``RocketFile``."""
    if rocket.stages:
        from hil.errors import UserError

        raise UserError(
            f"{rocket.path}: a staged rocket ([[stages]]): export does not write stages yet"
        )
    af = rocket.airframe
    root = ET.Element("openrocket", version=VERSION, creator="rocket-hil export")
    rk = _sub(root, "rocket")
    _sub(rk, "name", af.name)
    mc = _sub(rk, "motorconfiguration", configid=CONFIG_ID, default="true")
    _sub(mc, "stage", number="0", active="true")
    _sub(rk, "referencetype", "maximum")
    stage = _component(rk, "stage", "Sustainer")
    st = rocket.structure
    _sub(stage, "overridemass", st.mass)
    _sub(stage, "overridesubcomponentsmass", "true")
    _sub(stage, "overridecg", st.cg)
    _sub(stage, "overridesubcomponentscg", "true")
    finish = _finish(af.aero.roughness)
    if abs(FINISH_ROUGHNESS[finish] - af.aero.roughness) > 1e-12:
        warnings.append(
            f"roughness {af.aero.roughness:g} m written as the nearest OpenRocket finish, "
            f"{finish} ({FINISH_ROUGHNESS[finish]:g} m)"
        )
    bodies = []
    for i, sec in enumerate(af.body):
        if sec.kind == "nose":
            el = _component(stage, "nosecone", "Nose cone")
            shape, param = SHAPES_OUT.get(sec.shape, (sec.shape, sec.param))
            _sub(el, "finish", finish)
            _material(el)
            _sub(el, "length", sec.length)
            _sub(el, "thickness", max(0.02 * sec.d_aft, 0.001))
            _sub(el, "shape", shape)
            _sub(el, "shapeparameter", param)
            _sub(el, "aftradius", sec.d_aft / 2.0)
        elif sec.kind == "tube":
            el = _component(stage, "bodytube", f"Body tube {i}")
            _sub(el, "finish", finish)
            _material(el)
            _sub(el, "length", sec.length)
            _sub(el, "thickness", max(0.02 * sec.d_aft, 0.0005))
            _sub(el, "radius", sec.d_aft / 2.0)
        else:
            el = _component(stage, "transition", f"Transition {i}")
            _sub(el, "finish", finish)
            _material(el)
            _sub(el, "length", sec.length)
            _sub(el, "thickness", max(0.02 * sec.d_aft, 0.0005))
            _sub(el, "shape", "conical")
            _sub(el, "foreradius", sec.d_fore / 2.0)
            _sub(el, "aftradius", sec.d_aft / 2.0)
        bodies.append((sec, el))

    def holder(x: float, tubes_only: bool = False) -> ET.Element:
        pool = [b for b in bodies if b[0].kind == "tube"] if tubes_only else bodies
        for sec, el in pool:
            if sec.x_fore - 1e-9 <= x <= sec.x_aft + 1e-9:
                return el
        return pool[-1][1] if pool else bodies[-1][1]

    for fins in af.fins:
        el = _component(holder(fins.position), "trapezoidfinset", fins.name)
        _absolute(el, fins.position)
        _sub(el, "finish", finish)
        _material(el)
        _sub(el, "fincount", str(fins.count))
        _sub(el, "rotation", fins.roll_offset_deg)
        _sub(el, "angleoffset", fins.roll_offset_deg, method="relative")
        _sub(el, "thickness", fins.thickness)
        _sub(el, "crosssection", fins.profile)
        _sub(el, "cant", fins.cant_deg)
        _sub(el, "rootchord", fins.root_chord)
        _sub(el, "tipchord", fins.tip_chord)
        _sub(el, "sweeplength", fins.sweep_length)
        _sub(el, "height", fins.span)
        if fins.control != "fixed":
            warnings.append(
                f"fin set {fins.name!r}: {fins.control} control is written as fixed fins"
            )
        if fins.dihedral_deg:
            warnings.append(f"fin set {fins.name!r}: dihedral has no OpenRocket equivalent")
    _motor(rocket, holder, warnings)
    _rail_buttons(rocket, holder, warnings)
    _lugs(rocket, holder)
    _recovery(rocket, holder, warnings)
    _simulations(root, rocket, warnings)
    if af.aero.drag == "table":
        warnings.append("the CD table is not written (OpenRocket computes its own drag)")
    xml = b'<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="utf-8")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("rocket.ork", xml)
    return buf.getvalue()


def _motor(rocket, holder, warnings: list[str]) -> None:
    m = rocket.motor
    fore = m.position - m.length / 2.0
    el = _component(holder(m.position, tubes_only=True), "innertube", "Motor mount")
    _absolute(el, fore)
    _material(el)
    _sub(el, "length", m.length)
    _sub(el, "outerradius", m.diameter / 2.0 + 0.0005)
    _sub(el, "thickness", 0.0005)
    _sub(el, "clusterconfiguration", "single")
    mm = _sub(el, "motormount")
    _sub(mm, "ignitionevent", "automatic")
    _sub(mm, "ignitiondelay", m.ignition_delay)
    _sub(mm, "overhang", 0.0)
    mo = _sub(mm, "motor", configid=CONFIG_ID)
    _sub(mo, "type", "single")
    maker = _manufacturer(rocket)
    _sub(mo, "manufacturer", maker)
    _sub(mo, "designation", m.name)
    if _norm(maker) not in _OPENROCKET_MAKERS:
        whose = f"manufacturer {maker!r}" if maker else "no manufacturer"
        warnings.append(
            f"OpenRocket does not know the motor {m.name!r} ({whose}, not one of its "
            "built-in motor database's): it opens the design without a motor until the "
            ".eng file is added to its user-defined thrust curves"
        )
    _sub(mo, "diameter", m.diameter)
    _sub(mo, "length", m.length)
    delays = [
        c.delay
        for c in (rocket.recovery.drogue, rocket.recovery.main)
        if c and c.trigger == "burnout"
    ]
    _sub(mo, "delay", delays[0] if delays else "none")
    if abs(m.nozzle_position - (m.position + m.length / 2.0)) > 1e-9:
        warnings.append(
            "the nozzle station is not written (OpenRocket's nozzle is the motor's aft end)"
        )


# the manufacturers of OpenRocket's built-in motor database (thrustcurve.org's), normalised
_OPENROCKET_MAKERS = {
    "AEROTECH",
    "AMW",
    "ANIMALMOTORWORKS",
    "APOGEE",
    "CESARONI",
    "CESARONITECHNOLOGY",
    "CTI",
    "CONTRAIL",
    "ELLISMOUNTAIN",
    "ESTES",
    "GORILLA",
    "HYPERTEK",
    "KLIMA",
    "KOSDON",
    "LOKI",
    "LOKIRESEARCH",
    "PUBLICMISSILES",
    "QUEST",
    "RATTWORKS",
    "ROADRUNNER",
    "SKYRIPPER",
    "WESTCOASTHYBRIDS",
}


def _norm(s: str) -> str:
    return "".join(c for c in s.upper() if c.isalnum())


def _manufacturer(rocket) -> str:
    """The manufacturer the rocket's .eng header names ("" for a thrust table)."""
    from hil.config.motor_file import load_eng
    from hil.errors import ConfigError

    t = rocket.raw.get("motor", {})
    rel = t.get("thrust_curve")
    if not rel:
        return ""
    try:
        return load_eng(Path(rocket.path).parent / rel, t.get("motor_name")).manufacturer
    except (ConfigError, OSError):
        return ""


def _rail_buttons(rocket, holder, warnings: list[str]) -> None:
    """The buttons of ``[rail_buttons]`` at their size; else those of ``launch.rail_buttons``
    at a nominal size with a CD override of 0 (the rocket file gives them no drag)."""
    rb = rocket.airframe.rail_buttons
    if rb is not None:
        stations, size, drag = rb.stations, rb, True
    else:
        stations, size, drag = rocket.launch.rail_buttons or (), None, False
    for i, x in enumerate(stations):
        el = _component(holder(x, tubes_only=True), "railbutton", f"Rail button {i + 1}")
        od = size.outer_diameter if size else 0.01
        _absolute(el, x - od / 2.0)
        if not drag:
            _sub(el, "overridecd", 0.0)
            _sub(el, "overridesubcomponentscd", "false")
        _material(el)
        if size:
            base = (size.height - size.inner_height) / 2.0
            _sub(el, "outerdiameter", od)
            _sub(el, "innerdiameter", size.inner_diameter)
            _sub(el, "height", size.height)
            _sub(el, "baseheight", base)
            _sub(el, "flangeheight", size.height - size.inner_height - base)
        else:
            _sub(el, "outerdiameter", od)
            _sub(el, "innerdiameter", 0.006)
            _sub(el, "height", 0.005)
    rail = rocket.launch.rail_buttons
    if rb is not None and rail is None and len(stations) > 1:
        warnings.append(
            "the rail buttons are written at their [rail_buttons] stations, which an import "
            "takes as launch.rail_buttons (the rail exit when the aft one clears the rail; "
            "this rocket file frees the rocket after rail_length)"
        )
    if rb is not None and rail is not None and tuple(rail) != (min(stations), max(stations)):
        warnings.append(
            "launch.rail_buttons differ from the foremost and aftmost [rail_buttons] "
            "stations: the buttons are written at the [rail_buttons] stations"
        )


def _lugs(rocket, holder) -> None:
    for lug in rocket.airframe.lugs:
        el = _component(holder(lug.position, tubes_only=True), "launchlug", lug.name)
        _sub(el, "instancecount", str(lug.count))
        _sub(el, "instanceseparation", 0.0)
        _absolute(el, lug.position)
        _material(el)
        _sub(el, "radius", lug.outer_diameter / 2.0)
        _sub(el, "length", lug.length)
        _sub(el, "thickness", (lug.outer_diameter - lug.inner_diameter) / 2.0)


def _recovery(rocket, holder, warnings: list[str]) -> None:
    for chute in (rocket.recovery.drogue, rocket.recovery.main):
        if chute is None:
            continue
        el = _component(holder(rocket.structure.cg, tubes_only=True), "parachute", chute.name)
        _absolute(el, rocket.structure.cg)
        _material(el, "surface", 0.0)
        _sub(el, "packedlength", 0.0)
        _sub(el, "packedradius", 0.0)
        _sub(el, "cd", PARACHUTE_AUTO_CD)
        _sub(el, "diameter", math.sqrt(4.0 * chute.cd_area / (math.pi * PARACHUTE_AUTO_CD)))
        event, delay = (
            {"apogee": "apogee", "altitude": "altitude", "burnout": "ejection"}.get(
                chute.trigger, "never"
            ),
            chute.delay,
        )
        if chute.trigger == "burnout":
            delay = 0.0  # the motor's delay carries it
        if event == "never":
            warnings.append(
                f"{chute.name}: a flight-computer command trigger is written as 'never'"
            )
        _sub(el, "deployevent", event)
        _sub(el, "deployaltitude", chute.altitude)
        _sub(el, "deploydelay", delay)
        if chute.open_time:
            warnings.append(f"{chute.name}: the opening time is not written")


def _simulations(root: ET.Element, rocket, warnings: list[str]) -> None:
    sims = _sub(root, "simulations")
    sim = _sub(sims, "simulation", status="outdated")
    _sub(sim, "name", "rocket-hil launch")
    _sub(sim, "simulator", "RK4Simulator")
    _sub(sim, "calculator", "BarrowmanCalculator")
    c = _sub(sim, "conditions")
    site, wind = rocket.launch, rocket.wind
    _sub(c, "configid", CONFIG_ID)
    _sub(c, "launchrodlength", site.rail_length)
    _sub(c, "launchrodangle", 90.0 - site.elevation_deg)
    _sub(c, "launchroddirection", site.azimuth_deg % 360.0)
    _sub(c, "windaverage", wind.speed)
    turb = wind.turbulence_w20 / (10.0 * wind.speed) if wind.speed > 0 else 0.0
    _sub(c, "windturbulence", turb)
    _sub(c, "winddirection", math.radians(wind.direction_deg % 360.0))
    if wind.profile != "constant":
        warnings.append(f"the {wind.profile} wind profile is written as a constant wind")
    _sub(c, "launchaltitude", site.altitude)
    _sub(c, "launchlatitude", site.latitude)
    _sub(c, "launchlongitude", site.longitude)
    _sub(c, "geodeticmethod", "spherical")
    env = rocket.environment
    if env.temperature_offset or env.pressure_scale != 1.0:
        # OpenRocket's extended ISA: the air at the launch altitude
        from dynamics.atmosphere import Atmosphere

        t_std, p_std = Atmosphere().at(site.altitude)[:2]
        atm = _sub(c, "atmosphere", model="extendedisa")
        t = env.ground_temperature
        _sub(atm, "basetemperature", t if t is not None else t_std + env.temperature_offset)
        p = env.ground_pressure
        _sub(atm, "basepressure", p if p is not None else p_std * env.pressure_scale)
    else:
        _sub(c, "atmosphere", model="isa")
    _sub(c, "timestep", 0.05)

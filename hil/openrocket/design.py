"""An OpenRocket design as our rocket file: the TOML data and the list of what was
approximated or left out."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from hil.errors import UserError
from hil.openrocket import values as v
from hil.openrocket.archive import read_ork
from hil.openrocket.mass import body_shape, dry_mass, fin_count, polygon
from hil.openrocket.motor import find_motor, motor_choice
from hil.openrocket.protuberances import launch_lugs, no_drag, rail_buttons
from hil.openrocket.tree import Component, Tree, fin_points, read_stages

# OpenRocket's surface finishes -> roughness in m
FINISH_ROUGHNESS = {
    "rough": 500e-6,
    "unfinished": 150e-6,
    "normal": 60e-6,
    "smooth": 20e-6,
    "finishpolished": 2e-6,
    "polished": 2e-6,
}
PROFILES = {"square": "square", "rounded": "rounded", "airfoil": "airfoil"}
PARACHUTE_AUTO_CD = 0.8
STREAMER_CD = 0.6  # OpenRocket estimates a streamer's CD from its aspect ratio; ~0.5..0.8


@dataclass
class Imported:
    """An imported design: the rocket-file data, what could not be carried over, and
    OpenRocket's stored results."""

    data: dict
    warnings: list[str] = field(default_factory=list)
    designation: str = ""
    version: str = ""
    creator: str = ""
    flightdata: dict = field(default_factory=dict)


_r = v.sig


def import_design(
    ork: str | Path, out: str | Path, motor: str | Path | None = None, simulation: int = 1
) -> Imported:
    """Read ``ork`` and build the rocket-file data for a TOML written at ``out``."""
    try:
        return _import_design(ork, out, motor, simulation)
    except (ArithmeticError, ValueError) as exc:  # a value no check above foresaw
        raise UserError(
            f"{ork}: the design holds a value that cannot be used ({type(exc).__name__}: "
            f"{str(exc)[:80]}); expected an OpenRocket design with physical dimensions"
        ) from None


def _import_design(
    ork: str | Path, out: str | Path, motor: str | Path | None, simulation: int
) -> Imported:
    doc = read_ork(ork)
    trees = read_stages(doc)
    if len(trees) > 1:
        from hil.openrocket.staged import import_staged

        return import_staged(doc, trees, ork, out, motor, simulation)
    tree = trees[0]
    w = tree.warnings
    data: dict = {}
    d_max = 2.0 * max(max(b.r_fore, b.r_aft) for b in tree.bodies)
    name = v.text(doc.root.find("rocket"), "name") or Path(ork).stem
    data["rocket"] = {"name": name, "diameter": _r(d_max)}
    data["body"] = _bodies(tree, w)
    fins = _fins(tree, w)
    if fins:
        data["fins"] = fins
    m = dry_mass(tree)
    if m.mass <= 0:
        raise UserError(f"{ork}: the design has no mass (no materials, masses or overrides)")
    data["mass"] = {
        "dry_mass": _r(m.mass),
        "dry_cg": _r(m.cg),
        "dry_inertia": [_r(max(i, 1e-9)) for i in m.inertia],
    }
    w.append(
        "dry mass from material densities and geometry (thin shells, annuli, fin planforms; "
        "no tabs, fillets or glue), with OpenRocket's overrides where set; inertia estimated"
    )
    sims = doc.root.findall("simulations/simulation")
    sim = _simulation(sims, simulation, ork, tree)
    choice = motor_choice(tree, sim)
    data["motor"] = find_motor(choice, tree, Path(ork), Path(out), motor, w)
    data["aero"] = _aero(tree, w)
    launch_tables(data, sim, tree, w)
    buttons, button_drag = rail_buttons(tree, w)
    if buttons:
        data["launch"]["rail_buttons"] = buttons
    if button_drag:
        data["rail_buttons"] = button_drag
    lugs = launch_lugs(tree, d_max, w)
    if lugs:
        data["launch_lug"] = lugs
    recovery = _recovery(tree, choice, w)
    if recovery:
        data["recovery"] = recovery
    fd = sim.find("flightdata") if sim is not None else None
    flight = {k: float(x) for k, x in (fd.attrib.items() if fd is not None else []) if _isnum(x)}
    return Imported(data, w, choice.designation, doc.version, doc.creator, flight)


def _isnum(x: str) -> bool:
    try:
        return math.isfinite(float(x))
    except ValueError:
        return False


def _simulation(sims: list[ET.Element], n: int, ork, tree: Tree) -> ET.Element | None:
    if not sims:
        if n != 1:
            raise UserError(f"--simulation {n}: {ork} holds no simulations")
        return None
    if not 1 <= n <= len(sims):
        listed = "; ".join(_sim_entry(tree, k, s) for k, s in enumerate(sims, 1))
        raise UserError(f"--simulation {n}: {ork} holds simulations 1..{len(sims)}: {listed}")
    return sims[n - 1]


def _sim_entry(tree: Tree, k: int, sim: ET.Element) -> str:
    """``2 'Windy day' (AeroTech J350W)``: a simulation's number, name and motor."""
    name = v.text(sim, "name", "") or ""
    try:
        c = motor_choice(tree, sim)
        motor = " ".join(x for x in (c.manufacturer, c.designation) if x) or "unnamed motor"
    except UserError:
        motor = "no motor"
    return f"{k}" + (f" {name!r}" if name else "") + f" ({motor})"


def _bodies(tree: Tree, w: list[str]) -> list[dict]:
    out = []
    for b in tree.bodies:
        el = b.el
        if b.kind == "nosecone":
            shape, param = body_shape(b)
            sec = {"kind": "nose", "shape": shape, "length": _r(b.length)}
            raw = (v.text(el, "shape", "") or "").lower()
            if shape == "ogive" and abs(param - 1.0) > 1e-6:
                w.append(
                    f"nose cone {b.name!r}: OpenRocket ogive with shape parameter {param:g} "
                    "flown as a tangent ogive (parameter 1)"
                )
            elif shape == "power":
                sec["power"] = _r(min(max(param, 1e-3), 1.0))
            elif shape == "parabolic":
                sec["parabolic_k"] = _r(min(max(param, 0.0), 1.0))
            elif shape == "haack":
                if abs(param) < 1e-9:
                    sec = {"kind": "nose", "shape": "vonkarman", "length": _r(b.length)}
                else:
                    sec["haack_c"] = _r(min(max(param, 0.0), 2.0 / 3.0))
            elif raw not in ("conical", "ogive", "ellipsoid", "power", "parabolic", "haack"):
                w.append(f"nose cone {b.name!r}: unknown shape {raw!r} flown as a cone")
            if v.flag(el, "isflipped"):
                raise UserError(
                    f"<nosecone> {b.name!r}: a flipped nose cone (tail cone) is not supported"
                )
            sec["diameter"] = _r(2 * b.r_aft)
        elif b.kind == "bodytube":
            sec = {"kind": "tube", "length": _r(b.length), "diameter": _r(2 * b.r_fore)}
        else:
            shape, _ = body_shape(b)
            if shape != "cone":
                w.append(f"transition {b.name!r}: shape {shape} flown as a straight (conical) one")
            sec = {"kind": "transition", "length": _r(b.length), "aft_diameter": _r(2 * b.r_aft)}
        out.append(sec)
    # consecutive components must meet: a step between them is flown as a short transition
    for i in range(1, len(tree.bodies)):
        a, b = tree.bodies[i - 1], tree.bodies[i]
        if abs(a.r_aft - b.r_fore) > 1e-6:
            raise UserError(
                f"<{b.kind}> {b.name!r}: its fore radius {b.r_fore:g} m does not meet the aft "
                f"radius {a.r_aft:g} m of {a.name!r} (a step in the body is not supported)"
            )
    return out


def _fins(tree: Tree, w: list[str], x0: float = 0.0) -> list[dict]:
    """The fin sets, their stations measured from ``x0`` (a stage's fore end)."""
    out = []
    names: set[str] = set()
    suffix: dict[str, int] = {}  # the next number to try after a base name
    for c in tree.all:
        if c.kind not in ("trapezoidfinset", "ellipticalfinset", "freeformfinset"):
            continue
        el = c.el
        if c.kind == "trapezoidfinset":
            cr, ct = v.number(el, "rootchord"), v.number(el, "tipchord")
            span, sweep = v.number(el, "height"), v.number(el, "sweeplength", 0.0)
            x_le = c.x
        elif c.kind == "ellipticalfinset":
            cr, span = v.number(el, "rootchord"), v.number(el, "height")
            ct = cr * (math.pi / 2.0 - 1.0)  # same area pi/4 cr h, span and root chord
            sweep = (cr - ct) / 2.0  # symmetric about mid-chord, as the ellipse
            x_le = c.x
            w.append(
                f"fin set {c.name!r}: elliptical fins flown as the trapezoid of the same "
                f"area, span and root chord (tip chord {ct:.4g} m)"
            )
        else:
            cr, ct, span, sweep, x_le = _freeform_equivalent(c, w)
        thickness = v.number(el, "thickness", 0.003, positive=True)  # a fin has one
        profile = PROFILES.get((v.text(el, "crosssection", "square") or "").lower(), "square")
        name, k = c.name, suffix.get(c.name, 2)
        while name in names:  # "tail", "tail 2", ...: each base name's count goes on
            name, k = f"{c.name} {k}", k + 1
        suffix[c.name] = k
        names.add(name)
        rot = v.number(el, "angleoffset", v.number(el, "rotation", 0.0))
        fin = {
            "name": name,
            "count": fin_count(el),
            "root_chord": _r(cr),
            "tip_chord": _r(max(ct, 0.0)),
            "span": _r(span),
            "sweep_length": _r(sweep),
            "thickness": _r(max(thickness, 1e-4)),
            "profile": profile,
            "position": _r(x_le - x0),
            "roll_offset_deg": _r(rot),
            "cant_deg": _r(v.number(el, "cant", 0.0)),
        }
        if v.text(el, "tabheight") and v.number(el, "tabheight", 0.0) > 0:
            w.append(f"fin set {c.name!r}: the fin tab is left out of the mass")
        out.append(fin)
    return out


def _freeform_equivalent(c: Component, w: list[str]):
    """The trapezoid keeping a free-form fin's area, span, root chord and chordwise
    area centroid: tip = 2 A / span - root; the sweep from the centroid formula."""
    pts = fin_points(c.el)
    area, cx, _ = polygon(pts)
    root = [p[0] for p in pts if abs(p[1]) < 1e-9] or [p[0] for p in pts]
    x0 = min(root)
    cr = max(root) - x0
    span = max(p[1] for p in pts)
    if cr <= 0 or span <= 0:
        raise UserError(f"<freeformfinset> {c.name!r}: a fin with no root chord or no span")
    ct = 2.0 * area / span - cr
    if ct < 0:
        w.append(
            f"fin set {c.name!r}: free-form fin too pointed for a trapezoid of its area; "
            "tip chord set to 0 (area not kept)"
        )
        ct = 0.0
    xc = cx - x0
    sweep = (3.0 * (cr + ct) * xc - (cr * cr + cr * ct + ct * ct)) / (cr + 2.0 * ct)
    w.append(
        f"fin set {c.name!r}: free-form fin ({len(pts)} points) flown as the trapezoid of "
        f"the same area, span, root chord and area centroid (tip chord {ct:.4g} m, sweep "
        f"{sweep:.4g} m)"
    )
    return cr, ct, span, sweep, c.x + x0


def _aero(tree: Tree, w: list[str]) -> dict:
    finishes = {}
    for c in tree.all:
        f = v.text(c.el, "finish")
        if f:
            area = c.length * max(c.r_fore, c.r_aft, 1e-3)
            finishes[f.lower()] = finishes.get(f.lower(), 0.0) + area
    aero: dict = {"drag": "buildup"}
    if finishes:
        main = max(finishes, key=finishes.get)
        aero["roughness"] = FINISH_ROUGHNESS.get(main, 60e-6)
        if len(finishes) > 1:
            w.append(
                f"surface finishes differ between components ({', '.join(sorted(finishes))}); "
                f"the roughness of the largest surfaces' ({main}) is used for all"
            )
    st = tree.stage
    whole = st.find("overridesubcomponentscd")
    covers = (
        v.flag(st, "overridesubcomponentscd")
        if whole is not None
        else v.flag(st, "overridesubcomponents")
    )
    if st.find("overridecd") is not None and covers:
        cd = v.number(st, "overridecd")
        if not 0.0 < cd <= 100.0:
            raise UserError(f"<stage> <overridecd> {cd:g}: expected 0 < CD <= 100")
        # the whole rocket's CD: a constant table (power on and off alike)
        w.append(f"the stage's CD override {cd:g} flown as a constant cd_table at every Mach")
        return {"drag": "table", "cd_table": [[0.0, cd], [10.0, cd]]}
    for c in tree.all:
        if c.el.find("overridecd") is not None and not no_drag(c):
            w.append(f"{c.kind} {c.name!r}: OpenRocket's CD override is not carried over")
    return aero


def _launch(cond: ET.Element | None, tree: Tree, w: list[str]):
    launch: dict = {}
    wind: dict = {}
    env: dict = {}
    if cond is None:
        return launch, wind, env
    launch["rail_length"] = _r(max(v.number(cond, "launchrodlength", 1.0), 0.01))
    angle = v.number(cond, "launchrodangle", 0.0)  # degrees from vertical
    elev = 90.0 - abs(angle)
    if elev < 10.0:
        raise UserError(f"<launchrodangle> {angle:g} deg from vertical: at most 80 deg is flown")
    launch["elevation_deg"] = _r(elev)
    direction = v.number(cond, "launchroddirection", 90.0)  # degrees, azimuth from north
    if angle < 0:
        direction += 180.0
    launch["azimuth_deg"] = _r(direction % 360.0)
    into_wind = v.text(cond, "launchintowind", "false") == "true"
    launch["latitude"] = _r(min(max(v.number(cond, "launchlatitude", 28.61), -89.0), 89.0))
    launch["longitude"] = _r(v.number(cond, "launchlongitude", -80.6))
    launch["altitude"] = _r(v.number(cond, "launchaltitude", 0.0))
    wind_el = _wind_element(cond)
    if wind_el is not None and wind_el.get("model") == "multilevel":
        rows = []
        for lvl in wind_el.findall("windlevel"):
            try:
                h, s = float(lvl.get("altitude", "0")), float(lvl.get("speed", "0"))
                d = math.degrees(float(lvl.get("direction", "0"))) % 360.0
            except ValueError:
                raise UserError(
                    "<windlevel>: altitude, speed or direction is not a number"
                ) from None
            if not all(math.isfinite(x) for x in (h, s, d)):
                raise UserError("<windlevel>: altitude, speed or direction is not finite")
            rows.append([_r(h), _r(s), _r(d)])
        if rows:
            wind = {"profile": "table", "table": rows}
        w.append("multi-level wind: the turbulence of each level is not carried over")
    else:
        src = wind_el if wind_el is not None else cond
        speed = v.number(src, "speed" if wind_el is not None else "windaverage", 0.0)
        direction_rad = v.number(src, "direction" if wind_el is not None else "winddirection", 0.0)
        if wind_el is not None:
            sd = v.number(wind_el, "standarddeviation", 0.0)
            turb = sd / speed if speed > 0 else 0.0
        else:
            turb = v.number(cond, "windturbulence", 0.0)
        if speed > 0:
            wind = {"profile": "constant", "speed": _r(speed)}
            wind["direction_deg"] = _r(math.degrees(direction_rad) % 360.0)
            if cond.find("winddirection") is None and wind_el is None:
                w.append("the design's format has no wind direction: the wind blows from north")
            if turb > 0:
                # Dryden at low altitude: sigma_w = 0.1 W20; sigma = intensity x mean speed
                w20 = min(10.0 * turb * speed, 50.0)
                wind["turbulence"] = _r(w20)
                w.append(
                    f"wind turbulence intensity {turb:.3g} (OpenRocket's pink noise) flown as "
                    f"Dryden turbulence with W20 = {w20:.3g} m/s (sigma = 0.1 W20)"
                )
    if into_wind and abs(angle) > 0:
        if wind.get("profile") == "constant":
            # the rod leans into the wind: its azimuth is where the wind blows from
            launch["azimuth_deg"] = wind["direction_deg"]
        else:
            w.append("'launch into the wind' with no mean wind: the stored rod direction is used")
    atm = cond.find("atmosphere")
    if atm is not None and atm.get("model", "isa") != "isa":
        env.update(_site_air(atm, launch["altitude"], w))
    return launch, wind, env


def _site_air(atm: ET.Element, altitude: float, w: list[str]) -> dict:
    """OpenRocket's extended ISA (temperature and pressure at the launch altitude) as
    ``[environment] ground_temperature`` and ``ground_pressure``, held inside our ranges."""
    from dynamics.atmosphere import Atmosphere
    from hil.config import flight_sections as fs

    t_std, p_std = Atmosphere().at(min(max(altitude, -400.0), 8000.0))[:2]
    margin = 1.0 - 1e-6  # the rounding of the written figures stays inside the ranges
    d_max = fs.TEMPERATURE_OFFSET_MAX * margin
    lo_t, hi_t = max(t_std - d_max, 180.0), min(t_std + d_max, 340.0)
    lo_p = fs.PRESSURE_RATIO_MIN / margin * p_std
    hi_p = fs.PRESSURE_RATIO_MAX * margin * p_std
    t = v.number(atm, "basetemperature", t_std)
    p = v.number(atm, "basepressure", p_std)
    t_in, p_in = min(max(t, lo_t), hi_t), min(max(p, lo_p), hi_p)
    if t_in != t:
        w.append(f"site temperature {t:g} K held at {t_in:.6g} K (the standard +-60 K)")
    if p_in != p:
        w.append(
            f"site pressure {p:g} Pa held at {p_in:.6g} Pa ({fs.PRESSURE_RATIO_MIN:g}.."
            f"{fs.PRESSURE_RATIO_MAX:g} of the standard {p_std:.0f} Pa at the pad)"
        )
    out = {"ground_temperature": _r(t_in), "ground_pressure": _r(p_in)}
    w.append(
        "OpenRocket's site temperature and pressure flown as the standard profile shifted "
        "by their difference (OpenRocket re-lapses to 216.65 K at 11 km)"
    )
    return out


def _wind_element(cond: ET.Element) -> ET.Element | None:
    """The wind model the simulation uses: format 1.10 writes an average and a multi-level
    one and names the one in use in <windmodeltype>; older formats have neither."""
    winds = cond.findall("wind")
    kind = "".join(ch for ch in (v.text(cond, "windmodeltype", "") or "").lower() if ch.isalpha())
    for el in winds:
        if kind and (el.get("model") or "").lower() == kind:
            return el
    return winds[0] if winds else None


def _recovery(tree: Tree, choice, w: list[str]) -> dict:
    chutes = []
    for c in tree.all:
        if c.kind not in ("parachute", "streamer"):
            continue
        el = c.el
        cd_raw = v.text(el, "cd", "auto") or "auto"
        if c.kind == "parachute":
            cd = PARACHUTE_AUTO_CD if cd_raw.startswith("auto") else v.number(el, "cd")
            area = math.pi * v.number(el, "diameter") ** 2 / 4.0
        else:
            cd = STREAMER_CD if cd_raw.startswith("auto") else v.number(el, "cd")
            area = v.number(el, "striplength") * v.number(el, "stripwidth")
            if cd_raw.startswith("auto"):
                w.append(f"streamer {c.name!r}: automatic CD taken as {STREAMER_CD}")
        dep = el  # the flight configuration's own deployment (1.10), else the default one
        for dc in el.findall("deploymentconfiguration"):
            if choice.config_id and dc.get("configid") == choice.config_id:
                if dc.find("deployevent") is not None:
                    dep = dc
        event = (v.text(dep, "deployevent", "ejection") or "ejection").lower()
        delay = v.number(dep, "deploydelay", 0.0)
        chute: dict = {"cd_area": _r(max(cd * area, 1e-4)), "delay": _r(max(delay, 0.0))}
        if event == "apogee":
            chute["trigger"] = "apogee"
        elif event == "altitude":
            chute["trigger"] = "altitude"
            chute["altitude"] = _r(v.number(dep, "deployaltitude", 0.0))
        elif event == "ejection":
            if choice.delay is None:
                w.append(f"{c.kind} {c.name!r}: deploys at ejection but the motor is plugged")
                continue
            chute["trigger"] = "burnout"
            chute["delay"] = _r(delay + choice.delay)
        else:
            w.append(f"{c.kind} {c.name!r}: deploy event {event!r} not carried over")
            continue
        chutes.append((c.name, chute))
    if not chutes:
        return {}
    # the altitude-deployed one is the main; the first other one the drogue
    mains = [x for x in chutes if x[1]["trigger"] == "altitude"]
    drogues = [x for x in chutes if x[1]["trigger"] != "altitude"]
    out = {}
    if drogues:
        out["drogue"] = drogues[0][1]
    if mains:
        out["main"] = mains[0][1]
    elif len(drogues) > 1:
        out["main"] = drogues[1][1]
    kept = {id(d) for d in out.values()}
    for name, chute in chutes:
        if id(chute) not in kept:
            w.append(f"recovery device {name!r} not carried over (we fly a drogue and a main)")
    return out


def launch_tables(data: dict, sim, tree, w: list[str]) -> None:
    """``[launch]``, ``[wind]`` and ``[environment]`` into ``data`` from the chosen
    simulation's conditions (an empty ``[launch]`` and a warning without one)."""
    if sim is not None:
        launch, wind, env = _launch(sim.find("conditions"), tree, w)
        data["launch"] = launch
        if wind:
            data["wind"] = wind
        if env:
            data["environment"] = env
    else:
        w.append("the design has no simulation: launch and wind left at our defaults")
        data["launch"] = {}

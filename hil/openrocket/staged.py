"""A multi-stage OpenRocket design as ``[[stages]]``: each stage's body, fins, mass,
motor clusters and recovery on its own stations, and OpenRocket's ignition and
separation events as our ``separation_delay_s`` and ``ignition_delay_s``.

Our stages separate at the lower stage's burnout plus ``separation_delay_s`` and the
stage above lights ``ignition_delay_s`` after; OpenRocket's events are turned into those
two delays, measured from the lower stage's burnout. What does not fit (a stage above
lit at launch or before the separation, a booster lit late, motors of one stage lit at
different times) is refused with one line.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from hil.errors import UserError
from hil.openrocket import values as v
from hil.openrocket.archive import OrkDocument
from hil.openrocket.mass import dry_mass
from hil.openrocket.motor import MotorChoice, configuration, find_motor, stage_motors
from hil.openrocket.protuberances import rail_buttons
from hil.openrocket.tree import Tree

_r = v.sig


def import_staged(doc: OrkDocument, trees: list[Tree], ork, out, motor, simulation: int):
    """The rocket-file data of a design of 2..4 stages (top first)."""
    from hil.openrocket import design as d

    w = trees[0].warnings
    whole = Tree(doc, trees[0].stage, [b for t in trees for b in t.bodies], [], w)
    whole.all = [c for t in trees for c in t.all]
    d_max = 2.0 * max(max(b.r_fore, b.r_aft) for b in whole.bodies)
    name = v.text(doc.root.find("rocket"), "name") or Path(ork).stem
    data: dict = {"rocket": {"name": name, "diameter": _r(d_max)}}
    sims = doc.root.findall("simulations/simulation")
    sim = d._simulation(sims, simulation, ork, whole)
    config = configuration(whole, sim)
    _check_active(doc, config, len(trees))
    choices = [_motors(t, config, i, len(trees)) for i, t in enumerate(trees)]
    stages = []
    names: set[str] = set()
    fin_names: set[str] = set()
    for i, t in enumerate(trees):
        st = _stage(t, choices[i], names, Path(ork), Path(out), motor, w, d)
        for f in st.get("fins", []):  # fin names are unique over the whole stack
            base, k = f["name"], 2
            while f["name"] in fin_names:
                f["name"], k = f"{base} {k}", k + 1
            fin_names.add(f["name"])
        stages.append(st)
    for i in range(len(trees) - 1):
        sep, ign = _timing(trees[i], trees[i + 1], choices[i], choices[i + 1][0], config)
        stages[i + 1]["separation_delay_s"] = _r(sep)
        stages[i]["ignition_delay_s"] = _r(ign)
    data["stages"] = stages
    w.append(
        "dry mass of each stage from material densities and geometry (thin shells, annuli, "
        "fin planforms; no tabs, fillets or glue), with OpenRocket's overrides where set; "
        "inertia estimated"
    )
    data["aero"] = d._aero(whole, w)
    d.launch_tables(data, sim, whole, w)
    buttons, drag = rail_buttons(whole, w)
    if buttons:
        data["launch"]["rail_buttons"] = buttons
    if drag:
        w.append("rail buttons of a staged design: their drag is not carried over")
    if any(c.kind == "launchlug" for c in whole.all):
        w.append("launch lugs of a staged design: their drag is not carried over")
    fd = sim.find("flightdata") if sim is not None else None
    flight = {k: float(x) for k, x in (fd.attrib.items() if fd is not None else []) if d._isnum(x)}
    designation = "; ".join(c.designation for cs in choices for c in cs)
    return d.Imported(data, w, designation, doc.version, doc.creator, flight)


def _check_active(doc: OrkDocument, config: str, n: int) -> None:
    for mc in doc.root.findall("rocket/motorconfiguration"):
        if mc.get("configid") != config:
            continue
        for st in mc.findall("stage"):
            if (st.get("active") or "true").lower() == "false":
                k = int(st.get("number", "0"))
                raise UserError(
                    f"<motorconfiguration> {config}: stage {k + 1} of {n} is switched off in "
                    "this configuration (every stage is flown)"
                )


def _motors(t: Tree, config: str, i: int, n: int) -> list[MotorChoice]:
    found = stage_motors(t, config)
    where = f"<stage> {v.text(t.stage, 'name') or i + 1!r}"
    if not found:
        raise UserError(
            f"{where}: no motor in the flight configuration {config or '(default)'} (every "
            "stage of a staged rocket needs one)"
        )
    timings = {(c.ignition_event, c.ignition_delay) for c in found}
    if len(timings) > 1:
        raise UserError(
            f"{where}: its motors light at different times ({sorted(timings)}); the motors of "
            "one stage are flown lit together"
        )
    event, delay = found[0].ignition_event, found[0].ignition_delay
    if i == n - 1 and (event not in ("automatic", "launch") or delay > 0):
        raise UserError(
            f"{where}: the bottom stage lights at {event!r} + {delay:g} s; it is flown lit at "
            "the launch (automatic or launch, no delay)"
        )
    if i < n - 1 and event not in ("automatic", "ejection", "burnout"):
        raise UserError(
            f"{where}: ignition event {event!r}; a stage above lights on the stage below's "
            "burnout or ejection (automatic, burnout, ejection)"
        )
    return found


def _stage(t: Tree, choices, names: set[str], ork: Path, out: Path, motor, w, d) -> dict:
    base = v.text(t.stage, "name") or "stage"
    name, k = base, 2
    while name in names:
        name, k = f"{base} {k}", k + 1
    names.add(name)
    st: dict = {"name": name, "body": d._bodies(t, w)}
    fins = d._fins(t, w, t.x0)
    for f in fins:
        if f["position"] < 0.0:  # OpenRocket lets a root reach onto the stage above
            w.append(
                f"fin set {f['name']!r}: its root begins {-f['position']:.4g} m ahead of its "
                f"stage {name!r}; flown moved aft to the stage's fore end (a stage carries "
                "its own fins)"
            )
            f["position"] = 0.0
    if fins:
        st["fins"] = fins
    m = dry_mass(t)
    if m.mass <= 0:
        raise UserError(f"<stage> {name!r}: the stage has no mass (no materials or overrides)")
    st["mass"] = {
        "dry_mass": _r(m.mass),
        "dry_cg": _r(m.cg - t.x0),
        "dry_inertia": [_r(max(i, 1e-9)) for i in m.inertia],
    }
    motors = []
    for c in choices:
        table = find_motor(c, t, ork, out, motor, w, t.x0)
        table.pop("ignition_delay", None)  # the stage's timing carries it
        if c.count > 1:
            table["count"] = c.count
            table["radial_position"] = _r(c.radial_position)
            table["roll_offset_deg"] = _r(c.roll_deg % 360.0)
        motors.append(table)
    st["motors"] = motors
    recovery = d._recovery(t, choices[0], w)
    if recovery:
        st["recovery"] = recovery
    return st


def _separation(stage: ET.Element, config: str) -> tuple[str, float]:
    el = stage
    for c in stage.findall("separationconfiguration"):
        if config and c.get("configid") == config:
            el = c
    event = (v.text(el, "separationevent", "upperignition") or "").lower()
    return event, max(v.number(el, "separationdelay", 0.0), 0.0)


def _timing(upper: Tree, lower: Tree, up: list[MotorChoice], low: MotorChoice, config: str):
    """(separation_delay_s of the lower stage, ignition_delay_s of the upper one): both from
    the lower stage's burnout."""
    event, ign_delay = up[0].ignition_event, up[0].ignition_delay
    where = f"<stage> {v.text(upper.stage, 'name') or 'upper'!r}"
    if event in ("automatic", "ejection"):
        if low.delay is None:
            raise UserError(
                f"{where}: lit by the ejection charge of a plugged motor ({low.designation}) "
                "below it: it never lights"
            )
        t_ign = low.delay + ign_delay
    else:  # burnout of the stage below
        t_ign = ign_delay
    sep_event, sep_delay = _separation(lower.stage, config)
    lname = f"<stage> {v.text(lower.stage, 'name') or 'lower'!r}"
    if sep_event == "upperignition":
        t_sep = t_ign + sep_delay
    elif sep_event == "burnout":
        t_sep = sep_delay
    elif sep_event == "ejection":
        if low.delay is None:
            raise UserError(f"{lname}: separates at the ejection of a plugged motor: never")
        t_sep = low.delay + sep_delay
    else:
        raise UserError(
            f"{lname}: separation event {sep_event!r}; a stage separates at its burnout, its "
            "ejection or the upper stage's ignition (plus a delay)"
        )
    if t_ign < t_sep - 1e-9:
        raise UserError(
            f"{where}: lights {t_sep - t_ign:g} s before the stage below separates; our upper "
            "stages light at or after the separation"
        )
    return t_sep, t_ign - t_sep

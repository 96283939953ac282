"""The component tree of an OpenRocket design, placed on our stations (m from the nose tip).

Body components (nose cone, body tubes, transitions) follow each other along the stage;
every other component is placed relative to its parent by ``<position type=...>`` (format
1.0..1.7) or ``<axialoffset method=...>`` (1.8 and later; it wins when both are present).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

from hil.errors import UserError
from hil.openrocket import values as v
from hil.openrocket.archive import OrkDocument

# a rocket has tens of components, nested a few deep; past these a design is refused
MAX_COMPONENTS = 1000
MAX_NESTING = 32
BODY_KINDS = ("nosecone", "bodytube", "transition")
FIN_KINDS = ("trapezoidfinset", "ellipticalfinset", "freeformfinset")
INNER_KINDS = (
    "innertube",
    "tubecoupler",
    "centeringring",
    "bulkhead",
    "engineblock",
    "launchlug",
    "railbutton",
    "parachute",
    "streamer",
    "shockcord",
    "masscomponent",
)
REFUSED = {
    "tubefinset": "tube fin sets",
    "ringcomponent": "ring components",
    "podset": "pods",
    "boosterset": "boosters (parallel stages)",
    "parallelstage": "parallel stages (boosters)",
    "stage": "stages nested in a component",
}
MAX_STAGES = 4  # as the rocket file's [[stages]]
# OpenRocket's nose and transition shapes -> ours
SHAPES = {
    "conical": "cone",
    "ogive": "ogive",
    "ellipsoid": "elliptical",
    "power": "power",
    "parabolic": "parabolic",
    "haack": "haack",
}


@dataclass
class Component:
    """One placed component: its element, kind, fore station and axial length."""

    el: ET.Element
    kind: str
    name: str
    x: float
    length: float
    parent: Component | None = None
    children: list[Component] = field(default_factory=list)
    # body components: radii at the fore and aft ends; others: the parent's inner radius
    r_fore: float = 0.0
    r_aft: float = 0.0
    r_inner: float = 0.0


@dataclass
class Tree:
    """One stage of the design: its body sections in order and every component, placed on
    the stack's stations; ``x0`` is the stage's fore end (0 for the top stage)."""

    doc: OrkDocument
    stage: ET.Element
    bodies: list[Component]
    all: list[Component]
    warnings: list[str]
    x0: float = 0.0

    @property
    def length(self) -> float:
        """Length of the body from the nose tip to the aft end (m)."""
        return self.bodies[-1].x + self.bodies[-1].length


def _name(el: ET.Element) -> str:
    return v.text(el, "name") or el.tag


def refuse(el: ET.Element, what: str) -> UserError:
    """The one-line error for a component kind the import does not support."""
    return UserError(f"<{el.tag}> {_name(el)!r}: {what} are not supported")


def _subs(el: ET.Element) -> list[ET.Element]:
    sub = el.find("subcomponents")
    return list(sub) if sub is not None else []


def read_tree(doc: OrkDocument) -> Tree:
    """The one-stage design's components with their stations (m from the nose tip);
    refuses a multi-stage design and what is not supported."""
    trees = read_stages(doc)
    if len(trees) > 1:
        raise UserError(
            f"{doc.path}: multi-stage designs are read by read_stages ({len(trees)} stages)"
        )
    return trees[0]


def read_stages(doc: OrkDocument) -> list[Tree]:
    """Every stage of the design, top first, with its components placed on the stack's
    stations (m from the nose tip); refuses what is not supported."""
    rocket = doc.root.find("rocket")
    if rocket is None:
        raise UserError(f"{doc.path}: no <rocket> in the design")
    stages = [c for c in _subs(rocket)]
    for c in stages:
        if c.tag != "stage":
            raise refuse(c, REFUSED.get(c.tag, f"<{c.tag}> components at the rocket level"))
    if not stages:
        raise UserError(f"{doc.path}: the design has no stage (an empty rocket)")
    if len(stages) > MAX_STAGES:
        raise UserError(
            f"{doc.path}: {len(stages)} stages; at most {MAX_STAGES} are flown "
            "(the rocket file's [[stages]])"
        )
    n = sum(len(sub) for st in stages for sub in st.iter("subcomponents"))
    if n > MAX_COMPONENTS:
        raise UserError(
            f"{doc.path}: {n} components, more than the {MAX_COMPONENTS} a design may have "
            "(a rocket has tens)"
        )
    warnings: list[str] = []
    per_stage: list[list[Component]] = []
    x = 0.0
    for stage in stages:
        bodies: list[Component] = []
        for el in _subs(stage):
            if el.tag not in BODY_KINDS:
                raise refuse(el, REFUSED.get(el.tag, f"<{el.tag}> components"))
            length = v.number(el, "length")
            if length <= 0:
                raise UserError(f"{v.where(el, 'length')}: a body component needs a length > 0")
            bodies.append(Component(el, el.tag, _name(el), x, length))
            x += length
        if not bodies:
            raise UserError(f"{doc.path}: the stage {_name(stage)!r} has no body components")
        per_stage.append(bodies)
    every = [b for bodies in per_stage for b in bodies]
    if every[0].kind != "nosecone":
        raise UserError(
            f"<{every[0].kind}> {every[0].name!r}: the design must begin with a nose cone"
        )
    for b in every[1:]:
        if b.kind == "nosecone":
            raise UserError(f"<nosecone> {b.name!r}: only the first body component can be a nose")
    _resolve_radii(every)  # across stages: an interstage tube takes the stage above's radius
    trees = []
    for stage, bodies in zip(stages, per_stage, strict=True):
        tree = Tree(doc, stage, bodies, list(bodies), warnings, bodies[0].x)
        for b in bodies:
            for el in _subs(b.el):
                _place(tree, el, b, 1)
        trees.append(tree)
    return trees


def _radius_slots(b: Component) -> tuple[float | v.Auto, float | v.Auto]:
    el = b.el
    if b.kind == "nosecone":
        return 0.0, v.maybe_auto(el, "aftradius")
    if b.kind == "bodytube":
        r = v.maybe_auto(el, "radius")
        return r, r
    return v.maybe_auto(el, "foreradius"), v.maybe_auto(el, "aftradius")


def _resolve_radii(bodies: list[Component]) -> None:
    """An automatic radius takes the neighbour's: a fore end the previous component's aft
    radius, an aft end the next one's fore radius (a tube either, the previous first).
    The cached number beside ``auto`` is used only when no neighbour has a value."""
    slots = [list(_radius_slots(b)) for b in bodies]
    for _ in range(len(bodies) + 1):
        changed = False
        for i, b in enumerate(bodies):
            fore, aft = slots[i]
            prev = slots[i - 1][1] if i > 0 else None
            nxt = slots[i + 1][0] if i + 1 < len(bodies) else None
            known = [r for r in (prev, nxt) if isinstance(r, float)]
            if b.kind == "bodytube" and isinstance(fore, v.Auto) and known:
                slots[i] = [known[0], known[0]]
                changed = True
                continue
            if isinstance(fore, v.Auto) and isinstance(prev, float):
                slots[i][0] = prev
                changed = True
            if isinstance(aft, v.Auto) and isinstance(nxt, float):
                slots[i][1] = nxt
                changed = True
        if not changed:
            break
    for i, b in enumerate(bodies):
        for j, r in enumerate(slots[i]):
            if isinstance(r, v.Auto):
                if r.cached is None:
                    raise UserError(
                        f"<{b.kind}> {b.name!r}: an automatic radius with no neighbour to take "
                        "it from and no stored value"
                    )
                slots[i][j] = r.cached
        b.r_fore, b.r_aft = float(slots[i][0]), float(slots[i][1])
        if b.r_aft <= 0 or (b.kind != "nosecone" and b.r_fore <= 0):
            raise UserError(f"<{b.kind}> {b.name!r}: a radius must be > 0")


def _axial(el: ET.Element) -> tuple[str, float]:
    off = el.find("axialoffset")
    if off is not None:
        return off.get("method", "top"), v.number(el, "axialoffset")
    pos = el.find("position")
    if pos is not None:
        return pos.get("type", "top"), v.number(el, "position")
    return "top", 0.0


def component_length(el: ET.Element) -> float:
    """Axial length of a component (m), by its kind."""
    tag = el.tag
    if tag in ("trapezoidfinset", "ellipticalfinset"):
        return v.number(el, "rootchord")
    if tag == "freeformfinset":
        pts = fin_points(el)
        return max(p[0] for p in pts) - min(p[0] for p in pts)
    if tag in ("parachute", "streamer", "shockcord", "masscomponent"):
        return v.number(el, "packedlength", 0.0)
    if tag == "railbutton":
        return v.number(el, "outerdiameter", 0.0)
    return v.number(el, "length", 0.0)


def fin_points(el: ET.Element) -> list[tuple[float, float]]:
    """A free-form fin's planform points (x, y in m), checked."""
    box = el.find("finpoints")
    pts = []
    for p in box if box is not None else []:
        try:
            pts.append((float(p.get("x", "")), float(p.get("y", ""))))
        except ValueError:
            raise UserError(
                f"<freeformfinset> {_name(el)!r}: a fin point is not a number"
            ) from None
    if len(pts) < 3 or not all(math.isfinite(a) and math.isfinite(b) for a, b in pts):
        raise UserError(f"<freeformfinset> {_name(el)!r}: fewer than 3 usable fin points")
    return pts


def inner_radius(c: Component, x: float) -> float:
    """The inside radius of body component ``c`` at station ``x`` (wall thickness off)."""
    if c.kind not in BODY_KINDS:
        return c.r_inner
    f = min(max((x - c.x) / c.length, 0.0), 1.0)
    r = c.r_fore + (c.r_aft - c.r_fore) * f
    t = v.thickness(c.el, 0.0)
    return 0.0 if t == v.FILLED else max(r - float(t), 0.0)


def _place(tree: Tree, el: ET.Element, parent: Component, depth: int) -> None:
    tag = el.tag
    if depth > MAX_NESTING:
        raise refuse(el, f"components nested more than {MAX_NESTING} deep")
    if tag == "motormount":  # a property of its tube, not a component
        return
    if tag in REFUSED or tag not in FIN_KINDS + INNER_KINDS:
        raise refuse(el, REFUSED.get(tag, f"<{tag}> components"))
    if tag == "innertube" and el.find("motormount") is None:
        cluster = (v.text(el, "clusterconfiguration", "single") or "single").lower()
        if cluster != "single":
            raise refuse(el, f"clusters ({cluster})")  # a cluster holds motors
    length = component_length(el)
    method, value = _axial(el)
    if method == "absolute":
        x = value
    elif method == "middle":
        x = parent.x + (parent.length - length) / 2.0 + value
    elif method == "bottom":
        x = parent.x + parent.length - length + value
    else:  # top, and "after" (which only body components have)
        x = parent.x + value
    c = Component(el, tag, _name(el), x, length, parent)
    c.r_inner = inner_radius(parent, x)
    if tag == "innertube":
        wall = v.number(el, "thickness", 0.0, nonneg=True)
        c.r_inner = max(v.number(el, "outerradius", 0.0) - wall, 0)
    parent.children.append(c)
    tree.all.append(c)
    for sub in _subs(el):
        _place(tree, sub, c, depth + 1)

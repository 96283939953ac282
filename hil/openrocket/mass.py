"""Dry mass, CG and inertia of an OpenRocket design from its components.

Each component's own mass is its override when OpenRocket has one, else material density
times geometry: thin shells for noses and transitions (wall thickness times the surface
of revolution), annuli for tubes and rings, planform area times thickness for fins, the
canopy area times the surface density plus the shroud lines for parachutes. Fin tabs,
fillets and the nose shoulder cap are left out. Inertia sums each component as rings,
discs, plates or points about the dry CG: an estimate to a few per cent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dynamics.aero.body import nose_radius
from hil.errors import UserError
from hil.openrocket import values as v
from hil.openrocket.tree import SHAPES, Component, Tree


@dataclass(frozen=True)
class Piece:
    """A mass element: mass, axial station, and its own moments about its own centre."""

    m: float
    x: float
    ixx: float = 0.0
    iyy: float = 0.0


@dataclass(frozen=True)
class MassResult:
    """Dry mass (kg), CG (m from the nose tip) and the principal inertias (kg m^2)."""

    mass: float
    cg: float
    inertia: tuple[float, float, float]


def _annulus(m_per_vol: float, ro: float, ri: float, x0: float, length: float) -> Piece:
    m = m_per_vol * math.pi * max(ro * ro - ri * ri, 0.0) * length
    r2 = ro * ro + ri * ri
    return Piece(m, x0 + length / 2.0, m * r2 / 2.0, m * (r2 / 4.0 + length * length / 12.0))


def _shell(profile, length: float, x0: float, t: float | str, rho: float) -> list[Piece]:
    """A body of revolution r(s), 0 <= s <= length: a shell of thickness t, or filled."""
    n = 60
    out = []
    for i in range(n):
        s0, s1 = length * i / n, length * (i + 1) / n
        r0, r1 = profile(s0), profile(s1)
        rm, ds = 0.5 * (r0 + r1), s1 - s0
        if t == v.FILLED:
            m = rho * math.pi * rm * rm * ds
            out.append(Piece(m, x0 + 0.5 * (s0 + s1), m * rm * rm / 2, m * rm * rm / 4))
        else:
            m = rho * 2.0 * math.pi * rm * math.hypot(ds, r1 - r0) * float(t)
            out.append(Piece(m, x0 + 0.5 * (s0 + s1), m * rm * rm, m * rm * rm / 2))
    return out


def _shoulder(c: Component, end: str, rho: float) -> list[Piece]:
    el = c.el
    r = v.number(el, f"{end}shoulderradius", 0.0)
    length = v.number(el, f"{end}shoulderlength", 0.0)
    t = v.number(el, f"{end}shoulderthickness", 0.0, nonneg=True)
    if r <= 0 or length <= 0:
        return []
    x0 = c.x + c.length if end == "aft" else c.x - length
    return [_annulus(rho, r, max(r - t, 0.0), x0, length)]


def body_shape(c: Component) -> tuple[str, float]:
    """A nose cone's or transition's shape name and parameter, in our terms."""
    shape = SHAPES.get((v.text(c.el, "shape", "conical") or "").lower(), "cone")
    param = v.number(c.el, "shapeparameter", 0.0)
    if shape == "ogive" and param <= 0.0:
        shape = "cone"
    return shape, param


def own_pieces(c: Component, tree: Tree) -> list[Piece]:
    """The mass pieces of a component itself (its subcomponents not included)."""
    el, kind = c.el, c.kind
    rho, _ = v.density(el)
    if kind == "nosecone":
        shape, param = body_shape(c)
        prof = lambda s: nose_radius(shape, param, c.r_aft, c.length, s)  # noqa: E731
        return _shell(prof, c.length, c.x, v.thickness(el), rho) + _shoulder(c, "aft", rho)
    if kind == "transition":
        prof = lambda s: c.r_fore + (c.r_aft - c.r_fore) * s / c.length  # noqa: E731
        pieces = _shell(prof, c.length, c.x, v.thickness(el), rho)
        return pieces + _shoulder(c, "fore", rho) + _shoulder(c, "aft", rho)
    if kind == "bodytube":
        t = v.thickness(el)
        ri = 0.0 if t == v.FILLED else max(c.r_fore - float(t), 0.0)
        return [_annulus(rho, c.r_fore, ri, c.x, c.length)]
    if kind in ("innertube", "tubecoupler", "engineblock", "launchlug"):
        tag = "radius" if kind == "launchlug" else "outerradius"
        ro = v.maybe_auto(el, tag, 0.0)
        ro = c.r_inner if isinstance(ro, v.Auto) else ro
        if kind == "innertube":
            ro = v.number(el, "outerradius", 0.0)
        ri = max(ro - v.number(el, "thickness", 0.0, nonneg=True), 0.0)
        p = _annulus(rho, ro, ri, c.x, c.length)
        if kind == "launchlug":  # off the axis, on the body surface
            off = c.parent.r_fore if c.parent else 0.0
            return [Piece(p.m, p.x, p.ixx + p.m * (off + ro) ** 2, p.iyy)]
        return [p]
    if kind in ("centeringring", "bulkhead"):
        ro = v.maybe_auto(el, "outerradius", 0.0)
        ro = c.r_inner if isinstance(ro, v.Auto) else ro  # the parent's inside radius
        ri = v.maybe_auto(el, "innerradius", 0.0)
        if isinstance(ri, v.Auto):
            siblings = c.parent.children if c.parent else []
            tube = next((s for s in siblings if s.kind == "innertube"), None)
            ri = v.number(tube.el, "outerradius", 0.0) if tube is not None else 0.0
        return [_annulus(rho, float(ro), float(ri), c.x, c.length)]
    if kind == "railbutton":
        d = v.number(el, "outerdiameter", 0.0)
        h = v.number(el, "height", 0.0)
        m = rho * math.pi * d * d / 4.0 * h * max(int(v.number(el, "instancecount", 1)), 1)
        return [Piece(m, c.x + c.length / 2.0)]
    if kind in FIN_PIECES:
        return FIN_PIECES[kind](c, rho)
    return [Piece(_recovery_mass(c), c.x + c.length / 2.0)]


def _recovery_mass(c: Component) -> float:
    el = c.el
    if c.kind == "masscomponent":
        return v.number(el, "mass", 0.0)
    if c.kind == "shockcord":
        rho, _ = v.density(el)
        return rho * v.number(el, "cordlength", 0.0)
    if c.kind == "streamer":
        rho, _ = v.density(el)
        return rho * v.number(el, "striplength", 0.0) * v.number(el, "stripwidth", 0.0)
    rho, _ = v.density(el)
    d = v.number(el, "diameter", 0.0)
    line_rho, _ = v.density(el, "linematerial")
    lines = v.number(el, "linecount", 0.0) * v.number(el, "linelength", 0.0) * line_rho
    return rho * math.pi * d * d / 4.0 + lines


def _fin_set_pieces(c: Component, rho: float, area: float, x_c: float, span: float) -> list[Piece]:
    el = c.el
    count = fin_count(el)
    t = v.number(el, "thickness", 0.0, positive=True)
    m = rho * area * t * count
    r_b = c.parent.r_aft if c.parent else 0.0
    r_c = r_b + span / 2.0
    ixx = m * (r_c * r_c + span * span / 12.0)
    iyy = m * (r_c * r_c / 2.0 + c.length * c.length / 12.0) if count > 1 else m * r_c * r_c
    return [Piece(m, c.x + x_c, ixx, iyy)]


FIN_COUNT_MAX = 64


def fin_count(el) -> int:
    """A fin set's fin count, checked."""
    raw = v.text(el, "fincount") or v.text(el, "instancecount") or "1"
    try:
        count = float(raw)
    except ValueError:
        return 1
    if not 1 <= count <= FIN_COUNT_MAX:
        raise UserError(
            f"<{el.tag}> {v.text(el, 'name') or ''!r} <fincount>: {raw[:20]!r}; expected a "
            f"whole number of fins, 1 to {FIN_COUNT_MAX}"
        )
    return int(count)


def _trap(c: Component, rho: float) -> list[Piece]:
    el = c.el
    cr, ct = v.number(el, "rootchord"), v.number(el, "tipchord")
    h, sw = v.number(el, "height"), v.number(el, "sweeplength", 0.0)
    area = 0.5 * h * (cr + ct)
    x_c = trapezoid_centroid_x(cr, ct, sw)
    return _fin_set_pieces(c, rho, area, x_c, h)


def trapezoid_centroid_x(cr: float, ct: float, sweep: float) -> float:
    """Chordwise area centroid of a trapezoid fin, from the root leading edge."""
    if cr + ct <= 0:
        return 0.0
    return (sweep * (cr + 2 * ct) + cr * cr + cr * ct + ct * ct) / (3.0 * (cr + ct))


def _ellipse(c: Component, rho: float) -> list[Piece]:
    cr, h = v.number(c.el, "rootchord"), v.number(c.el, "height")
    return _fin_set_pieces(c, rho, math.pi / 4.0 * cr * h, cr / 2.0, h)


def polygon(pts: list[tuple[float, float]]) -> tuple[float, float, float]:
    """|area| and area centroid (x, y) of a closed polygon (shoelace formula)."""
    a = cx = cy = 0.0
    for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True):
        cross = x0 * y1 - x1 * y0
        a += cross
        cx += (x0 + x1) * cross
        cy += (y0 + y1) * cross
    if abs(a) < 1e-15:
        return 0.0, 0.0, 0.0
    return abs(a) / 2.0, cx / (3.0 * a), cy / (3.0 * a)


def _freeform(c: Component, rho: float) -> list[Piece]:
    from hil.openrocket.tree import fin_points

    pts = fin_points(c.el)
    area, cx, _ = polygon(pts)
    x0 = min(p[0] for p in pts)
    return _fin_set_pieces(c, rho, area, cx - x0, max(p[1] for p in pts))


FIN_PIECES = {"trapezoidfinset": _trap, "ellipticalfinset": _ellipse, "freeformfinset": _freeform}


def _override_subs(el, what: str, minor: int) -> bool:
    """Whether an override covers the subcomponents: one flag up to format 1.7, one per
    quantity (mass, cg, cd) from 1.8."""
    if el.find(f"overridesubcomponents{what}") is not None:
        return v.flag(el, f"overridesubcomponents{what}")
    return v.flag(el, "overridesubcomponents")


def pieces(c: Component, tree: Tree) -> list[Piece]:
    """A component with its subcomponents, OpenRocket's mass and CG overrides applied."""
    own = own_pieces(c, tree)
    subs = [p for child in c.children for p in pieces(child, tree)]
    out = apply_overrides(c.el, c.x, own, subs, tree.doc.minor)
    if c.kind == "innertube" and c.el.find("motormount") is not None:
        from hil.openrocket.cluster import layout

        lay = layout(c.el, c.name)  # each tube of a cluster with its contents, off the axis
        if lay.count > 1:
            k, r2 = lay.count, lay.radial_position**2
            out = [
                Piece(k * p.m, p.x, k * (p.ixx + p.m * r2), k * (p.iyy + p.m * r2 / 2)) for p in out
            ]
    return out


def apply_overrides(el, x_fore: float, own: list[Piece], subs: list[Piece], minor: int):
    """OpenRocket's mass and CG overrides of one component, on its own pieces and (as flagged)
    its subcomponents'."""
    mass_all = _override_subs(el, "mass", minor)
    cg_all = _override_subs(el, "cg", minor)
    if el.find("overridemass") is not None:
        target = v.number(el, "overridemass")
        scaled = own + subs if mass_all else own
        total = sum(p.m for p in scaled)
        if total > 0:
            k = target / total
            scaled = [Piece(p.m * k, p.x, p.ixx * k, p.iyy * k) for p in scaled]
        else:
            scaled = [Piece(target, x_fore)]
        own, subs = (scaled, []) if mass_all else (scaled, subs)
    if el.find("overridecg") is not None:
        target = x_fore + v.number(el, "overridecg")
        moved = own + subs if cg_all else own
        total = sum(p.m for p in moved)
        if total > 0:
            shift = target - sum(p.m * p.x for p in moved) / total
            moved = [Piece(p.m, p.x + shift, p.ixx, p.iyy) for p in moved]
        own, subs = (moved, []) if cg_all else (moved, subs)
    return own + subs


def dry_mass(tree: Tree) -> MassResult:
    """The whole stage's dry mass, CG and inertia [Ixx, Iyy, Izz] about the CG."""
    ps = [p for b in tree.bodies for p in pieces(b, tree)]
    if _stage_override(tree):  # a stage's override is on everything in it
        ps = apply_overrides(tree.stage, tree.x0, ps, [], tree.doc.minor)
    m = sum(p.m for p in ps)
    if m <= 0:
        return MassResult(0.0, tree.length / 2.0, (0.0, 0.0, 0.0))
    cg = sum(p.m * p.x for p in ps) / m
    ixx = sum(p.ixx for p in ps)
    iyy = sum(p.iyy + p.m * (p.x - cg) ** 2 for p in ps)
    return MassResult(m, cg, (ixx, iyy, iyy))


def _stage_override(tree: Tree) -> bool:
    st = tree.stage
    return st.find("overridemass") is not None or st.find("overridecg") is not None

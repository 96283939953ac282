"""Launch lugs and rail buttons of an OpenRocket design: their drag tables
(``[[launch_lug]]``, ``[rail_buttons]``) and the buttons' stations for the rail exit."""

from __future__ import annotations

from hil.openrocket import values as v
from hil.openrocket.tree import Component, Tree

_r = v.sig


def no_drag(c: Component) -> bool:
    """A lug or button whose CD OpenRocket overrides to 0 (as our export writes the buttons
    of a rocket file that gives their stations only): no drag, exactly."""
    return (
        c.kind in ("launchlug", "railbutton")
        and c.el.find("overridecd") is not None
        and v.number(c.el, "overridecd") == 0.0
    )


def _instances(c: Component) -> list[float]:
    """Fore-end stations of a component's instances (OpenRocket's instance count and
    separation, along the axis; one instance before format 1.8)."""
    n = min(max(int(v.number(c.el, "instancecount", 1)), 1), 64)
    sep = v.number(c.el, "instanceseparation", 0.0)
    return [c.x + i * sep for i in range(n)]


def rail_buttons(tree: Tree, w: list[str]) -> tuple[list[float] | None, dict]:
    """The fore and aft button stations for the rail exit, and the ``[rail_buttons]``
    table (size and every station) for their drag."""
    stations: list[float] = []
    drag_stations: list[float] = []
    sizes = []
    for c in tree.all:
        if c.kind != "railbutton":
            continue
        centres = [x + c.length / 2.0 for x in _instances(c)]
        stations += centres
        if no_drag(c):
            continue
        el = c.el
        od = v.number(el, "outerdiameter", 0.0097)
        height = v.number(el, "height", 0.0097)
        base = max(v.number(el, "baseheight", v.number(el, "standoff", 0.002)), 0.0)
        flange = max(v.number(el, "flangeheight", 0.002), 0.0)
        sizes.append(
            (od, v.number(el, "innerdiameter", 0.008), height, max(height - base - flange, 0.0))
        )
        drag_stations += centres
    if not stations:
        return None, {}
    drag: dict = {}
    on_body = [x for x in drag_stations if 0.0 < x <= tree.length]
    if len(on_body) < len(drag_stations):
        w.append("rail buttons off the body: their drag is not carried over")
    if len(on_body) > 16:
        w.append(f"{len(on_body)} rail buttons: the drag of the first 16 is carried over")
        on_body = sorted(on_body)[:16]
    if sizes and on_body:
        od, idia, h, ih = sizes[0]
        if any(s != sizes[0] for s in sizes[1:]):
            w.append("rail buttons of different sizes: the first one's size is used for all")
        if not (0.001 <= od <= 0.1 and 0.0 < idia <= od and 0.001 <= h <= 0.1):
            w.append(
                f"rail button size (flange {od:g} m, web {idia:g} m, height {h:g} m) outside "
                "0.001..0.1 m: their drag is not carried over"
            )
        else:
            drag = {
                "stations": [_r(x) for x in sorted(on_body)],
                "outer_diameter": _r(od),
                "inner_diameter": _r(idia),
                "height": _r(h),
                "inner_height": _r(min(ih, h)),
            }
    if len(stations) < 2:
        w.append("a single rail button: not carried over (our rail takes a fore and an aft one)")
        return None, drag
    stations.sort()
    if len(stations) > 2:
        w.append(f"{len(stations)} rail buttons: the foremost and aftmost set the rail exit")
    fore, aft = stations[0], stations[-1]
    if not 0.0 <= fore < aft <= tree.length:
        w.append("rail buttons off the body: not carried over")
        return None, drag
    return [_r(fore), _r(aft)], drag


def launch_lugs(tree: Tree, d_max: float, w: list[str]) -> list[dict]:
    """Launch lugs to ``[[launch_lug]]`` (their drag; their mass is in [mass])."""
    out = []
    for c in tree.all:
        if c.kind != "launchlug" or no_drag(c):
            continue
        el = c.el
        r = v.number(el, "radius", 0.005)
        t = v.thickness(el, 0.001)
        inner = 0.0 if t == v.FILLED else max(2.0 * (r - float(t)), 0.0)
        xs = _instances(c)
        if len(xs) > 12:
            w.append(f"launch lug {c.name!r}: {len(xs)} instances, the first 12 carried over")
            xs = xs[:12]
        fore, aft = xs[0], xs[-1] + c.length
        if c.length <= 0.0:
            w.append(f"launch lug {c.name!r}: no length, its drag is not carried over")
            continue
        if not (0.0 <= fore and aft <= tree.length + 1e-9):
            w.append(f"launch lug {c.name!r}: off the body, its drag is not carried over")
            continue
        if not 0.0005 <= 2.0 * r <= d_max:
            w.append(
                f"launch lug {c.name!r}: outer diameter {2 * r:g} m outside 0.0005 m..the "
                "body diameter, its drag is not carried over"
            )
            continue
        out.append(
            {
                "name": c.name,
                "length": _r(c.length),
                "outer_diameter": _r(2.0 * r),
                "inner_diameter": _r(min(inner, 2.0 * r * (1 - 1e-9))),
                "position": _r(fore),
                "count": len(xs),
            }
        )
    return out

"""The radial layout of a motor mount's ``clusterconfiguration``: OpenRocket's ring
patterns as our cluster's count and radial position.

OpenRocket spaces a cluster's tubes in units of the tube's outer diameter times
``clusterscale`` (1 = neighbours touching), so an n-tube ring has its centres at
``scale * d / (2 sin(pi / n))`` from the axis. Patterns that are not one ring (rows,
lines, a centre tube with a ring around it) have no counterpart in our cluster model.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from hil.errors import UserError
from hil.openrocket import values as v

MAX_CLUSTER = 8  # as the rocket file's [[stages.motors]] count


@dataclass(frozen=True)
class Layout:
    """A cluster's motor count, the centres' distance from the axis (m) and its roll (deg)."""

    count: int
    radial_position: float
    roll_deg: float


def ring_count(pattern: str) -> int | None:
    """The tube count of a pattern that is one ring about the axis (``single`` 1,
    ``double`` 2, ``N-ring`` N), else None."""
    p = pattern.strip().lower()
    if p in ("", "single"):
        return 1
    if p == "double":
        return 2
    m = re.fullmatch(r"(\d+)-ring", p)
    return int(m.group(1)) if m else None


def layout(el: ET.Element, name: str) -> Layout:
    """The layout of motor-mount tube ``el`` (``name`` for the error line)."""
    pattern = v.text(el, "clusterconfiguration", "single") or "single"
    n = ring_count(pattern)
    if n is None:
        raise UserError(
            f"<innertube> {name!r}: cluster pattern {pattern!r} is not supported (expected "
            "single, double or an N-ring: our clusters are one ring about the axis)"
        )
    if not 1 <= n <= MAX_CLUSTER:
        raise UserError(
            f"<innertube> {name!r}: cluster pattern {pattern!r}: at most {MAX_CLUSTER} motors "
            "in one cluster"
        )
    if n == 1:
        return Layout(1, 0.0, 0.0)
    scale = v.number(el, "clusterscale", 1.0, positive=True)
    d = 2.0 * v.number(el, "outerradius", 0.0, positive=True)
    radius = scale * d / (2.0 * math.sin(math.pi / n))
    return Layout(n, radius, v.number(el, "clusterrotation", 0.0))

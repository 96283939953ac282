"""A flight-computer campaign's expectations over the distribution of its outcomes, the
flights that break them, and the outcome statistics.

Every flight counts, the failed ones too (a flight computer that crashed did not see
apogee): a flight without a value for the key breaks a bound and counts as the worst
value (+inf against a ``_max``, -inf against a ``_min``). A quantile's figure is the
order statistic at or beyond it (``numpy.percentile`` ``higher`` for a ``_max``,
``lower`` for a ``_min``): with 100 flights, p99 is the second worst, never an
interpolation that a single bad flight could hide behind.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hil.campaign.fc_spec import QUANTILES, DistExpect

WORST_LISTED = 10  # flights listed per failed expectation


def _number(v: object) -> float | None:
    ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
    return float(v) if ok else None


def figure(e: DistExpect, values: list[object]) -> float | None:
    """The expectation's figure over the flights' values (None: no figure to give, a
    missing value on the side that decides it)."""
    if not values:
        return None
    if e.rule == "share":
        return sum(1 for v in values if v == e.equals) / len(values)
    high = e.rule.endswith("max")
    nums = [_number(v) for v in values]
    worst = math.inf if high else -math.inf
    a = np.array([worst if x is None else x for x in nums])
    stat = e.rule.rsplit("_", 1)[0] if "_" in e.rule else e.rule
    if stat in QUANTILES:
        f = float(np.percentile(a, QUANTILES[stat], method="higher" if high else "lower"))
    elif stat == "mean":
        f = float(a.mean())
    else:  # every flight: the worst one
        f = float(a.max() if high else a.min())
    return f if math.isfinite(f) else None


def passes(e: DistExpect, f: float | None) -> bool:
    """Whether the figure keeps the bound."""
    if f is None:
        return False
    if e.rule == "share":
        return f >= e.bound
    return f <= e.bound if e.rule.endswith("max") else f >= e.bound


def judge(expect: tuple[DistExpect, ...], rows: list[dict], runs_dir: str | None) -> tuple:
    """(expectations, worst_flights): each expectation with its figure and verdict, and
    for each failed one the flights that break it, worst first, each with its repro."""
    out: dict[str, dict] = {}
    worst: list[dict] = []
    for e in expect:
        values = [(r["flight"], (r.get("outcomes") or {}).get(e.key)) for r in rows]
        f = figure(e, [v for _, v in values])
        ok = passes(e, f)
        breaking = [(i, v) for i, v in values if e.breaks(v)]
        entry = {
            "key": e.key,
            "rule": "equals" if e.rule == "share" else e.rule,
            "bound": e.bound,
            "figure": f,
            "flights": len(values),
            "breaking": len(breaking),
            "verdict": "PASS" if ok else "FAIL",
        }
        if e.rule == "share":
            entry.update(rule="share_min", equals=e.equals)
        out[e.name] = entry
        if ok:
            continue
        high = not e.rule.endswith("min")

        def badness(item, high=high):
            x = _number(item[1])
            return (0, 0.0) if x is None else (1, -x if high else x)

        for i, v in sorted(breaking, key=badness)[:WORST_LISTED]:
            worst.append({"expectation": e.name, "flight": i, "value": v, **repro(runs_dir, i)})
    return out, worst


def repro(runs_dir: str | None, i: int) -> dict:
    """Flight ``i``'s mission file and the command that re-flies it alone."""
    if runs_dir is None:
        return {"mission_file": None, "repro": None}
    path = Path(runs_dir) / f"flight-{i:05d}" / "mission.toml"
    return {"mission_file": str(path), "repro": f"rocket-hil mission {path}"}


def failing_flights(expect: tuple[DistExpect, ...], rows: list[dict]) -> set[int]:
    """The flights that failed or break any expectation (their run folders are kept)."""
    bad = set()
    for r in rows:
        o = r.get("outcomes") or {}
        if r["status"] != "ok" or any(e.breaks(o.get(e.key)) for e in expect):
            bad.add(r["flight"])
    return bad


def outcome_stats(rows: list[dict]) -> dict[str, dict]:
    """``describe`` of every numeric outcome (booleans as 0/1 shares) over the flights."""
    from hil.campaign.stats import describe

    keys: dict[str, None] = {}
    for r in rows:
        for k in r.get("outcomes") or {}:
            keys.setdefault(k)
    out: dict[str, dict] = {}
    for k in keys:
        vals = [(r.get("outcomes") or {}).get(k) for r in rows]
        nums = [float(v) for v in vals if _number(v) is not None or isinstance(v, bool)]
        if nums:
            out[k] = describe(nums)
    return out

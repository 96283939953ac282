"""Fill a frozen config dataclass from a TOML table, checking each key against its default."""

from __future__ import annotations

import dataclasses
from typing import Any

from hil.config.reader import Table

Range = tuple[float, float]  # inclusive (lo, hi)
DEFAULT_RANGE: Range = (-1e6, 1e6)  # any number a table gives without its own range


def from_table(
    cls: type, t: Table, ranges: dict[str, Range] | None = None, **overrides: Any
) -> Any:
    """``cls`` with every field the table gives, typed like the field's default.

    Floats take numbers, ints integers, bools booleans, 3-tuples a list of 3 numbers, 3x3
    tuples a 3x3 list, ``None`` defaults a number or a 3-list. Every number is finite and
    inside ``ranges[name]`` (each element, for lists), or ``DEFAULT_RANGE``. Unknown keys
    are refused; the dataclass's own checks (``ValueError``) become ConfigErrors.
    """
    values: dict[str, Any] = dict(overrides)
    for f in dataclasses.fields(cls):
        if f.name in overrides or not t.has(f.name):
            continue
        default = f.default if f.default is not dataclasses.MISSING else None
        lo, hi = (ranges or {}).get(f.name, DEFAULT_RANGE)
        values[f.name] = _read(t, f.name, default, lo, hi)
    t.finish()
    try:
        return cls(**values)
    except (ValueError, TypeError) as exc:
        raise t.error("(table)", str(exc)) from None


def _read(t: Table, name: str, default: Any, lo: float, hi: float) -> Any:
    if isinstance(default, bool):
        return t.get(name, bool)
    if isinstance(default, int):
        return t.get(name, int, lo=int(lo), hi=int(hi))
    if isinstance(default, float):
        return t.get(name, float, lo=lo, hi=hi)
    if isinstance(default, str):
        return t.get(name, str)
    if isinstance(default, tuple) and default and isinstance(default[0], tuple):
        col = ("number", lo, hi)
        return t.rows(name, len(default[0]), columns=(col,) * len(default[0]))
    if isinstance(default, tuple):
        return t.numbers(name, length=len(default) or None, lo=lo, hi=hi)
    raw = t.raw(name)
    if isinstance(raw, list):
        return t.numbers(name, length=3, lo=lo, hi=hi)
    return t.get(name, float, lo=lo, hi=hi)

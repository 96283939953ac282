"""The unit of a summary key, read from its name's suffix (docs/vocabulary.md, Units)."""

from __future__ import annotations

# longest suffix first: "_mps2" before "_mps", "_j_per_kg" before "_kg"
_SUFFIXES = (
    ("_j_per_kg", "J/kg"),
    ("_mps2", "m/s^2"),
    ("_mps", "m/s"),
    ("_dps", "deg/s"),
    ("_deg", "deg"),
    ("_cal", "cal"),
    ("_pct", "%"),
    ("_ms", "ms"),
    ("_hz", "Hz"),
    ("_kg", "kg"),
    ("_pa", "Pa"),
    ("_m", "m"),
    ("_s", "s"),
)
_WHOLE = {"max_mach": "Mach"}


def unit_of(key: str) -> str:
    """The unit of a (dotted) summary key: its last part with a known unit suffix names it
    ("deployment_altitude_m.drogue" is in m); "" for counts, flags and names."""
    for part in reversed(key.split(".")):
        if part in _WHOLE:
            return _WHOLE[part]
        for suffix, unit in _SUFFIXES:
            if part.endswith(suffix):
                return unit
    return ""


def with_unit(text: str, unit: str) -> str:
    """``text`` (a number) followed by its unit, if it has one."""
    if not unit:
        return text
    return f"{unit} {text}" if unit == "Mach" else f"{text} {unit}"

"""Thrust curves from RASP ``.eng`` files and from TOML tables, validated.

A RASP file holds one or more motors. Each is a header line of seven fields
(name, diameter mm, length mm, delays, propellant kg, total kg, manufacturer; a
manufacturer with spaces takes the rest of the line) followed by "time thrust" lines in
s and N, times increasing, the last thrust 0. ``;`` starts a comment, to the end of the
line. Every problem raises ``ConfigError`` naming the file, the line, the bad text and
what was expected.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

from hil.errors import ConfigError


@dataclass(frozen=True)
class EngMotor:
    """One motor of a thrust-curve file, in SI units."""

    name: str
    diameter_m: float
    length_m: float
    propellant_kg: float
    total_kg: float
    points: tuple[tuple[float, float], ...]
    delays: str = ""
    manufacturer: str = ""

    @property
    def dry_kg(self) -> float:
        """Dry mass, kg (total minus propellant)."""
        return self.total_kg - self.propellant_kg


def _number(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if value == value and abs(value) != float("inf") else None


MAX_TIME_S = 300.0  # s: the longest burn of a solid or hybrid motor we fly is ~100 s
MAX_THRUST_N = 2e6  # N: above the largest sounding-rocket boosters
MAX_POINTS = 10_000


def _check_point(file: str, key: str, t: float, f: float, prev_t: float | None, text: str) -> None:
    if t < 0.0:
        raise ConfigError(file, key, "negative time", text, "a time >= 0 s")
    if t > MAX_TIME_S:
        raise ConfigError(file, key, "time out of range", text, f"0 <= time <= {MAX_TIME_S:g} s")
    if f > MAX_THRUST_N:
        raise ConfigError(
            file, key, "thrust out of range", text, f"0 <= thrust <= {MAX_THRUST_N:g} N"
        )
    if prev_t is not None and t <= prev_t:
        raise ConfigError(
            file, key, "time not increasing", text, f"a time greater than {prev_t:g} s"
        )
    if f < 0.0:
        raise ConfigError(file, key, "negative thrust", text, "a thrust >= 0 N")


def thrust_table(points: object, file: str, key: str) -> tuple[tuple[float, float], ...]:
    """Validate a TOML ``thrust = [[t, N], ...]`` table into a tuple of (t, F) pairs."""
    if not isinstance(points, list | tuple) or not points:
        raise ConfigError(file, key, "empty or missing thrust curve", points, "[[t, N], ...]")
    if len(points) > MAX_POINTS:
        raise ConfigError(file, key, f"too many points ({len(points)})", None, f"<= {MAX_POINTS}")
    out: list[tuple[float, float]] = []
    prev: float | None = None
    for i, row in enumerate(points):
        k = f"{key}[{i}]"
        if not isinstance(row, list | tuple) or len(row) != 2:
            raise ConfigError(file, k, "wrong field count", row, "a pair [time s, thrust N]")
        t, f = row
        if (
            isinstance(t, bool)
            or isinstance(f, bool)
            or not all(isinstance(v, int | float) for v in (t, f))
        ):
            raise ConfigError(file, k, "non-numeric value", row, "numbers [time s, thrust N]")
        try:
            t, f = float(t), float(f)
        except OverflowError:
            t, f = math.inf, math.inf
        if not (math.isfinite(t) and math.isfinite(f)):
            raise ConfigError(file, k, "must be finite", row, "numbers [time s, thrust N]")
        _check_point(file, k, t, f, prev, repr(list(row)))
        out.append((t, f))
        prev = t
    if out[-1][1] != 0.0:
        raise ConfigError(
            file, f"{key}[{len(out) - 1}]", "missing final zero", out[-1], "last thrust 0"
        )
    if len(out) < 2:
        raise ConfigError(file, key, "empty thrust curve", points, "at least two points")
    return tuple(out)


_HEADER_FIELDS = (
    "a motor header of 7 fields: name diameter_mm length_mm delays propellant_kg total_kg "
    "manufacturer, then 'time thrust' lines"
)


def _first_header(file: str, lineno: int, fields: list[str], line: str) -> dict:
    """The first header, whose text is not echoed: until it parses, the file may be
    anything the user pointed at by mistake (and its contents are none of our business)."""
    try:
        return _header(file, lineno, fields, line)
    except ConfigError as exc:
        raise ConfigError(
            file,
            f"line {lineno}",
            f"not a RASP .eng motor file: {exc.problem}",
            None,
            _HEADER_FIELDS,
        ) from None


def _header(file: str, lineno: int, fields: list[str], line: str) -> dict:
    key = f"line {lineno}"
    if len(fields) < 7:
        raise ConfigError(
            file,
            key,
            f"wrong field count in motor header ({len(fields)} fields)",
            line,
            "7 fields: name diameter_mm length_mm delays propellant_kg total_kg manufacturer",
        )
    names = ("diameter mm", "length mm", None, "propellant kg", "total kg")
    values = []
    for text, what in zip(fields[1:6], names, strict=True):
        if what is None:
            continue
        v = _number(text)
        if v is None:
            raise ConfigError(file, key, f"non-numeric {what}", text, "a number")
        if v < 0.0 or (v == 0.0 and what != "propellant kg"):
            raise ConfigError(file, key, f"{what} out of range", text, "a positive number")
        values.append(v)
    diameter, length, prop, total = values
    if total < prop:
        raise ConfigError(
            file, key, "total mass below propellant mass", line, "total kg >= propellant kg"
        )
    return dict(
        name=fields[0],
        diameter_m=diameter / 1000.0,
        length_m=length / 1000.0,
        delays=fields[3],
        propellant_kg=prop,
        total_kg=total,
        manufacturer=" ".join(fields[6:]),
        _line=lineno,
    )


def parse_eng(text: str, file: str = "<eng>") -> list[EngMotor]:
    """Every motor in the text of a RASP ``.eng`` file, in file order."""
    motors: list[EngMotor] = []
    head: dict | None = None
    points: list[tuple[float, float]] = []
    last_line = 0

    def finish() -> None:
        if head is None:
            return
        if not points:
            raise ConfigError(
                file,
                f"line {head['_line']}",
                f"empty curve for motor {head['name']!r}",
                None,
                "'time thrust' lines after the header",
            )
        if points[-1][1] != 0.0:
            raise ConfigError(
                file,
                f"line {last_line}",
                f"missing final zero for motor {head['name']!r}",
                f"{points[-1][0]:g} {points[-1][1]:g}",
                "the last point's thrust to be 0",
            )
        fields = {k: v for k, v in head.items() if k != "_line"}
        motors.append(EngMotor(points=tuple(points), **fields))

    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split(";", 1)[0].strip()
        if not line:
            continue
        fields = line.split()
        first = _number(fields[0])
        if first is None:  # a header: the first field of a data line is a number
            finish()
            if head is None and not motors:
                head = _first_header(file, lineno, fields, line)
            else:
                head = _header(file, lineno, fields, line)
            points = []
            continue
        key = f"line {lineno}"
        if head is None:
            raise ConfigError(
                file,
                key,
                "not a RASP .eng motor file (data before any motor header)",
                None,
                _HEADER_FIELDS,
            )
        if len(points) >= MAX_POINTS:
            raise ConfigError(file, key, "too many points", None, f"<= {MAX_POINTS} per motor")
        if len(fields) != 2:
            raise ConfigError(
                file, key, f"wrong field count ({len(fields)} fields)", line, "'time thrust'"
            )
        f = _number(fields[1])
        if f is None:
            raise ConfigError(file, key, "non-numeric value", line, "'time thrust' in s and N")
        _check_point(file, key, first, f, points[-1][0] if points else None, line)
        points.append((first, f))
        last_line = lineno
    finish()
    if not motors:
        raise ConfigError(file, "motor", "no motor in the file", None, "a RASP .eng motor")
    return motors


@functools.lru_cache(maxsize=16)
def _parsed(text: str, file: str) -> tuple[EngMotor, ...]:
    # keyed by the file's text: a campaign builds its rocket for every flight
    return tuple(parse_eng(text, file))


def load_eng(path: str | Path, name: str | None = None) -> EngMotor:
    """The motor ``name`` (default: the first) from the ``.eng`` file at ``path``."""
    from hil.config.reader import read_text_file

    file = str(path)
    try:
        text = read_text_file(path, "a RASP .eng motor file")
    except ConfigError as exc:
        raise ConfigError(file, "motor", f"cannot read the file: {exc.problem}") from None
    motors = _parsed(text, file)
    if name is None:
        return motors[0]
    for m in motors:
        if m.name == name:
            return m
    raise ConfigError(
        file, "motor", f"no motor named {name!r}", name, ", ".join(m.name for m in motors)
    )

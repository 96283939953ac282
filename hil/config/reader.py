"""Typed, path-aware reading of TOML tables: every error names the file, key and value."""

from __future__ import annotations

import math
import stat
import tomllib
from pathlib import Path
from typing import Any

from hil.errors import ConfigError

_MISSING = object()

_TYPE_NAMES = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}


MAX_FILE_BYTES = 10_000_000  # a rocket, motor or table file is text of a few kB
MAX_ROWS = 10_000  # rows of any table (thrust curve, cd table, wind table, schedule)


def read_text_file(path: str | Path, what: str) -> str:
    """The UTF-8 text of a regular file under ``MAX_FILE_BYTES``, or a ConfigError naming it.

    ``what`` says what the file should have been ("a TOML config file", ...). The contents
    never appear in the error: the file may be anything the user pointed at by mistake.
    """
    p = Path(path)

    def refuse(problem: str) -> ConfigError:
        return ConfigError(str(p), "(file)", problem, None, what)

    try:
        st = p.stat()
    except OSError:
        raise refuse("no such file") from None
    if not stat.S_ISREG(st.st_mode):
        raise refuse("not a regular file")
    if st.st_size > MAX_FILE_BYTES:
        raise refuse(f"too large ({st.st_size} bytes, the limit is {MAX_FILE_BYTES} bytes)")
    try:
        with p.open("rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise refuse(f"cannot read ({exc.strerror})") from None
    if len(data) > MAX_FILE_BYTES:
        raise refuse(f"too large (over {MAX_FILE_BYTES} bytes)")
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise refuse("UTF-16 text, not UTF-8 (re-save the file as UTF-8)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise refuse(
            f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
        ) from None
    if "\x00" in text:
        raise refuse("binary data (NUL bytes), not text")
    return text.removeprefix("\ufeff")


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing, unreadable or non-UTF-8 file or a syntax error is a
    UserError naming the file."""
    p = Path(path)
    text = read_text_file(p, "a TOML config file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(p), "(file)", f"not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(
            str(p), "(file)", "not a usable TOML file: arrays or tables nested too deeply"
        ) from None


def range_text(name: str, lo=None, hi=None, positive=False, nonneg=False) -> str:
    """``0 < diameter <= 2``-style text of a key's accepted range ('' when unbounded)."""
    lo_part = ""
    if positive and (lo is None or lo <= 0):
        lo_part = "0 < "
    elif lo is not None:
        lo_part = f"{lo:g} <= "
    elif nonneg:
        lo_part = "0 <= "
    hi_part = f" <= {hi:g}" if hi is not None else ""
    if not lo_part and not hi_part:
        return ""
    return f"{lo_part}{name}{hi_part}"


def in_range(value: float, lo=None, hi=None, positive=False, nonneg=False) -> bool:
    """Whether ``value`` is within [lo, hi] (and > 0 or >= 0 when asked)."""
    if positive and not value > 0:
        return False
    if nonneg and not value >= 0:
        return False
    if lo is not None and not value >= lo:
        return False
    return hi is None or value <= hi


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


class Table:
    """A TOML table being validated. Keys read are remembered so leftovers can be refused."""

    def __init__(
        self,
        data: dict[str, Any],
        file: str | Path,
        path: str = "",
        defaults: dict[str, Any] | None = None,
    ):
        if not isinstance(data, dict):
            raise ConfigError(str(file), path or "(top)", "must be a table", data, "a TOML table")
        self.data = data
        self.file = str(file)
        self.path = path
        self._seen: set[str] = set()
        # when given: every scalar key read with its default, by full key (``launch.
        # azimuth_deg``: 0.0), shared with the sub-tables (what a campaign may vary)
        self.defaults = defaults

    def key(self, name: str) -> str:
        """The dotted key of ``name`` in this table."""
        return f"{self.path}.{name}" if self.path else name

    def error(
        self, name: str, problem: str, value: object = None, expected: str = ""
    ) -> ConfigError:
        """A UserError naming this table's key, what was wrong and what was expected."""
        return ConfigError(self.file, self.key(name), problem, value, expected)

    def has(self, name: str) -> bool:
        """Whether the table sets ``name``."""
        if name in self.data:
            return True
        if self.defaults is not None:
            # an optional key with no default value (what a campaign may still set)
            self.defaults.setdefault(self.key(name), None)
        return False

    def raw(self, name: str, default: Any = _MISSING) -> Any:
        """The value as written, or ``default``."""
        self._seen.add(name)
        if name not in self.data:
            if default is _MISSING:
                raise self.error(name, "missing required key" + self._typo_hint(name))
            return default
        return self.data[name]

    def _typo_hint(self, name: str) -> str:
        """', found unknown key 'diamter' (did you mean 'diameter'?)' for a missing key."""
        import difflib

        others = [k for k in self.data if k not in self._seen and isinstance(k, str)]
        close = difflib.get_close_matches(name, others, n=1, cutoff=0.6)
        if not close:
            return ""
        return f"; found unknown key {self.key(close[0])!r} (did you mean {name!r}?)"

    def get(
        self,
        name: str,
        kind: type,
        default: Any = _MISSING,
        *,
        choices: tuple[str, ...] | None = None,
        positive: bool = False,
        nonneg: bool = False,
        lo: float | None = None,
        hi: float | None = None,
        unit: str = "",
    ) -> Any:
        """Read a scalar of ``kind`` (float accepts integers), checking range or choices.

        A default is returned as is; a value given in the file is checked.
        """
        value = self.raw(name, default)
        if value is default and default is not _MISSING:
            if self.defaults is not None and name not in self.data:
                self.defaults[self.key(name)] = value
            return value
        expected = _TYPE_NAMES.get(kind, kind.__name__)
        if unit:
            expected = f"{expected} in {unit}"
        if kind is float:
            if not _is_number(value):
                raise self.error(name, "wrong type", value, expected)
            try:
                value = float(value)
            except OverflowError:  # an integer beyond the float range
                value = math.copysign(math.inf, value)
            if not math.isfinite(value):
                raise self.error(name, "must be finite", value, expected)
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.error(name, "wrong type", value, expected)
        elif not isinstance(value, kind):
            raise self.error(name, "wrong type", value, expected)
        if choices is not None and value not in choices:
            raise self.error(name, "unknown value", value, "one of " + ", ".join(choices))
        if kind in (float, int) and not in_range(value, lo, hi, positive, nonneg):
            rng = range_text(name, lo, hi, positive, nonneg)
            problem = "out of range"
            if positive and not value > 0:
                problem = "must be positive"
            elif nonneg and not value >= 0:
                problem = "must not be negative"
            raise self.error(name, problem, value, f"{expected}, {rng}")
        return value

    def numbers(
        self,
        name: str,
        default: Any = _MISSING,
        *,
        length: int | None = None,
        lo: float | None = None,
        hi: float | None = None,
        unit: str = "",
    ) -> Any:
        """A list of finite numbers (optionally of a fixed length and range), as floats."""
        value = self.raw(name, default)
        if value is default and default is not _MISSING:
            return value
        ok = isinstance(value, list) and all(_is_number(v) for v in value)
        want = f"a list of {length} numbers" if length else "a list of numbers"
        if unit:
            want += f" in {unit}"
        rng = range_text("each", lo, hi)
        if rng:
            want += f", {rng}"
        if not ok or (length is not None and len(value) != length):
            raise self.error(name, "wrong type", value, want)
        if len(value) > MAX_ROWS:
            raise self.error(name, f"too many values ({len(value)})", None, f"at most {MAX_ROWS}")
        out = tuple(_finite(v) for v in value)
        for i, v in enumerate(out):
            if not math.isfinite(v):
                raise self.error(f"{name}[{i}]", "must be finite", value[i], want)
            if not in_range(v, lo, hi):
                raise self.error(f"{name}[{i}]", "out of range", value[i], want)
        return out

    def rows(
        self,
        name: str,
        width: int,
        default: Any = _MISSING,
        *,
        columns: tuple[tuple[str, float | None, float | None], ...] = (),
    ) -> Any:
        """A list of equal-length rows of finite numbers, e.g. [[t, N], ...].

        ``columns`` gives each column's (name with unit, lo, hi) for the range check and
        the error text.
        """
        value = self.raw(name, default)
        if value is default and default is not _MISSING:
            return value
        names = [c[0] for c in columns] or ["number"] * width
        want = f"a list of [{', '.join(names)}] rows"
        if not isinstance(value, list) or not value:
            raise self.error(name, "wrong type", value, want)
        if len(value) > MAX_ROWS:
            raise self.error(name, f"too many rows ({len(value)})", None, f"at most {MAX_ROWS}")
        out = []
        for i, row in enumerate(value):
            ok = isinstance(row, list) and len(row) == width
            ok = ok and all(_is_number(v) for v in row)
            if not ok:
                raise self.error(f"{name}[{i}]", "wrong type", row, want)
            floats = tuple(_finite(v) for v in row)
            for j, v in enumerate(floats):
                col, lo, hi = columns[j] if columns else ("number", None, None)
                if not math.isfinite(v):
                    raise self.error(f"{name}[{i}]", f"{col}: must be finite", row, want)
                if not in_range(v, lo, hi):
                    label = col.split(" ")[0]
                    raise self.error(
                        f"{name}[{i}]", f"{col}: out of range", row, range_text(label, lo, hi)
                    )
            out.append(floats)
        return tuple(out)

    def table(self, name: str, required: bool = False) -> Table:
        """The sub-table ``name`` (empty if absent)."""
        value = self.raw(name, _MISSING if required else {})
        if not isinstance(value, dict):
            raise self.error(name, "must be a table", value, f"a [{self.key(name)}] table")
        return Table(value, self.file, self.key(name), self.defaults)

    def tables(self, name: str, required: bool = False) -> list[Table]:
        """The array of tables ``name``."""
        value = self.raw(name, _MISSING if required else [])
        if isinstance(value, dict):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(name, "must be an array of tables", value, f"[[{self.key(name)}]]")
        return [
            Table(v, self.file, f"{self.key(name)}[{i}]", self.defaults)
            for i, v in enumerate(value)
        ]

    def finish(self) -> None:
        """Refuse keys nobody read (typos are the commonest config error)."""
        import difflib

        for name in self.data:
            if name not in self._seen:
                known = sorted(self._seen)
                close = difflib.get_close_matches(str(name), known, n=1, cutoff=0.6)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise self.error(
                    name, f"unknown key{hint}", None, f"one of: {', '.join(known) or 'none'}"
                )


def _finite(v: int | float) -> float:
    """float(v), with an integer beyond the float range as inf (refused as not finite)."""
    try:
        return float(v)
    except OverflowError:
        return math.inf

"""A ULog opened with bounds on what its definitions may make pyulog build.

pyulog flattens each subscribed format (``A``) into one field per scalar, nested formats
and arrays expanded: a 611-byte file whose formats nest 29 levels, four copies each,
asks for 4^29 fields and never finishes. Here every subscription is measured first, from
the formats the file defined (memoised, so the bomb costs 29 steps), and the file is
refused in one line when a format nests deeper than ``MAX_NESTING``, expands to more than
``MAX_FIELDS`` fields (at most 8 bytes each: 32 KiB, inside the 64 KiB one ULog message
can hold), contains itself, or when the subscriptions together pass ``MAX_SUBSCRIPTIONS`` or
``MAX_TOTAL_FIELDS``. A file with more than ``MAX_CORRUPT_BYTES`` that are no message
(pyulog steps over them one byte at a time) or over ``MAX_ULOG_BYTES`` is refused too.

PX4's logs stay far inside: formats nest 3 levels at most, the widest flattens to a few
hundred fields, a log subscribes a few hundred topics.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hil.errors import UserError
from hil.runs.plain_file import regular_file

if TYPE_CHECKING:
    from pyulog import ULog

MAX_NESTING = 8  # levels of formats within formats
MAX_FIELDS = 4096  # scalar fields of one format, flattened (array elements counted)
MAX_SUBSCRIPTIONS = 4096
MAX_TOTAL_FIELDS = 200_000  # over all subscriptions (about 0.6 s of pyulog's work)
MAX_CORRUPT_BYTES = 256 << 10
MAX_ULOG_BYTES = 1 << 30  # pyulog holds the whole log in memory


class ULogRefused(Exception):
    """What the bounds refuse (not one of the errors pyulog takes for corruption)."""


@dataclass(frozen=True)
class _Size:
    fields: int
    depth: int  # levels of nested formats below this one


class _Budget:
    """The bounds of one read: the formats measured so far, the subscriptions counted."""

    def __init__(self, scalar_types: dict) -> None:
        self.scalar = set(scalar_types)
        self.sizes: dict[str, _Size | None] = {}
        self.subscriptions = 0
        self.total_fields = 0
        self.corrupt = 0

    def admit(self, name: str, formats: dict) -> None:
        """Count one subscription to format ``name``; ULogRefused past a bound."""
        self.subscriptions += 1
        if self.subscriptions > MAX_SUBSCRIPTIONS:
            raise ULogRefused(f"more than {MAX_SUBSCRIPTIONS} subscriptions")
        size = self.measure(name, formats, ())
        if size is not None:
            self.total_fields += size.fields
            if self.total_fields > MAX_TOTAL_FIELDS:
                raise ULogRefused(
                    f"its subscriptions expand to more than {MAX_TOTAL_FIELDS} fields in all"
                )

    def measure(self, name: str, formats: dict, path: tuple[str, ...]) -> _Size | None:
        """The flattened size of format ``name`` (None: undefined, which pyulog reports)."""
        if name in path:
            raise ULogRefused(f"format {name!r} contains itself")
        size = self.sizes[name] if name in self.sizes else self._measure(name, formats, path)
        if size is not None and len(path) + size.depth > MAX_NESTING:
            root = (*path, name)[0]
            raise ULogRefused(f"format {root!r} nests formats more than {MAX_NESTING} levels deep")
        return size

    def _measure(self, name: str, formats: dict, path: tuple[str, ...]) -> _Size | None:
        if len(path) > MAX_NESTING:  # (the recursion stops here, before any memo)
            raise ULogRefused(
                f"format {path[0]!r} nests formats more than {MAX_NESTING} levels deep"
            )
        fmt = formats.get(name)
        if fmt is None:
            return None
        fields = depth = 0
        for type_name, array_size, _field in fmt.fields:
            n = max(int(array_size), 1)
            if type_name in self.scalar:
                f, d = 1, 0
            else:
                inner = self.measure(type_name, formats, (*path, name))
                if inner is None:
                    self.sizes[name] = None
                    return None
                f, d = inner.fields, inner.depth + 1
            fields, depth = fields + n * f, max(depth, d)
            if fields > MAX_FIELDS:
                raise ULogRefused(f"format {name!r} expands to more than {MAX_FIELDS} fields")
        size = _Size(fields, depth)
        self.sizes[name] = size
        return size


def open_ulog(path: Path, topics: list[str]) -> ULog:
    """``pyulog.ULog(path, topics)`` read within the bounds; UserError (naming ``--ulog``
    and the file) when the file is refused or unreadable."""
    try:
        from pyulog import ULog
    except ImportError:
        raise UserError("--ulog needs pyulog: pip install 'rocket-hil[ulog]'") from None
    size = regular_file(path)
    if size is None:
        raise UserError(f"--ulog {path}: no such file")
    if size > MAX_ULOG_BYTES:
        raise UserError(
            f"--ulog {path}: {size} bytes, over the {MAX_ULOG_BYTES >> 20} MiB a ULog may have "
            "here (pyulog holds it in memory)"
        )
    if not hasattr(ULog, "_MessageAddLogged"):  # where the bounds hook in
        raise UserError(f"--ulog {path}: this pyulog version cannot be read within bounds")
    budget = _Budget(ULog._UNPACK_TYPES)

    class Subscription(ULog._MessageAddLogged):
        def __init__(self, data, header, message_formats):
            budget.admit(ULog.parse_string(data[3:]), message_formats)
            super().__init__(data, header, message_formats)

    class BoundedULog(ULog):
        _MessageAddLogged = Subscription

        def _check_packet_corruption(self, header):
            corrupt = super()._check_packet_corruption(header)
            if corrupt:  # pyulog steps one byte on
                budget.corrupt += 1
                if budget.corrupt > MAX_CORRUPT_BYTES:
                    raise ULogRefused(
                        f"more than {MAX_CORRUPT_BYTES >> 10} KiB of it is not ULog messages"
                    )
            return corrupt

    try:
        return BoundedULog(str(path), topics)
    except ULogRefused as exc:
        raise UserError(f"--ulog {path}: refused: {exc}") from None
    except Exception as exc:  # pyulog raises bare exceptions on corrupt files
        raise UserError(f"--ulog {path}: not a readable ULog ({exc})") from None

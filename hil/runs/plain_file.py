"""Opening files that may be hostile: plain files only, their size bounded before a byte is
read. A FIFO would block the reader and a device never end; a sparse file claims gigabytes
it never had written. Each refusal is one ``UserError`` line naming the file."""

from __future__ import annotations

import stat
from pathlib import Path

from hil.errors import UserError


def regular_file(path: Path) -> int | None:
    """The size of ``path`` if it exists, None if not; UserError if it is not a plain file."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise UserError(f"{path}: unreadable: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a folder, device or socket"
        raise UserError(f"{path}: {kind}, not a plain file")
    return st.st_size


def bounded_bytes(path: Path, limit: int, what: str) -> bytes:
    """The whole of a plain file of at most ``limit`` bytes (``what`` names the limit)."""
    size = regular_file(path)
    if size is None:
        raise UserError(f"{path}: missing")
    if size > limit:
        raise UserError(f"{path}: {size} bytes, over the {limit >> 20} MiB {what}; not reading it")
    try:
        with path.open("rb") as fh:
            return fh.read(limit + 1)[:limit]
    except OSError as exc:
        raise UserError(f"{path}: unreadable: {exc.strerror}") from None

"""Standard output that cannot be written: a full disk (``> /dev/full``), a closed
descriptor (``>&-``), a terminal that hung up (EIO).

While a command runs, ``sys.stdout`` and ``sys.stderr`` are ``GuardedStream``s: the
first write the system refuses is kept (``error``) and the rest of that stream's output
is dropped, so the command goes on to its end (a run still finishes its folder) and
``hil.cli.main`` reports it in one line on stderr, exit 74. stderr that fails is dropped
silently: there is nowhere to say so. A closed pipe on stdout (EPIPE, ``| head``) is not
kept: it ends the command at once, quietly, with 141, as a Unix tool killed by SIGPIPE.

A descriptor 0, 1 or 2 that is closed at the start is opened on /dev/null, so no file
the command opens takes its number (a log written where output would go).
"""

from __future__ import annotations

import errno
import os
import sys


class GuardedStream:
    """A text stream whose first failure is kept, not raised (``BrokenPipeError`` on
    stdout excepted); ``stream`` None: the descriptor was closed at the start."""

    def __init__(self, stream, name: str, raise_broken_pipe: bool) -> None:
        self._stream = stream
        self.name = name
        self._raise_broken_pipe = raise_broken_pipe
        self.error: OSError | None = None

    def write(self, text: str) -> int:
        """Write ``text``; nothing once a write has failed."""
        if self.error is None and text:
            if self._stream is None:
                self.error = OSError(errno.EBADF, f"{self.name} is closed")
            else:
                self._call(self._stream.write, text)
        return len(text)

    def writelines(self, lines) -> None:
        """Write each of ``lines``."""
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        """Flush; nothing once a write has failed."""
        if self.error is None and self._stream is not None:
            self._call(self._stream.flush)

    def isatty(self) -> bool:
        """Whether the stream is a terminal that still takes output."""
        if self.error is not None or self._stream is None:
            return False
        try:
            return bool(self._stream.isatty())
        except (OSError, ValueError):
            return False

    def fileno(self) -> int:
        """The descriptor (OSError when there is none)."""
        if self._stream is None:
            raise OSError(errno.EBADF, f"{self.name} is closed")
        return self._stream.fileno()

    def __getattr__(self, name: str):
        if self._stream is None:
            raise AttributeError(name)
        return getattr(self._stream, name)

    def _call(self, fn, *args) -> None:
        try:
            fn(*args)
        except BrokenPipeError:
            if self._raise_broken_pipe:
                raise
            self.error = OSError(errno.EPIPE, os.strerror(errno.EPIPE))
        except OSError as exc:
            self.error = exc
        except ValueError:
            if not getattr(self._stream, "closed", False):
                raise  # not the stream's failure (an encoding error is the text's)
            self.error = OSError(errno.EBADF, f"{self.name} is closed")


class Guarded:
    """``sys.stdout`` and ``sys.stderr`` guarded until ``restore``."""

    def __init__(self) -> None:
        _open_closed_descriptors()
        self._saved = (sys.stdout, sys.stderr)
        self.stdout = GuardedStream(sys.stdout, "stdout", raise_broken_pipe=True)
        self.stderr = GuardedStream(sys.stderr, "stderr", raise_broken_pipe=False)
        sys.stdout, sys.stderr = self.stdout, self.stderr

    def restore(self) -> None:
        """Put the streams back as they were."""
        if sys.stdout is self.stdout:
            sys.stdout = self._saved[0]
        if sys.stderr is self.stderr:
            sys.stderr = self._saved[1]


def _open_closed_descriptors() -> None:
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)


def describe(error: OSError) -> str:
    """``[Errno 28] No space left on device`` for an error."""
    return f"[Errno {error.errno}] {error.strerror or error}"

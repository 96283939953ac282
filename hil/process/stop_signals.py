"""The signals that end a run cleanly: SIGTERM, and SIGHUP (the terminal closed).

Inside ``stop_on_signals`` either raises ``Stop`` in the main thread, so a run, a mission,
a campaign or a mock peer closes what it writes and ends with its summary; the command
exits 143 (SIGTERM) or 129 (SIGHUP), 128 plus the signal, as a shell reports a process
the signal killed. A SIGHUP ignored when the command started (``nohup``) stays ignored.
"""

from __future__ import annotations

import signal

STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)
EXIT_CODES = {"SIGTERM": 143, "SIGHUP": 129}


class Stop(Exception):
    """SIGTERM, SIGHUP or a requested end: finish the run cleanly and write the summary.
    ``signal_name`` is the signal's name, None for an end that no signal asked for."""

    def __init__(self, why: str = "SIGTERM") -> None:
        super().__init__(why)
        self.signal_name = why if why in EXIT_CODES else None

    @property
    def exit_code(self) -> int:
        """128 plus the signal (143 for an end no signal asked for)."""
        return EXIT_CODES.get(self.signal_name or "SIGTERM", 143)


def raise_stop(signum: int, frame) -> None:
    """A signal handler: ``Stop`` named after the signal."""
    raise Stop(signal.Signals(signum).name)


def signal_exit_code(name: str | None) -> int:
    """The exit code of a run ended by signal ``name`` (143 when unknown)."""
    return EXIT_CODES.get(name or "SIGTERM", 143)


class stop_on_signals:  # noqa: N801 (used as a statement: with stop_on_signals())
    """SIGTERM and SIGHUP raise ``Stop`` inside the block (main thread only; elsewhere
    nothing is installed); the handlers before it are put back at its end."""

    def __init__(self, handler=raise_stop) -> None:
        self._handler = handler
        self._old: list[tuple[int, object]] = []

    def __enter__(self):
        for sig in STOP_SIGNALS:
            try:
                old = signal.getsignal(sig)
                if sig == signal.SIGHUP and old is signal.SIG_IGN:
                    continue  # nohup: the user asked to outlive the terminal
                signal.signal(sig, self._handler)
            except ValueError:
                break  # not the main thread
            self._old.append((sig, old))
        return self

    def __exit__(self, *exc) -> None:
        while self._old:
            sig, old = self._old.pop()
            signal.signal(sig, signal.SIG_DFL if old is None else old)

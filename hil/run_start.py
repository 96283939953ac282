"""Before a run flies: waiting for the peer, SIGTERM while waiting, and what an unflown
run folder says about why it never flew. Shared by ``rocket-hil run`` and missions."""

from __future__ import annotations

from hil.errors import UserError

FC_EXPOSES = "connect as the flight computer (send actuator commands, read the sensor stream)"


class NoPeer(UserError):
    """No flight computer answered within --wait-peer."""


def unflown_reason(exc: BaseException, stage: str) -> tuple[str, str]:
    """(``ended``, ``why``) for a run that ended before its session started."""
    from hil.session import Stop

    if isinstance(exc, KeyboardInterrupt):
        return "interrupted", f"Ctrl-C {stage}"
    if isinstance(exc, Stop):
        return "terminated", f"SIGTERM {stage}"
    if isinstance(exc, NoPeer):
        return "no peer", str(exc)
    if isinstance(exc, UserError):
        return "refused", str(exc)
    return f"error: {type(exc).__name__}: {exc}", f"{type(exc).__name__}: {exc}"


class sigterm_as_stop:  # noqa: N801 (used as a statement: with sigterm_as_stop())
    """SIGTERM raises ``hil.session.Stop`` inside the block (main thread only), so a
    run terminated while it waits still closes its folder with a summary."""

    def __enter__(self):
        import signal

        from hil.session import Stop

        def handler(signum, frame):
            raise Stop("SIGTERM")

        try:
            self._old = signal.signal(signal.SIGTERM, handler)
        except ValueError:
            self._old = None  # not the main thread
        return self

    def __exit__(self, *exc) -> None:
        import signal

        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)

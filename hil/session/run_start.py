"""Before a run flies: waiting for the peer, SIGTERM or SIGHUP while waiting, and what an
unflown run folder says about why it never flew. Shared by ``rocket-hil run`` and missions."""

from __future__ import annotations

from hil.errors import UserError, WriteFailed
from hil.process.stop_signals import Stop, stop_on_signals

FC_EXPOSES = "connect as the flight computer (send actuator commands, read the sensor stream)"


class NoPeer(UserError):
    """No flight computer answered within --wait-peer."""


def unflown_reason(exc: BaseException, stage: str) -> tuple[str, str]:
    """(``ended``, ``why``) for a run that ended before its session started."""
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted", f"Ctrl-C {stage}"
    if isinstance(exc, Stop):
        return "terminated", f"{exc.signal_name or 'SIGTERM'} {stage}"
    if isinstance(exc, NoPeer):
        return "no peer", str(exc)
    if isinstance(exc, WriteFailed):
        return "write failed", str(exc)
    if isinstance(exc, UserError):
        return "refused", str(exc)
    return f"error: {type(exc).__name__}: {exc}", f"{type(exc).__name__}: {exc}"


class sigterm_as_stop(stop_on_signals):  # noqa: N801 (used as a statement)
    """SIGTERM and SIGHUP raise ``hil.process.stop_signals.Stop`` inside the block (main thread
    only), so a run terminated while it waits still closes its folder with a summary."""

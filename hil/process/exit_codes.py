"""The exit codes of rocket-hil, in one place (the README's table lists them).

0 done; 1 a check that failed (a mission's expectation, a replay that differs) or a run
that ended otherwise (diverged); 2 a usage or input error, refused before anything ran;
74 a file that could not be written: a run folder's log mid-run (a full disk), or the
command's own output (stdout on a full disk, closed, or a terminal that hung up); 129 a
SIGHUP and 143 a SIGTERM that ended a run cleanly; 130 Ctrl-C; 141 a reader that closed
the pipe (``| head``).
"""

from __future__ import annotations

from hil.process.stop_signals import signal_exit_code
from links.errors import WRITE_FAILED_EXIT

OK = 0
FAILED = 1
USER_ERROR = 2
WRITE_FAILED = WRITE_FAILED_EXIT  # 74, EX_IOERR of sysexits.h
INTERRUPTED = 130  # 128 + SIGINT
SIGPIPE = 141  # 128 + SIGPIPE: what the shell reports for `yes | head -1`'s yes


def ended_exit_code(summary: dict) -> int:
    """A run's or mission's exit code from how its summary says it ended: Ctrl-C 130,
    a signal 143 or 129, a log or summary not written 74, completed 0, otherwise 1."""
    ended = summary.get("ended")
    if ended == "interrupted":
        return INTERRUPTED
    if ended == "terminated":
        return signal_exit_code(summary.get("signal"))
    if ended == "write failed" or "write_failed" in summary or "summary_error" in summary:
        return WRITE_FAILED
    return OK if ended == "completed" else FAILED

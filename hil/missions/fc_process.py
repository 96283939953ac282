"""A flight computer that is a program: started from a command template for one run,
watched while the run flies (did it exit, does it still answer), stopped at the end.

The template's ``{port}`` (where the run listens), ``{instance}``, ``{workdir}`` and
``{seed}`` are filled in; it runs through ``/bin/sh`` in ``workdir`` in a process group
of its own (so a wrapper script and what it starts stop together), its stdout and
stderr in ``fc.log`` beside the run's other files.

A fault of the flight computer is the run's outcome, not an error of the tool: the
watchdog ends the session (``FcLost``, a ``Stop`` with no signal) when the program exits
in flight (``crashed``) or sends no actuator controls for ``answer_timeout_s`` of wall
time (``hung``); one that never connects is ``refused``.
"""

from __future__ import annotations

import _thread
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

from hil.process.stop_signals import Stop

TAIL_CHARS = 2000  # of fc.log kept in the summary
STOP_GRACE_S = 2.0  # SIGTERM, then SIGKILL after this long
WATCH_PERIOD_S = 0.05
_WAKE = signal.SIGUSR1  # how the watchdog reaches the session's (main) thread


class FcLost(Stop):
    """The flight computer crashed or hung: the session ends with this as its fate."""

    def __init__(self, fate: str) -> None:
        super().__init__(f"flight computer {fate}")
        self.fate = fate


def fill(template: str, port: int, instance: int, workdir: str, seed: int) -> str:
    """The command line: the template with its four fields filled in."""
    return template.format(port=port, instance=instance, workdir=workdir, seed=seed)


class FcProcess:
    """One started flight-computer program."""

    def __init__(self, command: str, workdir: Path, log_path: Path) -> None:
        self.command = command
        self.log_path = log_path
        workdir.mkdir(parents=True, exist_ok=True)
        self._log = log_path.open("wb")
        self._stopped = False
        self.proc = subprocess.Popen(
            ["/bin/sh", "-c", command],
            cwd=workdir,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def exited(self) -> bool:
        """Whether the program has exited."""
        return self.proc.poll() is not None

    @property
    def exit_code(self) -> int | None:
        """Its exit status (negative: killed by that signal), None while it runs."""
        return self.proc.poll()

    def tail(self) -> str:
        """The last TAIL_CHARS of what it wrote."""
        try:
            data = self.log_path.read_bytes()[-TAIL_CHARS:]
        except OSError:
            return ""
        return data.decode("utf-8", "replace")

    def stop(self) -> None:
        """End it and its process group (SIGTERM, then SIGKILL); once."""
        if self._stopped:
            return
        self._stopped = True
        if self.proc.poll() is None:
            self._signal(signal.SIGTERM)
            self._signal(signal.SIGCONT)  # a stopped (hung) program takes its SIGTERM
            try:
                self.proc.wait(STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                self._signal(signal.SIGKILL)
                self.proc.wait()
        else:  # the shell is gone; what it started may not be
            self._signal(signal.SIGKILL)
        self._log.close()

    def _signal(self, sig: int) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass


class Watchdog:
    """Ends the session when the program exits or stops answering (``fate`` says which).

    ``answers()`` is the session's count of actuator controls received; it must grow at
    least every ``answer_timeout_s`` of wall time.
    """

    def __init__(self, fc: FcProcess, answers, answer_timeout_s: float) -> None:
        self.fc = fc
        self.answers = answers
        self.timeout = answer_timeout_s
        self.fate: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._old = None

    def __enter__(self) -> Watchdog:
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(_WAKE, self._raise)
            self._thread = threading.Thread(target=self._watch, daemon=True, name="fc-watchdog")
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            signal.signal(_WAKE, self._old)

    def _raise(self, signum, frame) -> None:
        if self.fate is not None and not self._stop.is_set():
            raise FcLost(self.fate)

    def _watch(self) -> None:
        seen, since = self.answers(), time.monotonic()
        while not self._stop.wait(WATCH_PERIOD_S):
            now = time.monotonic()
            n = self.answers()
            if n != seen:
                seen, since = n, now
            if self.fc.exited():
                self.fate = "crashed"
            elif now - since > self.timeout:
                self.fate = "hung"
            if self.fate is not None:
                _thread.interrupt_main(_WAKE)
                return

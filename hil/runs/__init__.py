"""The run folder as a format: its writer and reader side by side (``run_folder``), the
event log, the rocket a run flew (``run_rocket``), hostile-file checks for what is read
back (``plain_file``, ``tlog_check``) and the lockstep time base of its time stamps.
Below the session (which writes it); imports only ``hil.config``, ``dynamics``, ``links``.

For scripts: ``read_state(dir)`` gives ``(columns, array)`` of a run's state log,
``load_run(dir)`` the whole record."""

from hil.runs.run_folder import load_run, read_json, read_state

__all__ = ["load_run", "read_json", "read_state"]

"""Run folders: writing and reading a run's logs and summary (``run_folder``, the event
log, the state log's lockstep time), the rocket a run flew (``run_rocket``), the tlog's
check. ``read_state`` is re-exported: the state log of a run folder as (columns, rows)."""

from hil.runs.run_folder import read_state

__all__ = ["read_state"]

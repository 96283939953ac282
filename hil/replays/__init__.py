"""Replays of recorded runs: a run folder's logged inputs through the session's physics
(``replay``), and a flight computer's outputs from a .tlog flown open loop
(``tlog_replay``). Imports ``hil.session``, ``hil.runs``, ``hil.config``."""

"""The HIL session and its tick: the stages (``tick``), pacing and the clock's chores, the
start and end of a run, faults between the simulator and its peers, the actuator map, the
sensor suite, the CAN servos inside a session, the status line. Imports ``hil.config``,
``hil.runs`` (it writes the run folder), ``hil.process``, ``dynamics`` and ``links``."""

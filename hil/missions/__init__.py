"""Missions: the mission file (``mission_file``), its event queue, its runner (a session
with the mission's stages inserted), a flight computer that is a program started per
mission (``fc_process``) and JUnit output. Imports ``hil.session``, ``hil.runs``,
``hil.scorecard``, ``hil.config``, ``hil.openrocket``, ``hil.process``."""

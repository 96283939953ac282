"""What reads results and shows them: the text and JSON of ``analyze`` and the linear
models, the trajectory CSV, and every plot (run, replay, linear). Imports ``hil.config``,
``hil.runs``, ``hil.replays``; matplotlib only inside the plot modules."""

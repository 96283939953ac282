"""The run folder's writer and reader under their older name: see ``hil.run_folder``.

``hil.run_log.read_state(dir)`` is documented for users' scripts and keeps working.
"""

from hil.run_folder import (  # noqa: F401
    RunLog,
    column_units,
    read_state,
    write_json,
)

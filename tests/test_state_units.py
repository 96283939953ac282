"""state.json names the unit of every state-log column, beside its existing keys."""

import json

from hil.config import load_rocket
from hil.session.session import SessionOptions, open_run_log
from tests.hil_helpers import CONFIGS


def test_every_state_column_has_its_unit(tmp_path):
    rocket = load_rocket(CONFIGS / "canard-controlled.toml")
    log = open_run_log(rocket, SessionOptions(log_dir=str(tmp_path)))
    log.close({})
    meta = json.loads((log.dir / "state.json").read_text())
    assert meta["dtype"] == "<f8"
    assert set(meta["units"]) == set(meta["columns"])
    assert all(meta["units"][c] for c in meta["columns"]), meta["units"]
    assert meta["units"]["alpha"].startswith("rad") and meta["units"]["d"].startswith("m ")
    assert meta["units"]["cmd_7"].startswith("rad") and meta["units"]["mass"] == "kg"

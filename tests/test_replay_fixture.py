"""A run folder recorded before the house was rearranged (tests/fixtures/run-lockstep: 1.2 s
of the canard rocket at 500 Hz, lockstep against the loopback FC, seed 5) still replays bit
for bit, and the same run flown again today logs the same states tick for tick.
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from hil.cli import main
from hil.run_folder import load_run, read_state
from tests.test_replay import run_cli

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "run-lockstep"
ROCKET = FIXTURE / "config" / "canard-controlled.toml"


def test_recorded_run_replays_bit_identical(capsys):
    capsys.readouterr()
    rc = main(["replay", str(FIXTURE), "--json"])
    out = json.loads(capsys.readouterr().out)
    # 1.2 s at 500 Hz, launched at tick 0: 600 rows, all replayed and all equal
    assert rc == 0
    assert out["identical"] is True
    assert out["rows_replayed"] == out["rows_recorded"] == 600
    assert out["first_differing_tick"] is None
    assert out["max_position_error_m"] == 0.0


def _first_answer(run: Path) -> list[int]:
    return [e["tick"] for e in load_run(run).events if e["event"] == "peer_answering"]


def test_the_same_run_flown_again_logs_the_same_states(tmp_path, request):
    # until the loopback FC has answered once the session does not wait for it, so on a
    # loaded machine its first answer can land on a later tick: then the two runs start
    # from different commands and are not comparable (lockstep holds from that answer
    # on); such a run is flown again, up to six times
    want = _first_answer(FIXTURE)
    # the loopback FC is a thread of this process: given the interpreter only every 5 ms
    # (the default switch interval) it answers first some ticks later than a process of
    # its own would; every 0.1 ms, it mostly answers as early as the recorded one did
    old_interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    request.addfinalizer(lambda: sys.setswitchinterval(old_interval))
    for attempt in range(6):
        run = run_cli(
            tmp_path / str(attempt),
            ROCKET,
            "--clock",
            "lockstep",
            "--duration",
            "1.2",
            "--seed",
            "5",
            "--rate",
            "500",
        )
        got = _first_answer(run)
        if got == want:
            break
    else:
        pytest.skip(f"the loopback FC first answered at tick {got}, not {want}, six times")
    cols, old = read_state(FIXTURE)
    new_cols, new = read_state(run)
    assert new_cols == cols
    assert new.shape == old.shape == (600, len(cols))
    for i, c in enumerate(cols):
        if c == "mono_s":
            continue  # the machine's clock, different in every run
        # the first few answers of the loopback FC depend on when its estimator starts;
        # lockstep makes everything after them deterministic
        start = 20 if c.startswith("cmd_") else 0
        assert np.array_equal(old[start:, i], new[start:, i]), c

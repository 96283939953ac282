"""A run folder recorded before the house was rearranged (tests/fixtures/run-lockstep: 1.2 s
of the canard rocket at 500 Hz, lockstep against the loopback FC, seed 5) still replays bit
for bit, and the same run flown again today logs the same states tick for tick.

Should the run ever change on purpose, record it again as the second test flies it
(``run_cli(tmp, ROCKET, "--clock", "lockstep", "--duration", "1.2", "--seed", "5",
"--rate", "500", cfg=replace(CANARD, announce_lockstep=True))``), copy the run folder
over the fixture without its telemetry.tlog and with the machine paths taken out of
run.json and summary.json, and check that the first test still replays it bit for bit.
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from hil.cli import main
from hil.runs.run_folder import load_run, read_state
from tests.test_replay import CANARD, run_cli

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


def _events(run: Path) -> list[dict]:
    """The run's events without the machine's clocks (wall time, the time_usec base)."""
    return [
        {k: v for k, v in e.items() if k not in ("wall", "time_base_us")}
        for e in load_run(run).events
    ]


def test_the_same_run_flown_again_logs_the_same_states(tmp_path):
    # the simulator free-wheels until the flight computer has answered once, so where
    # its first answer lands would depend on when the loopback FC's thread first runs;
    # announce_lockstep has it answer before the first HIL_SENSOR goes out (links.mocks.
    # mock_fc), so lockstep holds from that HIL_SENSOR on and the run is the recorded one,
    # every column from tick 0, whatever the machine's load
    run = run_cli(
        tmp_path,
        ROCKET,
        "--clock",
        "lockstep",
        "--duration",
        "1.2",
        "--seed",
        "5",
        "--rate",
        "500",
        cfg=replace(CANARD, announce_lockstep=True),
    )
    cols, old = read_state(FIXTURE)
    new_cols, new = read_state(run)
    assert new_cols == cols
    assert new.shape == old.shape == (600, len(cols))
    for i, c in enumerate(cols):
        if c != "mono_s":  # the machine's clock, different in every run
            assert np.array_equal(old[:, i], new[:, i]), c
    # the same events on the same ticks: the first answer taken with the first
    # HIL_SENSOR (tick 2, the first IMU sample at 250 Hz), armed on the next tick
    assert _events(run) == _events(FIXTURE)
    first = [e["tick"] for e in load_run(run).events if e["event"] == "peer_answering"]
    assert first == [2]


def test_replay_reports_its_progress_and_stays_bit_identical():
    from hil.replays.replay import replay

    calls: list[tuple[int, int]] = []
    res = replay(load_run(FIXTURE), progress=lambda done, total: calls.append((done, total)))
    # every 1000 rows from the first: 600 rows give one call, at row 0
    assert calls == [(0, 600)]
    assert res.identical and res.rows_replayed == 600

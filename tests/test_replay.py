"""Exact replays: runs made here with `rocket-hil run` against the loopback FC (lockstep,
fast, CAN loopback servos, and a run killed with SIGKILL) replay bit for bit.
"""

import json
import os
import signal
import struct
import threading
import time
from itertools import count
from pathlib import Path

import pytest

from hil.cli import main
from hil.replays.replay import load_run
from links.mocks.fc_mixer import cruciform
from links.mocks.mock_fc import MockFcConfig, MockFlightController
from tests.hil_helpers import cli, free_port, rocket_copy

CANARD = MockFcConfig(
    fins=cruciform((0, 1, 2, 3)), placement="canard", arm_after_s=0.0, drogue_channel=8
)
_bus = count()


class FcThread:
    """The loopback FC as PX4 SITL would run: a TCP client retrying until we listen."""

    def __init__(self, port: int, cfg: MockFcConfig = CANARD) -> None:
        self.stop = threading.Event()
        self.port, self.cfg = port, cfg
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        fc = MockFlightController(f"tcp:127.0.0.1:{self.port}", self.cfg, connect_timeout_s=10)
        try:
            fc.run(self.stop, 60.0)
        finally:
            fc.close()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)


def run_cli(tmp: Path, config: Path, *extra: str, cfg: MockFcConfig = CANARD) -> Path:
    """`rocket-hil run` in this process against a loopback FC thread; the run folder."""
    port = free_port()
    fc = FcThread(port, cfg)
    log = tmp / f"runs-{next(_bus)}"
    try:
        rc = main(
            ["run", str(config), "--fc", f"tcpin:127.0.0.1:{port}", "--log", str(log)]
            + ["--quiet", "--wait-peer", "10", *extra]
        )
    finally:
        fc.close()
    assert rc == 0
    (run,) = [d for d in log.iterdir() if d.is_dir()]
    return run


@pytest.fixture(scope="module")
def canard(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("canard")
    return tmp, rocket_copy(tmp, "canard-controlled.toml")


def replay_json(run: Path, capsys, *extra: str) -> tuple[int, dict]:
    capsys.readouterr()
    rc = main(["replay", str(run), "--json", *extra])
    return rc, json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("clock", ["lockstep", "fast"])
def test_loopback_run_replays_bit_identical(canard, capsys, clock):
    tmp, path = canard
    run = run_cli(tmp, path, "--clock", clock, "--duration", "3", "--seed", "5")
    rc, out = replay_json(run, capsys)
    # 3 s at the default 1 kHz, launched at tick 0: 3000 rows, all flown and all equal
    assert rc == 0
    assert out["identical"] is True
    assert out["rows_replayed"] == out["rows_recorded"] == 3000
    assert out["max_position_error_m"] == 0.0
    assert out["first_differing_tick"] is None
    assert out["inputs"] == "commands"
    # the run was really steered: the recorded canard commands are not all zero
    rec = load_run(run)
    i = rec.col("cmd_0")
    assert any(r[i] != 0.0 for r in rec.rows)


def test_can_servo_run_replays_on_measured_positions(canard, capsys):
    tmp, path = canard
    bus = f"replay_test_{os.getpid()}_{next(_bus)}"
    run = run_cli(
        tmp,
        path,
        *("--clock", "fast", "--duration", "2", "--seed", "2"),
        *("--can", f"virtual:{bus}", "--can-mode", "sim-drives", "--mock-servos"),
    )
    rec = load_run(run)
    assert all(r[rec.col("measured")] == 1.0 for r in rec.rows if r[rec.col("launched")])
    rc, out = replay_json(run, capsys)
    assert rc == 0 and out["identical"] is True
    assert out["inputs"] == "measured servo positions"
    assert out["rows_replayed"] == 2000


def test_a_changed_record_is_reported_with_its_first_tick(canard, capsys, tmp_path):
    tmp, path = canard
    run = run_cli(tmp, path, "--clock", "fast", "--duration", "1", "--seed", "4")
    rec = load_run(run)
    # nudge the recorded north position of tick 600 by 0.25 m: the replay must find
    # exactly that row, and that size of position error (the physics is untouched)
    raw = bytearray((run / "state.f64").read_bytes())
    width = 8 * len(rec.columns)
    off = 600 * width + 8 * rec.col("n")
    val = rec.rows[600][rec.col("n")] + 0.25
    raw[off : off + 8] = struct.pack("<d", val)
    (run / "state.f64").write_bytes(bytes(raw))
    rc, out = replay_json(run, capsys)
    assert rc == 1
    assert out["identical"] is False
    assert out["first_differing_tick"] == 600
    assert out["differing_rows"] == 1
    assert out["max_position_error_m"] == pytest.approx(0.25, abs=1e-9)


def test_run_killed_with_sigkill_replays_up_to_the_cut(canard, capsys, tmp_path):
    _, path = canard
    port = free_port()
    log = tmp_path / "runs"
    sim = cli(
        "run", str(path), "--fc", f"tcpin:127.0.0.1:{port}", "--clock", "fast",
        "--duration", "30", "--log", str(log), "--quiet", "--seed", "9",
    )  # fmt: skip
    fc = cli("mock-fc", f"tcp:127.0.0.1:{port}", "--arm-after", "0", "--canard", "--duration", "60")
    try:
        deadline = time.monotonic() + 30
        state = None
        while time.monotonic() < deadline:
            found = list(log.glob("*/state.f64"))
            if found and found[0].stat().st_size > 1500 * 8 * 50:
                state = found[0]
                break
            time.sleep(0.05)
        assert state is not None, "the run did not start logging"
        sim.send_signal(signal.SIGKILL)
        sim.wait(10)
    finally:
        for p in (sim, fc):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                p.wait(10)
            p.stdout.close()
            p.stderr.close()
    run = state.parent
    assert not (run / "summary.json").exists()
    size = state.stat().st_size
    rc, out = replay_json(run, capsys)
    n_cols = len(json.loads((run / "state.json").read_text())["columns"])
    assert rc == 0 and out["identical"] is True
    assert out["complete"] is False
    assert out["rows_replayed"] == size // (8 * n_cols) >= 1500
    assert out["torn_row_dropped"] == (size % (8 * n_cols) != 0)


def test_errors_are_clear_user_errors(canard, capsys, tmp_path):
    tmp, path = canard
    assert main(["replay", str(tmp_path / "nowhere")]) == 2
    assert "no such run folder" in capsys.readouterr().err
    assert main(["replay", str(tmp_path)]) == 2
    assert "not a run folder" in capsys.readouterr().err
    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "run.json").write_text("{}")
    assert main(["replay", str(fake)]) == 2
    assert "state log" in capsys.readouterr().err
    run = run_cli(tmp, path, "--clock", "fast", "--duration", "0.2")
    model = rocket_copy(tmp_path, "model-subsonic.toml")
    assert main(["replay", str(run), "--against", str(model)]) == 2
    assert "config mismatch" in capsys.readouterr().err
    assert main(["replay", str(run), "--with-mock-fc"]) == 2
    assert "--against" in capsys.readouterr().err
    assert main(["replay", str(tmp / "x.tlog")]) == 2
    assert "--config" in capsys.readouterr().err

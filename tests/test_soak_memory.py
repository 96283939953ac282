"""Soak: a long lockstep run holds its memory flat (outside the default suite: -m soak).

``rocket-hil run`` in lockstep against ``rocket-hil mock-fc`` (two processes over 127.0.0.1
TCP) with the rocket on the pad (the flight computer never arms), so every exchange of a
bench session goes on for as long as the soak lasts: 250 Hz physics and HIL_SENSOR, about
2,000 exchanges a second on this machine. The run's resident memory (VmRSS) is sampled
every few seconds; after a warm-up it may not grow by more than ``RSS_BOUND_KB``.
Before the round trips became a bounded summary it grew about 66 kB a second (one float
of 32 bytes an exchange): 20 MB in 5 minutes, 120 MB in 30.

``ROCKET_HIL_SOAK_S`` sets the length (default 1800 s, 30 minutes); the run folder (state
log and tlog, about 1 MB a second) goes to the test's temporary folder.
"""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from tests.hil_helpers import CONFIGS, cli, free_port

SOAK_S = float(os.environ.get("ROCKET_HIL_SOAK_S", "1800"))
WARMUP_S = min(60.0, SOAK_S / 5)
SAMPLE_S = 5.0
RSS_BOUND_KB = 4096  # growth after the warm-up, whatever the length


def _rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise AssertionError("no VmRSS")


@pytest.mark.soak
def test_a_long_lockstep_run_holds_its_memory_flat(tmp_path):
    port = free_port()
    run = cli(
        "run", str(CONFIGS / "canard-controlled.toml"), "--fc", f"tcpin:127.0.0.1:{port}",
        "--clock", "lockstep", "--launch-on", "arm", "--duration", "1e9", "--rate", "250",
        "--sensor-rate", "250", "--quiet", "--json", "--log", str(tmp_path), "--wait-peer", "20",
    )  # fmt: skip
    # never arms: the pad, every exchange (and no telemetry, as the soak has always run)
    mock = cli("mock-fc", f"tcp:127.0.0.1:{port}", "--no-arm", "--telemetry-hz", "0")
    samples: list[tuple[float, int]] = []
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < SOAK_S:
            time.sleep(SAMPLE_S)
            assert run.poll() is None, run.communicate()
            samples.append((time.monotonic() - t0, _rss_kb(run.pid)))
        run.send_signal(signal.SIGINT)
        out, err = run.communicate(timeout=60)
    finally:
        for p in (run, mock):
            if p.poll() is None:
                p.kill()
            p.communicate()
    summary = json.loads(out)
    assert summary["ended"] == "interrupted", err
    base = next(kb for t, kb in samples if t >= WARMUP_S)
    after = [kb for t, kb in samples if t >= WARMUP_S]
    growth = max(after) - base
    wall = summary["wall_time_s"]
    exchanges = summary["round_trip_ms"]["n"]
    print(
        f"\nsoak {SOAK_S:.0f} s: {exchanges} exchanges in {wall:.0f} s "
        f"({exchanges / wall:.0f}/s), sim {summary['sim_time_s']:.0f} s; VmRSS at "
        f"{WARMUP_S:.0f} s {base} kB, end {samples[-1][1]} kB, max {max(after)} kB, growth "
        f"{growth} kB ({growth / (samples[-1][0] - WARMUP_S):.2f} kB/s); round trip "
        f"{summary['round_trip_ms']}"
    )
    assert growth <= RSS_BOUND_KB
    stale = summary["link"]["lockstep_stale_answers"]
    assert stale["zero"] == stale["newer"] == 0  # the loopback FC honours lockstep

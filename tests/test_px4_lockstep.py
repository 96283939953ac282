"""PX4 SITL itself honours the stale-answer rule (links.mavlink.answer_rule): in lockstep
each HIL_ACTUATOR_CONTROLS it sends carries the time_usec of the HIL_SENSOR it answers, so
the simulator takes one answer per HIL_SENSOR and drops none as stale.

Marked ``px4``; it runs where PX4 SITL is built: ``ROCKET_HIL_PX4_BUILD`` names the build
folder (``build/px4_sitl_default``, holding ``bin/px4`` and ``etc/``), started with the
airframe ``none_iris`` (10016) as the README says. Elsewhere it is skipped.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from tests.hil_helpers import CONFIGS, cli, events, tlog_messages

BUILD = Path(os.environ["ROCKET_HIL_PX4_BUILD"]) if os.environ.get("ROCKET_HIL_PX4_BUILD") else None
PX4 = BUILD / "bin" / "px4" if BUILD is not None else None

pytestmark = [
    pytest.mark.px4,
    pytest.mark.skipif(
        PX4 is None or not PX4.is_file(),
        reason="PX4 SITL is not built here (ROCKET_HIL_PX4_BUILD: its build folder)",
    ),
]


def test_px4_sitl_answers_each_hil_sensor_with_its_time_usec(tmp_path):
    log = tmp_path / "runs"
    run = cli(
        "run", str(CONFIGS / "canard-controlled.toml"), "--fc", "tcpin:127.0.0.1:4560",
        "--clock", "lockstep", "--duration", "20", "--quiet", "--json", "--log", str(log),
        "--wait-peer", "120",
    )  # fmt: skip
    px4 = subprocess.Popen(
        [str(PX4), "-d", str(BUILD / "etc"), "-w", str(tmp_path / "px4wd")],
        env=dict(os.environ, PX4_SYS_AUTOSTART="10016"),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=tmp_path,
    )
    try:
        out, err = run.communicate(timeout=600)
    finally:
        for p in (run, px4):
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(20)
                except subprocess.TimeoutExpired:
                    p.kill()
    assert run.returncode == 0, err
    summary = json.loads(out)
    lk = summary["link"]
    stale = lk["lockstep_stale_answers"]
    assert lk["fc_lockstep_seen"] and stale["zero"] == stale["newer"] == 0
    assert stale["duplicate"] <= lk["lockstep_resends"]  # a resend's second answer only
    (run_dir,) = [d for d in log.iterdir() if d.is_dir()]
    assert not [
        e for e in events(run_dir) if e["event"] == "message" and "time_usec equals" in e["text"]
    ]
    # what the issue measured from outside: every answer's time_usec is a HIL_SENSOR's
    tlog = run_dir / "telemetry.tlog"
    sensors = [m.time_usec for m in tlog_messages(tlog, ["HIL_SENSOR"])]
    answers = [m.time_usec for m in tlog_messages(tlog, ["HIL_ACTUATOR_CONTROLS"])]
    assert answers and set(answers) <= set(sensors)
    # While PX4 boots it answers nothing (v1.15.4: the first 40 to 80 HIL_SENSORs, 0.2-0.3 s, sent
    # as the run free-wheels); from the first HIL_SENSOR it answers on, each one is answered
    # and taken: as the answer (taken) or, late through a backlog, counted ``older``; the
    # last may end the run unanswered.
    n = summary["messages"]["hil_sensor"]
    assert n == len(sensors)
    index = {t: i for i, t in enumerate(sensors)}
    first = min(index[t] for t in answers)
    assert first < n // 2  # most of the run in lockstep, or it tests little
    assert lk["lockstep_answers_taken"] + stale["older"] >= n - first - 1

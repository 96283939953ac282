"""A campaign against PX4 SITL itself: configs/campaigns/px4-canard.toml, two flights on
two slots (PX4 instances 0 and 1, TCP 4560 and 4561, each in a working folder of its
own), every flight a lockstep session that PX4 answers.

Marked ``px4``; it runs where ``ROCKET_HIL_PX4`` names a px4 binary (etc/ beside its
bin/, airframe none_iris 10016), skipped elsewhere; minutes long, outside the default
suite's time budget.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import pytest

from tests.hil_helpers import cli

PX4 = Path(os.environ["ROCKET_HIL_PX4"]) if os.environ.get("ROCKET_HIL_PX4") else None
CAMPAIGN = Path(__file__).resolve().parent.parent / "configs" / "campaigns" / "px4-canard.toml"

pytestmark = [
    pytest.mark.px4,
    pytest.mark.skipif(
        PX4 is None or not PX4.is_file(),
        reason="PX4 SITL is not built here (ROCKET_HIL_PX4: its bin/px4)",
    ),
]


def test_two_px4_flights_on_two_slots(tmp_path):
    out = tmp_path / "out"
    p = cli("campaign", str(CAMPAIGN), "--json", "--out", str(out))
    stdout, err = p.communicate(timeout=1200)
    assert p.returncode == 0, err
    s = json.loads(stdout)
    assert s["failed"] == [] and s["fc"]["fates"] == {"ok": 2}, err
    assert {e["verdict"] for e in s["expectations"].values()} == {"PASS"}
    with (out / "outcomes.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2
    for row in rows:  # flown to apogee + 5 s, PX4 answering in lockstep
        assert float(row["t_end_s"]) - float(row["t_apogee_s"]) >= 5.0
        assert row["fc_fate"] == "ok"

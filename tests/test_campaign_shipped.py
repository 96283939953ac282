"""Every shipped campaign file (configs/campaigns/) loads, and its flights can be drawn
and written; the model rocket's flies a flight."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from hil.campaign.fc_flight import write_flight
from hil.campaign.sampling import flight_inputs, flight_rocket
from hil.campaign.spec import load_campaign
from hil.cli import main
from hil.missions.mission_file import load_mission

CAMPAIGNS = Path(__file__).resolve().parent.parent / "configs" / "campaigns"
SHIPPED = sorted(CAMPAIGNS.glob("*.toml"))
# the campaigns with a flight computer in the loop (the offline ones: test_campaign_examples)
SHIPPED_FC = [p for p in SHIPPED if "[campaign.fc]" in p.read_text()]


def test_there_are_shipped_campaigns():
    names = {p.name for p in SHIPPED}
    assert {"canard-fc.toml", "model-fc.toml", "px4-canard.toml"} <= names


@pytest.mark.parametrize("path", SHIPPED_FC, ids=lambda p: p.name)
def test_a_shipped_campaign_loads_and_writes_its_flights_missions(path, tmp_path):
    c = load_campaign(path)
    assert c.flights >= 2 and c.fc is not None
    c = replace(c, run_dir=str(tmp_path))
    for i in range(2):
        inputs = flight_inputs(c, i)
        flight_rocket(c, i, inputs)  # the drawn rocket is valid
        mission = load_mission(write_flight(c, i, inputs, tmp_path / f"flight-{i:05d}"))
        assert mission.events  # at least its end event


def test_the_model_campaign_flies_a_flight(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["campaign", str(CAMPAIGNS / "model-fc.toml"), "--flights", "1", "--workers", "1"]
    rc = main([*args, "--json", "--out", str(out)])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0 and s["failed"] == [], s["failed"]
    assert s["fc"]["fates"] == {"ok": 1}
    assert {e["verdict"] for e in s["expectations"].values()} == {"PASS"}

"""The example campaigns shipped in configs/campaigns/ each run (one flight of each, so
the file, its paths and its draws are checked, not the statistics), and `--until-ci`
says when its target was missed."""

import json

import pytest

from hil.cli import main
from hil.commands.campaign import format_summary
from hil.config.configs_path import configs_dir

CAMPAIGNS = sorted((configs_dir() / "campaigns").glob("*.toml"))
# with a flight computer in the loop: flown by tests/test_campaign_shipped.py (the model
# one) and test_campaign_px4.py; the offline examples here
OFFLINE = [p for p in CAMPAIGNS if "[campaign.fc]" not in p.read_text()]


def test_examples_ship():
    assert {"highpower-dispersion.toml", "model-wind.toml"} <= {p.name for p in CAMPAIGNS}


@pytest.mark.parametrize("path", OFFLINE, ids=lambda p: p.name)
def test_each_example_campaign_runs(path, capsys, tmp_path):
    n = 1
    argv = ["campaign", str(path), "--flights", str(n), "--workers", "1", "--json"]
    rc = main(argv)
    out = json.loads(capsys.readouterr().out)
    assert rc == 0, out.get("failed")
    assert out["flights"] == n and out["ok"] == n and out["failed"] == []


def test_until_ci_says_when_its_target_was_missed(capsys):
    path = configs_dir() / "campaigns" / "model-wind.toml"
    argv = ["campaign", str(path), "--flights", "2", "--workers", "1", "--until-ci", "0.001"]
    assert main([*argv, "--json"]) == 0  # a measurement: exit 0, the miss said
    got = capsys.readouterr()
    out = json.loads(got.out)
    assert out["until_ci_met"] is False and out["ci_width_m"] > 0.001
    # the interval's width falls as 1/sqrt(n): n (w/target)^2 flights would meet it
    need = out["until_ci_flights_needed"]
    assert need >= 2 * (out["ci_width_m"] / 0.001) ** 2 > 2
    assert "WARNING: --until-ci 0.001 m: NOT met: all 2 flights flown" in got.err
    assert f"(--flights {need})" in format_summary(out)  # the text says it too

"""`campaign --scheduler`: the same campaign on a Dask cluster of worker processes on
127.0.0.1 gives the local run's results, flight for flight."""

import csv
import json

import pytest

from hil.cli import main
from tests.test_campaign import campaign_file

distributed = pytest.importorskip("distributed", reason="the optional 'cluster' extra")


def _local_cluster():
    """Two worker processes on 127.0.0.1, no dashboard."""
    return distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    )


def test_cluster_run_is_identical_to_the_local_run(tmp_path, capsys):
    f = campaign_file(tmp_path, flights=8)
    assert main(["campaign", str(f), "--workers", "2", "--out", str(tmp_path / "local")]) == 0
    capsys.readouterr()
    with _local_cluster() as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        argv = ["campaign", str(f), "--scheduler", address, "--out", str(tmp_path / "dask")]
        assert main([*argv, "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["scheduler"] == address and s["flights"] == 8
    a = (tmp_path / "local" / "outputs.csv").read_bytes()
    assert (tmp_path / "dask" / "outputs.csv").read_bytes() == a


def test_unreachable_scheduler_is_a_clear_error(tmp_path, capsys, monkeypatch):
    from hil.campaign import cluster
    from tests.hil_helpers import free_port

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)  # nothing listens: fail fast

    f = campaign_file(tmp_path, flights=2)
    rc = main(["campaign", str(f), "--scheduler", f"tcp://127.0.0.1:{free_port()}"])
    err = capsys.readouterr().err
    assert rc == 2 and "cannot reach the scheduler" in err and "Traceback" not in err


def test_mission_campaign_on_a_cluster_is_identical_to_the_local_run(tmp_path, capsys):
    # closed loop: every flight is the mission (loopback flight computer on its own port,
    # servos, fast clock) in a worker process of the cluster; the lockstep fast clock is
    # deterministic, so the cluster's outputs and pass rates are the local run's
    from dataclasses import replace

    from hil.campaign.cluster import run_on_cluster
    from hil.campaign.spec import load_campaign
    from tests.test_campaign_mission import _campaign

    f = _campaign(tmp_path, flights=4)
    local = tmp_path / "local"
    assert main(["campaign", str(f), "--workers", "1", "--json", "--out", str(local)]) == 0
    want = json.loads(capsys.readouterr().out)
    with _local_cluster() as cluster:
        dask = tmp_path / "dask"
        argv = ["campaign", str(f), "--scheduler", cluster.scheduler_address, "--json"]
        assert main([*argv, "--out", str(dask)]) == 0
        # a worker on another machine has no copy of the mission file: the mission
        # travels with the campaign, so the flights fly with the file gone from here too
        campaign = replace(load_campaign(f), run_dir=str(tmp_path / "away"))
        (tmp_path / "m.toml").rename(tmp_path / "elsewhere.toml")
        away = list(run_on_cluster(campaign, [0, 1], cluster.scheduler_address))
    got = json.loads(capsys.readouterr().out)
    assert [r["status"] for r in away] == ["ok", "ok"], [r["error"] for r in away]
    with open(local / "outputs.csv", newline="") as fh:
        speeds = {int(row["flight"]): float(row["max_speed_mps"]) for row in csv.DictReader(fh)}
    assert {r["flight"]: r["max_speed_mps"] for r in away} == {i: speeds[i] for i in (0, 1)}
    assert got["ok"] == want["ok"] == 4, got["failed"]
    assert got["expectations"] == want["expectations"]
    assert (dask / "outputs.csv").read_bytes() == (local / "outputs.csv").read_bytes()
    assert (dask / "inputs.csv").read_bytes() == (local / "inputs.csv").read_bytes()
    # every flight's run folder is in the campaign folder, as locally
    for i in range(4):
        runs = [p for p in (dask / "flights" / f"flight-{i:05d}").iterdir() if p.is_dir()]
        assert len(runs) == 1 and (runs[0] / "summary.json").is_file()

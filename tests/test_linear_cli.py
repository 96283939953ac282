"""The linearize and schedule commands: output contract, files and user errors."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from hil.cli import main
from tests.linear_cases import CONFIGS

CANARD = str(CONFIGS / "canard-controlled.toml")


def test_linearize_json_contract(capsys):
    assert main(["linearize", CANARD, "--t", "8", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    a, b = np.array(rep["A"]), np.array(rep["B"])
    assert a.shape == (12, 12) and b.shape == (12, 3)
    assert rep["state_names"][:3] == ["du", "dv", "dw"] and len(rep["state_names"]) == 12
    assert rep["input_names"] == ["de", "da", "dr"]
    names = {m["name"] for m in rep["modes"]}
    assert {"short period", "weathercock", "roll"} <= names
    for m in rep["modes"]:
        assert set(m) >= {"name", "eigenvalue", "wn_rad_s", "zeta", "tau_s"}
    tf = rep["transfer_functions"]["q/de"]
    assert set(tf) >= {"zeros", "poles", "gain"}
    # the reported poles are eigenvalues of the reported A's rigid-body block (transfer
    # functions are computed on their subsystems, without the altitude feedback)
    eig = np.linalg.eigvals(a[:9, :9])
    for re_, im in tf["poles"]:
        assert np.min(np.abs(eig - complex(re_, im))) < 1e-6 * np.max(np.abs(eig))
    # every reported mode is an eigenvalue of the reported (full) A
    full = np.linalg.eigvals(a)
    for m in rep["modes"]:
        lam = complex(*m["eigenvalue"])
        assert np.min(np.abs(full - lam)) <= 1e-9 * max(abs(lam), 1e-6), m["name"]


def test_linearize_user_condition_and_plots(tmp_path, capsys):
    code = main(
        ["linearize", CANARD, "--mach", "0.5", "--altitude", "1000", "--plot", str(tmp_path)]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "short period" in out and "Mach 0.500" in out
    assert (tmp_path / "poles.png").stat().st_size > 0
    assert (tmp_path / "bode_q_de.png").stat().st_size > 0
    assert (tmp_path / "rlocus_p_da.png").stat().st_size > 0


@pytest.mark.parametrize(
    "args,message",
    [
        (["--t", "500"], "outside the free flight"),
        (["--mach", "-1", "--altitude", "100"], "positive Mach"),
        (["--mach", "0.5"], "--altitude"),
        (["--t", "8", "--fins", "nope"], "no movable fin set"),
    ],
)
def test_linearize_bad_input_is_a_user_error(capsys, args, message):
    assert main(["linearize", CANARD, *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_schedule_writes_csv_json_and_c_header(tmp_path, capsys):
    out = tmp_path / "sched"
    assert main(["schedule", CANARD, "--out", str(out), "--every", "4"]) == 0
    with (out / "schedule.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) >= 5
    times = [float(r["t_s"]) for r in rows]
    assert times == sorted(times)
    # the 4 s grid from the first breakpoint is there (the events in between as well)
    assert min(abs(t - (times[0] + 4.0)) for t in times) < 1e-9
    assert all(float(r["M_w"]) < 0.0 for r in rows)  # statically stable throughout
    doc = json.loads((out / "schedule.json").read_text())
    assert len(doc["points"]) == len(rows)
    assert "q/de" in doc["points"][0]["transfer_functions"]
    header = (out / "schedule.h").read_text()
    assert f"#define RH_SCHED_N {len(rows)}" in header
    assert "static const float RH_SCHED_MACH[RH_SCHED_N]" in header


def test_schedule_at_mach_points(tmp_path, capsys):
    out = tmp_path / "m"
    assert main(["schedule", CANARD, "--out", str(out), "--mach-points", "0.3", "0.6"]) == 0
    with (out / "schedule.csv").open() as f:
        machs = [float(r["mach"]) for r in csv.DictReader(f)]
    # each Mach is crossed on the way up (boost) and down (coast)
    assert len(machs) == 4
    assert sorted(round(m, 3) for m in machs) == [0.3, 0.3, 0.6, 0.6]
    assert main(["schedule", CANARD, "--out", str(out), "--mach-points", "3.0"]) == 2

"""Schedules at the events: breakpoints at rail exit, burnout, max q, the transonic band
and apogee; monotonic parts for indexing by dynamic pressure or Mach; force and moment
names apart in the C header."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from dynamics.linear.inputs import control_inputs
from dynamics.linear.jacobian import numerical_model
from dynamics.linear.trim import reference_at_time
from hil.cli import main
from tests.linear_cases import CONFIGS, plant

CANARD = str(CONFIGS / "canard-controlled.toml")


@pytest.fixture(scope="module")
def sched(tmp_path_factory):
    out = tmp_path_factory.mktemp("sched")
    assert main(["schedule", CANARD, "--out", str(out), "--every", "4", "--index", "qbar"]) == 0
    with (out / "schedule.csv").open() as f:
        rows = list(csv.DictReader(f))
    doc = json.loads((out / "schedule.json").read_text())
    return rows, doc, (out / "schedule.h").read_text()


def _events(doc) -> dict[str, float]:
    out = {}
    for p in doc["points"]:
        for name in (p["event"] or "").split(" + "):
            if name:
                out.setdefault(name, p["row"]["t_s"])
    return out


def test_breakpoints_at_the_events_as_well_as_the_grid(sched):
    rows, doc, _ = sched
    _, model, traj = plant()
    free = [r for r in traj if r.phase == "free" and r.airspeed >= 5.0]
    ev = _events(doc)
    times = [float(r["t_s"]) for r in rows]
    assert times == sorted(times)
    # the grid, every 4 s from rail exit, is all there
    t0 = free[0].t
    for k in range(int((free[-1].t - t0) // 4.0) + 1):
        assert min(abs(t - (t0 + 4.0 * k)) for t in times) <= 1e-6  # (or an event there)
    # (linear_cases flies fixed steps, the command error-controlled ones: 1e-4 s apart)
    assert ev["rail exit"] == pytest.approx(t0, abs=1e-4)
    assert ev["apogee"] == pytest.approx(free[-1].t, abs=0.03)
    assert ev["burnout"] == pytest.approx(model.motor.burnout_time)
    # max q: no sample of the flown trajectory has a higher q (within the refinement)
    q_max = max(r.qbar for r in free)
    t_q = max(free, key=lambda r: r.qbar).t
    assert ev["max q"] == pytest.approx(t_q, abs=0.03)
    q_at = next(p["row"]["qbar_pa"] for p in doc["points"] if p["row"]["t_s"] == ev["max q"])
    assert q_at == pytest.approx(q_max, rel=1e-3)
    # the transonic band's edge: the canard rocket passes Mach 0.8 up and down
    machs = [p["row"]["mach"] for p in doc["points"] if "Mach 0.8" in (p["event"] or "")]
    assert len(machs) == 2 and machs == pytest.approx([0.8, 0.8], abs=2e-3)


def test_interpolating_across_max_q_and_burnout_holds_the_derivatives(sched):
    # the issue: with breakpoints 2.788 and 3.288 s around max q and burnout, M_de
    # interpolated at 3.038 s was 7.7 % and L_da 8.1 % off the model there; with the max q
    # and burnout breakpoints, within 1 %
    rows, _, _ = sched
    rocket, model, traj = plant()
    t = 3.038
    lin = numerical_model(model, reference_at_time(traj, t), control_inputs(rocket.airframe))
    times = np.array([float(r["t_s"]) for r in rows])
    for col, (i, j) in (("M_de", (4, 0)), ("L_da", (3, 1))):
        vals = np.array([float(r[col]) for r in rows])
        assert np.interp(t, times, vals) == pytest.approx(lin.B[i, j], rel=0.01), col


def test_parts_indexed_by_qbar_are_monotonic_and_split_at_burnout(sched):
    rows, doc, header = sched
    ev = _events(doc)
    q = [float(r["qbar_pa"]) for r in rows]
    t = [float(r["t_s"]) for r in rows]
    segs = doc["segments"]
    assert [s["name"] for s in segs][-1] == "coast"
    assert segs[0]["first"] == 0 and segs[-1]["last"] == len(rows) - 1
    for a, b in zip(segs, segs[1:], strict=False):
        assert b["first"] == a["last"]  # the boundary breakpoint is shared
    for s in segs:
        part = q[s["first"] : s["last"] + 1]
        d = np.diff(part)
        assert np.all(d >= 0) if s["increasing"] else np.all(d <= 0), s["name"]
    coast = segs[-1]
    assert t[coast["first"]] == pytest.approx(ev["burnout"])
    # q peaks before burnout: the boost splits there, at the max q breakpoint
    assert t[segs[0]["last"]] == pytest.approx(ev["max q"])
    assert "#define RH_SCHED_INDEX RH_SCHED_QBAR_PA" in header
    assert f"#define RH_SCHED_SEG_COAST_FIRST {coast['first']}" in header


def test_header_names_forces_apart_from_moments(sched):
    _, doc, header = sched
    # C_N_delta_e is a normal force, C_n_delta_r a yaw moment: both read CN_DELTA_ in
    # upper case, so each also has a name that says which
    assert doc["column_kinds"]["CN_delta_e"] == "force coefficient"
    assert doc["column_kinds"]["Cn_delta_r"] == "moment coefficient"
    assert doc["column_kinds"]["M_de"] == "moment derivative"
    assert "#define RH_SCHED_FORCE_CN_DELTA_E RH_SCHED_CN_DELTA_E" in header
    assert "#define RH_SCHED_MOMENT_CN_DELTA_R RH_SCHED_CN_DELTA_R" in header
    assert not re.search(r"MOMENT_CN_DELTA_E|FORCE_CN_DELTA_R", header)


def test_mach_index_boost_rises_and_coast_falls(tmp_path, capsys):
    out = tmp_path / "m"
    assert main(["schedule", CANARD, "--out", str(out), "--every", "6", "--index", "mach"]) == 0
    doc = json.loads((out / "schedule.json").read_text())
    machs = [p["row"]["mach"] for p in doc["points"]]
    segs = doc["segments"]
    # Mach rises through the boost until the thrust tail no longer beats the drag (just
    # before burnout), then falls: each part monotonic, the coast falling
    assert segs[0]["increasing"] and segs[-1]["name"] == "coast" and not segs[-1]["increasing"]
    for s in segs:
        d = np.diff(machs[s["first"] : s["last"] + 1])
        assert np.all(d >= 0) if s["increasing"] else np.all(d <= 0), s["name"]
    # the boost turns at the max Mach breakpoint
    turn = segs[0]["last"]
    assert "max Mach" in doc["points"][turn]["event"]
    assert "indexed by mach: boost 1 rows" in capsys.readouterr().out

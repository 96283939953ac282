"""Plots a user reads: alpha and static margin in free flight only, events marked, runs
labelled by rocket and by what differs, panels with nothing to show left out, each fin
of a run in its own panel. (Pictures are looked at by eye; these hold the logic.)"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

from dynamics.offline import fly  # noqa: E402
from hil.config import load_rocket  # noqa: E402
from hil.config.flight_setup import build_simulation  # noqa: E402
from hil.replays.replay import RunRecord, Trace  # noqa: E402
from hil.reports.plots import flight_events, free_flight_span, plot_flight  # noqa: E402
from hil.reports.replay_plots import compare_labels, plot_two  # noqa: E402
from hil.reports.run_plots import bridged, fault_spans, fin_names, plot_run  # noqa: E402
from links.mocks.fc_mixer import FinChannel  # noqa: E402
from links.mocks.mock_fc import MockFcConfig  # noqa: E402
from tests.hil_helpers import CONFIGS, fly_session  # noqa: E402


def test_fly_plot_marks_the_events_and_spans_free_flight(tmp_path):
    rocket = load_rocket(CONFIGS / "model-subsonic.toml")
    sim = build_simulation(rocket)
    rows = fly(sim, until="ground", dt=0.02, free_dt=None)  # rows every 0.02 s in free flight
    events = flight_events((e.t, e.name) for e in sim.events)
    labels = [label for _, label in events]
    assert labels[:3] == ["rail exit", "burnout", "drogue"] and labels[-1] == "landing"
    span = free_flight_span([r.t for r in rows], [r.phase == "free" for r in rows])
    # free flight runs from the rail exit to the drogue (burnout + 3 s), not to landing
    assert span is not None
    assert abs(span[0] - sim.record.t_rail_exit) < 0.021
    assert abs(span[1] - sim.record.chute_fired["drogue"]) < 0.021
    out = tmp_path / "fly.png"
    plot_flight(rows, sim, str(out))
    assert out.stat().st_size > 10_000


def _record(tmp_path, name, **meta) -> RunRecord:
    d = tmp_path / name
    d.mkdir()
    base = {"rocket_file": "canard-controlled.toml", "seed": 1, "clock": "lockstep"}
    return RunRecord(d, {**base, **meta}, [], [], [], 1e-3, 8, 0, {"rocket": "Canard Controlled"})


def test_runs_are_labelled_by_rocket_and_by_what_differs(tmp_path):
    a, b = _record(tmp_path, "a", seed=1), _record(tmp_path, "b", seed=2, clock="realtime")
    la, lb, title = compare_labels(a, b)
    assert la == "Canard Controlled (seed 1, lockstep clock)"
    assert lb == "Canard Controlled (seed 2, realtime clock)"
    assert title == "Canard Controlled: two runs, seed and clock differ"
    # nothing differs but the folder: the folders name them
    la, lb, title = compare_labels(_record(tmp_path, "c"), _record(tmp_path, "d"))
    assert (la, lb) == ("Canard Controlled (c)", "Canard Controlled (d)")
    assert title.endswith("same settings")
    la, lb, title = compare_labels(a, b, closed_loop=True)
    assert la.startswith("recorded: ") and lb.startswith("reflown closed loop, loopback FC: ")


def _trace(fins: tuple[float, ...]) -> Trace:
    t = [0.01 * k for k in range(100)]
    return Trace(
        t=t, alt=[10.0 * x for x in t], mach=[0.1] * 100, alpha_deg=[1.0] * 100,
        defl_deg=[fins] * 100, free=[k > 10 for k in range(100)], events=[(0.1, "rail_exit")],
    )  # fmt: skip


def test_an_empty_fin_panel_is_left_out(tmp_path):
    out = tmp_path / "two.png"
    assert plot_two(_trace((0.0,) * 4), _trace((0.0,) * 4), ("A", "B"), str(out), "t") == [
        "altitude",
        "Mach",
        "alpha",
    ]
    assert "fins" in plot_two(_trace((0.5, 0.0, 0.0, 0.0)), _trace((0.0,) * 4), ("A", "B"),
                              str(out), "t")  # fmt: skip


def test_fault_spans_follow_the_health_events():
    health = [
        {"servo": "canards[0]", "kind": "tracking", "t_flight_s": 1.0},
        {"servo": "canards[0]", "kind": "policy", "t_flight_s": 1.0},
        {"servo": "canards[0]", "kind": "reversed", "t_flight_s": 1.5},
        {"servo": "canards[0]", "kind": "recovered", "detail": "reversed", "t_flight_s": 2.0},
        {"servo": "canards[0]", "kind": "recovered", "detail": "tracking", "t_flight_s": 3.0},
        {"servo": "canards[1]", "kind": "tracking", "t_flight_s": 4.0},
        {"servo": "canards[0]", "kind": "stuck", "t_flight_s": 5.0},
    ]
    assert fault_spans(health, "canards[0]", 9.0) == [(1.0, 3.0), (5.0, 9.0)]
    assert fault_spans(health, "canards[1]", 9.0) == [(4.0, 9.0)]


def test_a_fault_that_clears_for_a_moment_is_drawn_as_one_span():
    # the demo's stuck servo: its tracking fault clears for 0.1 s now and then
    spans = [(1.0, 3.0), (3.1, 5.0), (5.2, 6.0), (9.0, 10.0)]
    assert bridged(spans, 2.0) == [(1.0, 6.0), (9.0, 10.0)]
    assert bridged(spans, 0.05) == spans


def test_run_plot_names_each_fin_from_the_rocket_snapshot(tmp_path):
    fc = MockFcConfig(
        fins=[FinChannel(k, math.radians(90.0 * k), 1) for k in range(4)],
        placement="canard", kq=0.3, kr=0.3, arm_after_s=0.0,
    )  # fmt: skip
    summary, run = fly_session(
        CONFIGS / "canard-controlled.toml", tmp_path / "runs", fc, clock="lockstep",
        duration_s=2.0,
    )  # fmt: skip
    names = fin_names(Path(run), 8)
    assert names == [f"canards[{k}]" for k in range(4)] + [f"tail[{k}]" for k in range(4)]
    out = plot_run(run, tmp_path / "flight.png")
    assert out.stat().st_size > 10_000


def test_the_ascent_axis_holds_apogee_and_the_first_chute():
    from dynamics.simulation import FlightRecord
    from hil.reports.plots import ascent_window_end

    # the model's drogue opens 0.66 s before apogee (burnout + 3 s): both inside
    rec = FlightRecord(t_apogee=5.46, chute_fired={"drogue": 4.80})
    assert ascent_window_end(rec, 82.0) == pytest.approx(1.08 * 5.46)
    # a dual deploy: the main (206 s) is not the first chute; the drogue 1 s after apogee
    rec = FlightRecord(t_apogee=30.47, chute_fired={"drogue": 31.47, "main": 206.4})
    assert ascent_window_end(rec, 263.5) == pytest.approx(1.08 * 31.47)
    # flown to apogee only: the axis ends with the flight, just past its apogee marker
    assert ascent_window_end(FlightRecord(t_apogee=5.46), 5.455) == pytest.approx(1.01 * 5.46)

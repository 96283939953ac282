"""Missions at scale: a stated cap on events (and expectations) per mission, refused in
one line before anything flies; below it the events sit in time-ordered queues, so a
tick touches only what is due, and each still fires at the first tick its condition
holds, those of one tick in file order.

Measured (`rocket-hil mission` of a 5 s fast-clock flight with 10,000 events never due,
user CPU): 10.9 s before the queues, 2.0 s after, 1.8 s with one event.
"""

from __future__ import annotations

import json
from pathlib import Path

from hil.cli import main
from hil.missions.mission_file import MAX_EVENTS
from hil.runs import read_state

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
RATE_HZ = 500.0
DT_US = 2000
HEAD = f"""[mission]
rocket = "{CONFIGS / "model-subsonic.toml"}"
clock = "fast"
duration = {{duration}}
launch_on = "now"
rate_hz = {RATE_HZ}
"""
BIAS = 'do = "sensor-bias"\nsensor = "baro"\nvalue = 0.0\n'  # a fault that changes nothing


def _mission(tmp_path: Path, whens: list[str], duration: float = 2.5, extra: str = "") -> Path:
    body = "".join(f'[[event]]\nwhen = "{w}"\n{BIAS}' for w in whens)
    path = tmp_path / "m.toml"
    path.write_text(HEAD.format(duration=duration) + body + extra)
    return path


def test_past_the_cap_a_mission_is_refused_in_one_line(tmp_path, capsys):
    assert MAX_EVENTS == 10_000
    path = _mission(tmp_path, ["t = 1000"] * (MAX_EVENTS + 1))
    assert main(["mission", str(path), "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "event: 10001 [[event]] tables, too many; expected at most 10000" in err, err
    assert not (tmp_path / "runs").exists()  # refused before a run folder
    expect = '[[expect]]\nkey = "apogee_m"\nmin = 0.0\n' * 10_001
    path = _mission(tmp_path, ["t = 1"], extra=expect)
    assert main(["mission", str(path), "--out", str(tmp_path / "runs")]) == 2
    assert "10001 [[expect]] tables, too many" in capsys.readouterr().err


def _first_tick(ok, ticks: int) -> int | None:
    return next((k for k in range(ticks) if ok(k)), None)


def test_thousands_of_events_fire_at_their_first_due_tick_in_file_order(tmp_path, capsys):
    # every kind of condition, shuffled together: session times, flight times, after
    # launch and after burnout (the C6 burns out at about 1.9 s, inside the 2.5 s run),
    # thresholds either way, and ones never due
    whens = []
    for i in range(600):
        whens += [
            f"after start + {(i * 7 % 600) * 0.004:.3f}",
            f"t = {(i * 11 % 600) * 0.004:.3f}",
            f"after launch + {(i * 13 % 600) * 0.004:.3f}",
            f"after burnout + {(i % 40) * 0.01:.2f}",
            f"altitude > {(i * 17 % 600) * 0.2:.1f}",
            f"speed < {(i % 30) * 1.0:.1f}",
            "t = 1000",
        ]
    path = _mission(tmp_path, whens)
    capsys.readouterr()
    rc = main(["mission", str(path), "--out", str(tmp_path / "runs"), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0, out
    s = out["summary"]
    cols, rows = read_state(out["run_dir"])
    ticks = len(rows)
    tf, alt = rows[:, cols.index("t_flight_s")], -rows[:, cols.index("d")]
    speed = rows[:, cols.index("airspeed")]
    burnout = s["burnout_time_s"]
    assert burnout is not None and burnout < 2.3

    # the mission stage runs first in tick k: it sees the session time k dt and the
    # flight as the previous tick left it (row k - 1); launched from tick 0 on
    def when_due(w: str):
        kind, _, value = w.rpartition(" ")
        v = float(value)
        if kind == "after start +":
            return lambda k: k * DT_US / 1e6 >= v
        if kind in ("t =", "after launch +"):
            return lambda k: k >= 1 and tf[k - 1] >= v
        if kind == "after burnout +":
            return lambda k: k >= 1 and tf[k - 1] >= burnout + v
        if kind == "altitude >":
            return lambda k: k >= 1 and alt[k - 1] > v
        assert kind == "speed <"
        return lambda k: k >= 1 and speed[k - 1] < v

    want = []
    for i, w in enumerate(whens):
        k = _first_tick(when_due(w), ticks)
        if k is not None:
            want.append((k, i))
    fired = [(round(e["t_s"] * RATE_HZ), e["when"]) for e in s["mission_events"]]
    # the same events, each at its tick, in tick order and in file order within a tick
    assert len(fired) == len(want) > 3000
    assert fired == [(k, " ".join(whens[i].split())) for k, i in sorted(want)]
    assert "t = 1000" not in {w for _, w in fired}

"""The tick's own work split by stage (hil.session.tick_times), fed with known durations."""

from __future__ import annotations

import pytest

from hil.session.tick_times import TickTimes, heaviest


class _Stage:
    def __init__(self, name, parts=None):
        self.name = name
        if parts is not None:
            self.parts = lambda: parts


def test_stage_times_parts_and_slow_ticks_add_up():
    stages = [_Stage("a"), _Stage("servos", [("CAN out", 20e-6), ("CAN in", 50e-6)]), _Stage("b")]
    times = TickTimes(slow_s=1e-3)
    rows = times.layout(stages)
    # three ticks of 100 + 100 + 300 us, then one slow one (the servos stage at 1 ms)
    for _ in range(3):
        times.add(rows, [100e-6, 100e-6, 300e-6])
    times.add(rows, [100e-6, 1000e-6, 300e-6])
    d = times.as_dict()
    assert d["ticks"] == 4 and d["slow_ticks"] == 1
    by = {s["stage"]: s for s in d["stages"]}
    # the parts come out of their stage: servos keeps 100 - 20 - 50 = 30 us (910 us when slow)
    assert by["CAN out"]["mean_us"] == pytest.approx(20.0)
    assert by["CAN in"]["mean_us"] == pytest.approx(50.0)
    assert by["servos"]["mean_us"] == pytest.approx((3 * 30 + 930) / 4)
    assert by["servos"]["slow_mean_us"] == pytest.approx(930.0)
    assert by["servos"]["max_us"] == pytest.approx(930.0)
    assert by["a"]["slow_mean_us"] == pytest.approx(100.0)
    # the whole tick: 500 us three times, 1400 once
    assert d["mean_us"] == pytest.approx((3 * 500 + 1400) / 4)
    assert d["max_us"] == pytest.approx(1400.0)
    assert sum(s["share_pct"] for s in d["stages"]) == pytest.approx(100.0, abs=0.3)
    assert [name for name, _ in heaviest(d, 2, slow=True)] == ["servos", "b"]
    assert [name for name, _ in heaviest(d, 1)] == ["b"]


def test_a_stage_inserted_later_gets_its_own_row():
    stages = [_Stage("a")]
    times = TickTimes(slow_s=1.0)
    times.add(times.layout(stages), [1e-6])
    stages.insert(0, _Stage("mission"))
    times.add(times.layout(stages), [4e-6, 1e-6])
    d = times.as_dict()
    assert [s["stage"] for s in d["stages"]] == ["a", "mission"]
    assert d["stages"][1]["mean_us"] == pytest.approx(2.0)
    assert TickTimes(1.0).as_dict() == {"ticks": 0}


def test_parts_are_listed_after_their_stage():
    stages = [_Stage("servos", [("CAN out", 1e-6)]), _Stage("physics")]
    times = TickTimes(slow_s=1.0)
    times.add(times.layout(stages), [2e-6, 3e-6])
    assert [s["stage"] for s in times.as_dict()["stages"]] == ["servos", "CAN out", "physics"]


def test_the_top_ticks_are_those_at_the_p99_and_name_their_largest_stage():
    from hil.session.tick_times import TOP_EVERY

    stages = [_Stage("physics"), _Stage("servos", [("CAN in", 0.0)])]
    times = TickTimes(slow_s=1.0)
    rows = times.layout(stages)
    # TOP_EVERY ticks of physics 100 + servos 50 us: the p99 is then 150 us, so every
    # later tick of at least 150 us is a top tick; of the next ten, the odd ones spend
    # 600 us in the servos stage (the largest there), the even ones are ordinary (150 us,
    # physics the largest)
    for _ in range(TOP_EVERY):
        times.add(rows, [100e-6, 50e-6], cpu=120e-6)
    for k in range(10):
        times.add(rows, [100e-6, 600e-6 if k % 2 else 50e-6], cpu=120e-6)
    d = times.as_dict()
    assert d["top_threshold_us"] == pytest.approx(150.0)
    assert d["top_ticks"] == 10
    by = {s["stage"]: s for s in d["stages"]}
    assert by["servos"]["top_mean_us"] == pytest.approx((5 * 600 + 5 * 50) / 10)
    assert by["physics"]["top_mean_us"] == pytest.approx(100.0)
    assert (by["servos"]["top_largest"], by["physics"]["top_largest"]) == (5, 5)
    assert d["cpu_mean_us"] == pytest.approx(120.0) and d["cpu_p99_us"] == pytest.approx(120.0)


def test_no_cpu_time_given_leaves_it_out():
    times = TickTimes(slow_s=1.0)
    times.add(times.layout([_Stage("a")]), [1e-6])
    d = times.as_dict()
    assert d["cpu_mean_us"] is None and d["cpu_p99_us"] is None and d["top_ticks"] == 0

"""The bounded summaries of per-tick figures (hil.session.quantiles): percentiles within their
stated error of the exact sorted-list value, in memory that does not grow with the count;
and the session's round trips and the pacer's lateness kept that way."""

from __future__ import annotations

import math
import pickle
import random
import time

import pytest

from dynamics.samples import ActuatorControls
from hil.session.pacing import Pacer
from hil.session.quantiles import EXACT_KEPT, FLOOR, RATIO, LogHistogram
from hil.session.tick import Tick
from tests.test_pacing import PERIOD, FakeClock

PCTS = (0, 1, 10, 50, 90, 99, 99.9, 100)


def _exact(values: list[float], p: float) -> float:
    """What the summaries reported from a full list: the value at rank int(p/100 n)."""
    v = sorted(values)
    return v[min(len(v) - 1, int(p / 100 * len(v)))]


def _footprint(obj) -> int:
    return len(pickle.dumps(obj))


def _same_size(a: int, b: int) -> bool:
    """Pickled sizes that differ only by the width of the counts (a larger int): +-16 B."""
    return abs(a - b) <= 16


def test_percentiles_are_exact_up_to_the_kept_values_then_within_half_a_percent():
    rng = random.Random(7)
    # round trips of a loaded machine: a lognormal body (50 µs .. ms), a tail of stalls,
    # zeros and sub-0.1 µs values (a lateness that is none), one hour-long outlier
    values = [rng.lognormvariate(math.log(60e-6), 0.8) for _ in range(60_000)]
    values += [rng.uniform(5e-3, 0.2) for _ in range(2_000)]
    values += [0.0] * 500 + [rng.uniform(0.0, FLOOR) for _ in range(500)] + [3600.0]
    rng.shuffle(values)
    small = LogHistogram()
    for v in values[: EXACT_KEPT - 1]:
        small.add(v)
    for p in PCTS:
        assert small.quantile(p) == _exact(values[: EXACT_KEPT - 1], p)
    h = LogHistogram()
    for v in values:
        h.add(v)
    assert h.n == len(values) and h.min == min(values) and h.max == max(values)
    # a bin spans a factor RATIO; its geometric middle is within sqrt(RATIO) of anything
    # in it: 0.4988 % relative. At or below FLOOR (one bin) the error is at most FLOOR
    bound = math.sqrt(RATIO) - 1.0
    for p in PCTS:
        exact, est = _exact(values, p), h.quantile(p)
        if exact <= FLOOR:
            assert abs(est - exact) <= FLOOR, p
        else:
            assert abs(est - exact) <= bound * exact * (1 + 1e-12), (p, est, exact)
    assert h.quantile(0) == min(values) and h.quantile(100) == 3600.0
    assert LogHistogram().quantile(50) is None


def test_its_memory_does_not_grow_with_the_count():
    rng = random.Random(3)
    h = LogHistogram()
    for _ in range(EXACT_KEPT + 10):
        h.add(rng.expovariate(1e4))
    full = _footprint(h)
    for _ in range(200_000):
        h.add(rng.expovariate(1e4))
    assert _same_size(_footprint(h), full)
    # and below the switch it never exceeds what it holds at the switch: 8 bytes a value
    assert full <= 8 * EXACT_KEPT + 1024 + 8 * 2600


def test_a_sessions_round_trips_are_a_bounded_summary(tmp_path):
    # the session's own bookkeeping (Session.take_answers), fed 100,000 answers: its round
    # trips were a list, 32 bytes an answer (70 kB a second of lockstep against the
    # loopback FC, 250 MB an hour); now the same figures in fixed memory
    from hil.config import load_rocket
    from hil.session.session import Session, SessionOptions
    from links.mavlink.link import MavlinkLink
    from tests.hil_helpers import CONFIGS

    rocket = load_rocket(CONFIGS / "model-subsonic.toml")
    opts = SessionOptions(log_dir=str(tmp_path), status=False, clock="lockstep")
    link = MavlinkLink("tcpin:127.0.0.1:0")
    session = Session(rocket, link, opts)
    try:
        sizes = []
        for i in range(100_000):
            session.sensor_sent_wall = time.perf_counter()
            a = ActuatorControls(4000 * i, (0.0,) * 16, 0x80, 1)
            session.take_answers([a], Tick(i, 0.0))
            if i + 1 in (10_000, 100_000):
                sizes.append(_footprint(session.rtt))
        assert _same_size(*sizes)
        rtt = session.summary("completed")["round_trip_ms"]
        assert set(rtt) == {"min", "p50", "p99", "n"} and rtt["n"] == 100_000
        assert 0.0 <= rtt["min"] <= rtt["p50"] <= rtt["p99"]
    finally:
        link.close()
        session.log.close({})


def test_the_pacers_lateness_is_a_bounded_summary():
    # every paced tick's lateness was appended to an array: 8 bytes a tick, 29 MB an hour
    # at 1 kHz. Its state now (everything but the clock it was handed) stays the same size
    clock = FakeClock(overshoot=Pacer.SPIN_S)  # each sleep wakes at the deadline: no spin
    p = Pacer(PERIOD, clock=clock, sleep=clock.sleep)
    p.start()
    sizes = []
    for k in range(1, 100_001):
        clock.work(0.0003)
        p.wait(k)
        if k in (10_000, 100_000):
            state = {n: v for n, v in vars(p).items() if n not in ("clock", "sleep")}
            sizes.append(_footprint(state))
    assert _same_size(*sizes)
    s = p.stats()
    assert s["ticks"] == 100_000 and s["overruns"] == 0
    assert s["lateness_us"]["max"] == pytest.approx(p.late.max * 1e6)

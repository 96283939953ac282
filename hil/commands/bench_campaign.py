"""bench's flight-computer campaign figure: flights per minute per core against the
loopback FC (the shipped canard campaign, to apogee + 5 s, its faults drawn), a few
flights on a few slots, as ``rocket-hil campaign configs/campaigns/canard-fc.toml --fc
mock`` flies them."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from dataclasses import replace

CAMPAIGN = "campaigns/canard-fc.toml"


def fc_campaign(flights: int, slots: int) -> dict:
    """Fly ``flights`` flights of the shipped canard FC campaign on ``slots`` worker
    processes. ``flights_per_min_per_core`` counts the CPU the flights took (the parent's
    and the workers', user + sys): what one core gives, whatever else the machine runs;
    ``flights_per_min_wall_per_slot`` the wall clock's, which a loaded machine lowers."""
    from hil.campaign.runner import run_local
    from hil.campaign.spec import load_campaign
    from hil.config.configs_path import shipped_config

    campaign = load_campaign(shipped_config(CAMPAIGN), "mock").with_overrides(flights=flights)
    tmp = tempfile.mkdtemp(prefix="rocket-hil-bench-fc-")
    campaign = replace(campaign, run_dir=tmp)
    t0 = os.times()
    w0 = time.perf_counter()
    try:
        results = list(run_local(campaign, list(range(flights)), slots))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    wall = time.perf_counter() - w0
    t1 = os.times()  # the workers are reaped when the pool shuts down: counted here
    cpu = (t1.user - t0.user) + (t1.system - t0.system)
    cpu += (t1.children_user - t0.children_user) + (t1.children_system - t0.children_system)
    ok = sum(1 for r in results if r.get("status") == "ok")
    flown = [r.get("outcomes", {}).get("t_end_s") for r in results]
    return {
        "campaign": str(shipped_config(CAMPAIGN)),
        "flights": flights,
        "slots": slots,
        "ok": ok,
        "wall_s": wall,
        "cpu_s": cpu,
        "cpu_s_per_flight": cpu / flights,
        "flight_s_mean": sum(f for f in flown if f) / max(1, sum(1 for f in flown if f)),
        "flights_per_min_per_core": 60.0 * flights / cpu if cpu > 0 else None,
        "flights_per_min_wall_per_slot": 60.0 * flights / wall / slots,
        "load_average": list(os.getloadavg()),
    }

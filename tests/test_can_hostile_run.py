"""A whole lockstep run with CAN servos on the virtual bus while a node claims a fin at
65504 rad (the largest float16): refused, logged, shown live, held, never flown."""

from __future__ import annotations

import math

import can
import numpy as np

from links.can import codec
from tests.test_can_run import can_run, health, state

DEG = math.pi / 180.0


def test_65504_rad_status_is_never_flown_and_hold_last_holds_the_good_value(tmp_path):
    other = {}

    def liar(servos, t):
        # node 21 (canards[0]'s servo) "reports" 65504 rad, on its own bus handle
        other["bus"] = can.Bus(interface="virtual", channel=servos.config.channel)
        for m in codec.encode_status(0, 65504.0, 21, 0, speed=0.0, force=0.0):
            other["bus"].send(m)

    lines = []

    def watch(servos, t):
        lines.append(servos.status_line(t))  # the live line, as of the previous tick

    try:
        summary, run_dir, w, _ = can_run(tmp_path, duration=1.5, at=0.8, action=liar, each=watch)
    finally:
        if "bus" in other:
            other["bus"].shutdown()
    assert summary["ended"] == "completed"
    st = state(run_dir)
    # travel +-12 deg plus the 2 deg margin: nothing beyond was ever flown (before: 3.75
    # million degrees in the state log and the physics)
    assert np.all(np.abs(st["defl_0"]) <= 14.0 * DEG)
    assert np.all(np.isfinite(st["defl_0"]))
    can_sum = summary["can"]
    assert can_sum["rejected_values"] == {"status.position.range": 1}
    assert can_sum["rejected_by_servo"] == {"canards[0]": 1}
    ev = [e for e in health(run_dir) if e["kind"] == "feedback-invalid"]
    assert len(ev) == 1 and ev[0]["servo"] == "canards[0]" and "65504" in ev[0]["detail"]
    t_bad = ev[0]["t_s"]
    assert abs(t_bad - w.t_action) < 1e-9  # seen in the tick it arrived
    # hold-last: the value measured just before, held for the 0.5 s the fault lasts
    k0 = int(np.searchsorted(st["t_s"], t_bad))
    held = st["defl_0"][k0 - 1]
    during = (st["t_s"] >= t_bad) & (st["t_s"] < t_bad + 0.49)
    assert np.all(st["defl_0"][during] == held)
    assert any(
        e["kind"] == "recovered" and e["detail"] == "feedback-invalid" for e in health(run_dir)
    )
    assert any(e["kind"] == "policy" and "hold-last" in e["detail"] for e in health(run_dir))

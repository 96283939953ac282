"""servo-check's closing lines: no servo answering is said as such, with the node IDs
expected and what to check; failures are counted in servos, not steps."""

from __future__ import annotations

from hil.cli import main


def test_no_servo_answering_names_the_nodes_and_what_to_check(capsys):
    # a virtual bus with nobody on it: every step times out without feedback
    rc = main(["servo-check", "--can", "virtual:sc_nobody", "--servo", "21:0,22:1",
               "--dwell", "0.05"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 1
    assert "nan" not in out.lower(), out  # no "+nand" for a missing measurement
    rows = [ln for ln in out.splitlines() if ln.startswith("fin[")]
    assert len(rows) == 6 and all(r.endswith("NO FEEDBACK") and " -- " in r for r in rows)
    assert "no servo answered on virtual:sc_nobody" in out
    assert "node 21 (fin[0], actuator 0)" in out and "22 (fin[1], actuator 1)" in out
    assert "nothing at all was received" in out
    assert "--with-mock" in out  # the hint for a virtual bus
    assert "failed" not in out  # not "6 failed" (steps)


def test_failures_are_counted_in_servos_and_all_following_says_so(capsys):
    # the loopback servos (simulated clock) slew at a finite rate: 20 deg is not reached
    # within a 0.03 s dwell, 0 deg (where they start) is; two servos, one bad step each
    rc = main(["servo-check", "--can", "virtual:sc_slow", "--servo", "21:0,22:1",
               "--with-mock", "--dwell", "0.03", "--angles", "0,20",
               "--max-deflection", "25"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 1
    assert "servo-check: 2 of 2 servos failed (2 of 4 steps)" in out
    assert "fin[0] (node 21): MISMATCH" in out and "fin[1] (node 22): MISMATCH" in out
    rc = main(["servo-check", "--can", "virtual:sc_ok", "--servo", "21:0,22:1",
               "--with-mock", "--dwell", "0.4"])  # fmt: skip
    assert rc == 0
    assert "servo-check: all servos follow (2 of 2)" in capsys.readouterr().out

"""Loopback servo nodes in one process, the simulator's servo link in another.

python-can's ``udp_multicast`` bus crosses processes; it runs here only inside a network
namespace this test makes, with loopback alone (never on the host's network).
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.hil_helpers import CONFIGS, ROOT, make_multicast_netns

CANARDS = str(CONFIGS / "canard-controlled.toml")
GROUP = "udp_multicast:239.74.163.2"


@pytest.fixture
def netns():
    name, why = make_multicast_netns()
    if name is None:
        pytest.skip(f"cannot make a network namespace here: {why}")
    try:
        yield ("ip", "netns", "exec", name, sys.executable, "-m", "hil")
    finally:
        subprocess.run(["ip", "netns", "del", name], check=False)


def test_servo_check_across_processes_with_mock_servos(netns):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    mock = subprocess.Popen(
        [*netns, "mock-servos", "--can", GROUP, "--config", CANARDS, "--duration", "60"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        check = subprocess.run(
            [*netns, "servo-check", "--can", GROUP, "--config", CANARDS],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    finally:
        mock.kill()
        mock.communicate(timeout=10)
    assert check.returncode == 0, check.stderr
    out = check.stdout
    # every canard is moved to +5, -5 and 0 deg in turn and follows
    assert "all servos follow" in out
    for node in ("21:0", "22:1", "23:2", "24:3"):
        assert out.count(node) == 3, out
    # our own NodeStatus and ArrayCommand come back on a multicast bus: not a collision
    assert "node-id-collision" not in out + check.stderr

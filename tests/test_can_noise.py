"""python-can's own log noise stays out of the user's way; our buses are shut down.

python-can warns "X was not properly shut down" when a bus object is collected unshut,
which also happens to a bus whose constructor failed half-way (it was never ours to
shut); and its PCAN module warns at import about an optional package. Both are dropped;
a bus that our code opened and forgot still warns.
"""

from __future__ import annotations

import gc
import logging
import subprocess
import sys

import can
import pytest

from links.can.bus import open_bus
from links.errors import UserError
from tests.hil_helpers import ROOT


class HalfBuiltBus(can.BusABC):
    """A python-can backend that fails after ``BusABC.__init__`` (as udp_multicast does
    when no multicast route is up)."""

    def __init__(self, channel, **kwargs) -> None:
        super().__init__(channel, **kwargs)
        raise can.CanInitializationError("could not connect to a multicast IP network")

    def send(self, msg, timeout=None) -> None:  # pragma: no cover - never constructed
        raise NotImplementedError


@pytest.fixture
def half_built_backend(monkeypatch):
    # registered as a third-party backend would be (python-can's entry-point table)
    monkeypatch.setitem(can.interfaces.BACKENDS, "halfbuilt", (__name__, "HalfBuiltBus"))
    monkeypatch.setattr(can.util, "VALID_INTERFACES", can.util.VALID_INTERFACES | {"halfbuilt"})


def test_a_bus_that_failed_to_open_is_a_user_error_without_the_shutdown_warning(
    half_built_backend, caplog
):
    caplog.set_level(logging.WARNING)
    with pytest.raises(UserError, match="could not connect to a multicast IP network"):
        open_bus("halfbuilt", "239.74.163.2")
    gc.collect()
    assert not [r for r in caplog.records if "not properly shut down" in r.getMessage()]


def test_a_bus_we_open_and_forget_still_warns(caplog):
    caplog.set_level(logging.WARNING)
    bus = open_bus("virtual", "rocket-hil-test-forgotten")
    del bus
    gc.collect()
    assert any("not properly shut down" in r.getMessage() for r in caplog.records)


def test_pcan_import_warning_is_dropped():
    # a fresh process: python-can's PCAN module logs its warning once, at import
    code = "import logging, links.can.bus, can.interfaces.pcan; print('imported')"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0 and "imported" in out.stdout, out.stderr
    assert "uptime" not in out.stderr, out.stderr

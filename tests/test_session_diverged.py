"""A flight the physics loses ends the run with its logs and a summary, not a traceback."""

import io
import json
import math

from hil.config import load_rocket
from hil.runs.run_folder import read_state
from hil.session.session import Session, SessionOptions, open_run_log
from links.mavlink.link import MavlinkLink
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import MockPeer, rocket_copy

BLOW_UP_TICK = 300


class BlowUp:
    """A stage before the physics that makes the velocity NaN at one tick, as a numeric
    blow-up of the integration would."""

    name = "blow up"

    def __init__(self, session):
        self.session = session

    def run(self, tick) -> None:
        if self.session.ticks == BLOW_UP_TICK:
            self.session.sim.s[3] = math.nan


def test_a_diverged_flight_ends_the_run_with_a_summary(tmp_path):
    rocket = load_rocket(rocket_copy(tmp_path, "model-subsonic.toml"))
    opts = SessionOptions(log_dir=str(tmp_path / "runs"), status=False, clock="lockstep")
    log = open_run_log(rocket, opts)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    peer = MockPeer(link.conn.local_port, MockFcConfig(arm_after_s=0.0))
    out = io.StringIO()
    try:
        assert link.wait_for_peer(5.0)
        session = Session(rocket, link, opts, out=out, log=log)
        session.stages.insert_before("physics", BlowUp(session))
        summary = session.run()
    finally:
        peer.close()
    assert summary["ended"].startswith("diverged: the flight diverged at t = ")
    assert "t = 0.300 s" in summary["ended"]  # tick 300 at 1 kHz, launched at tick 0
    run = log.dir
    on_disk = json.loads((run / "summary.json").read_text())
    assert on_disk["ended"] == summary["ended"]
    _cols, rows = read_state(run)
    # every tick before the blow-up was logged, and no NaN reached the state log
    assert len(rows) == BLOW_UP_TICK
    assert all(math.isfinite(x) for row in rows for x in row)
    assert "the run ends here" in out.getvalue()

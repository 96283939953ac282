"""A chute the flight computer deploys: the simulator's own trigger is only a fallback,
held ``fallback_delay_s`` longer, so it fires only when the flight computer has not; the
summary says which one deployed it, and replays stay exact."""

import pytest

from hil.config import load_rocket
from hil.config.flight_setup import fallback_holds
from hil.replays.replay import load_run, replay
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import events, fly_session, rocket_copy

# the subsonic model rocket, its drogue at apogee + 0.5 s and mapped to FC channel 8
DROGUE_AT_APOGEE = (('trigger = "burnout"\ndelay = 3.0', 'trigger = "apogee"\ndelay = 0.5'),)
FC_DROGUE = "\n[events.drogue]\nchannel = 8\n"


def _rocket(tmp_path, extra: str = ""):
    return rocket_copy(
        tmp_path, "model-subsonic.toml", append=FC_DROGUE + extra, replace=DROGUE_AT_APOGEE
    )


def _deploy(run):
    return next(e for e in events(run) if e["event"] == "drogue_deploy")


def test_fallback_delay_defaults_to_several_seconds_and_is_read(tmp_path):
    assert fallback_holds(load_rocket(_rocket(tmp_path))) == {"drogue": 5.0}
    other = tmp_path / "b"
    other.mkdir()
    assert fallback_holds(load_rocket(_rocket(other, "fallback_delay_s = 2.5\n"))) == {
        "drogue": 2.5
    }


@pytest.mark.parametrize("fc_fires", [True, False])
def test_fallback_waits_for_the_flight_computer(tmp_path, fc_fires):
    cfg = MockFcConfig(arm_after_s=0.0, drogue_channel=8 if fc_fires else None)
    summary, run = fly_session(
        _rocket(tmp_path), tmp_path / "runs", cfg, clock="lockstep", duration_s=14.0
    )
    t_apogee = summary["t_apogee_s"]
    t_drogue = summary["chutes_deployed_s"]["drogue"]
    dt = 1e-3  # the session's 1000 Hz tick: the timer fires on the first tick at or after
    if fc_fires:
        # the FC sees apogee about 1 s after it (baro 5 m below its peak): later than the
        # simulator's own apogee + 0.5 s, which therefore must not have fired first
        assert summary["chutes_fired_by"] == {"drogue": "flight computer"}
        assert t_drogue > t_apogee + 0.5
        assert "flight computer" in _deploy(run)["detail"]
    else:
        # no command: the fallback, at apogee + delay 0.5 + hold 5.0
        assert summary["chutes_fired_by"] == {"drogue": "fallback"}
        assert t_apogee + 5.5 <= t_drogue < t_apogee + 5.5 + dt + 1e-9
        assert "fallback" in _deploy(run)["detail"]
    # the fallback is in flight time: the replay is exact either way
    assert replay(load_run(run)).identical

"""``mock-fc --config ROCKET``: the fin map and event channels read from the rocket file,
explicit flags overriding them, and a run where the FC so configured fires the drogue."""

import argparse
import io
import math

import pytest

from hil.commands import mock_fc as cmd
from hil.config import load_rocket
from hil.errors import UserError
from hil.session.session import Session, SessionOptions, open_run_log
from links.mavlink.link import MavlinkLink
from links.mocks.fc_mixer import FinChannel
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import CONFIGS, cli, events, rocket_copy

CANARD = CONFIGS / "canard-controlled.toml"

# a second mapped set: the flap tail (4 fins at 45 deg) with alternating signs, and a main
TAIL_MAP = """
[[actuators.surface]]
fins = "tail"
mix = "direct"
channels = [4, 5, 6, 7]
signs = [1, -1, 1, -1]

[events.main]
channel = 9
"""


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    cmd.add_arguments(p)
    return p.parse_args(["tcp:127.0.0.1:4560", *argv])


def _same_fins(got, want) -> bool:
    return len(got) == len(want) and all(
        g.channel == w.channel
        and math.isclose(g.azimuth_rad, w.azimuth_rad, abs_tol=1e-12)
        and g.sign == w.sign
        for g, w in zip(got, want, strict=True)
    )


def test_canard_file_map_channels_azimuths_placement_and_drogue():
    m = cmd.fc_map_from_rocket(load_rocket(CANARD))
    # [[actuators.surface]] canards: channels 0..3, signs 1; 4 fins at roll_offset 0 deg
    # sit at 0, 90, 180, 270 deg. The canards span stations 0.42..0.48 m (position plus
    # root chord 0.06) while the dry CG is at 0.78 m with the motor further aft (1.38 m),
    # so their CP is ahead of the CG: canard
    want = [FinChannel(k, k * math.pi / 2, 1.0) for k in range(4)]
    assert len(m.surfaces) == 1
    fins, placement = m.surfaces[0]
    assert _same_fins(fins, want) and placement == "canard"
    assert m.moment_channels is None
    assert m.drogue_channel == 8  # [events.drogue] channel = 8
    assert m.main_channel is None and m.main_alt_m is None  # no [events.main]


def test_second_set_is_tail_with_signs_offset_and_main_height(tmp_path):
    m = cmd.fc_map_from_rocket(load_rocket(rocket_copy(tmp_path, CANARD.name, TAIL_MAP)))
    fins, placement = m.surfaces[1]
    # the tail set at station 1.46 m, aft of any CG inside the 1.62 m body: tail. Its
    # 4 fins start at roll_offset 45 deg: 45, 135, 225, 315 deg with the file's signs
    want = [FinChannel(4 + k, math.radians(45 + 90 * k), (1.0, -1.0)[k % 2]) for k in range(4)]
    assert placement == "tail" and _same_fins(fins, want)
    # [events.main] channel 9; its height from [recovery.main] altitude = 300
    assert m.main_channel == 9 and m.main_alt_m == 300.0


def test_cli_mapping_from_config_and_explicit_flags_override(tmp_path):
    path = str(rocket_copy(tmp_path, CANARD.name, TAIL_MAP))
    got = cmd._mapping(_args("--config", path))
    assert got["placement"] == "canard" and [f.channel for f in got["fins"]] == [0, 1, 2, 3]
    assert [p for _, p in got["extra_surfaces"]] == ["tail"]
    assert (got["drogue_channel"], got["main_channel"], got["main_alt_m"]) == (8, 9, 300.0)
    over = cmd._mapping(
        _args("--config", path, "--fins", "2:0:-1", "--no-canard", "--drogue-channel", "11")
    )
    assert _same_fins(over["fins"], [FinChannel(2, 0.0, -1.0)])
    assert over["placement"] == "tail" and over["extra_surfaces"] == ()
    assert over["drogue_channel"] == 11 and over["main_channel"] == 9
    # without --config: a tail, the drogue on channel 8 (canard-controlled.toml's and
    # fc-check's built-in flight's), and main channel still needs its height
    plain = cmd._mapping(_args())
    assert plain["placement"] == "tail" and plain["drogue_channel"] == 8
    assert cmd._mapping(_args("--no-drogue"))["drogue_channel"] is None
    assert cmd._mapping(_args("--config", path, "--no-drogue"))["drogue_channel"] is None
    with pytest.raises(UserError, match="--main-alt"):
        cmd._mapping(_args("--main-channel", "9"))


def test_a_rocket_file_without_a_drogue_channel_gets_none():
    # model-subsonic.toml has no [events]: --config takes its map, default channel 8 or not
    got = cmd._mapping(_args("--config", str(CONFIGS / "model-subsonic.toml")))
    assert got["drogue_channel"] is None and got["main_channel"] is None


def test_bare_defaults_arm_at_once_and_stream_telemetry_each_with_its_off_switch():
    a = _args()
    assert a.arm_after == 0.0 and not a.no_arm and not a.no_drogue
    assert a.telemetry_hz == 20.0
    assert _args("--no-arm").no_arm and _args("--telemetry-hz", "0").telemetry_hz == 0.0
    for clash in (("--no-arm", "--arm-after", "1"), ("--no-drogue", "--drogue-channel", "3")):
        with pytest.raises(SystemExit):  # argparse: not allowed with each other
            _args(*clash)


def test_default_gains_roll_only():
    cfg = MockFcConfig()
    assert (cfg.kp, cfg.kq, cfg.kr) == (0.05, 0.0, 0.0)
    a = _args()
    assert (a.kp, a.kq, a.kr) == (0.05, 0.0, 0.0)


def test_run_against_mock_fc_config_process_fires_the_drogue(tmp_path):
    # the simulator's own drogue timer pushed out to 60 s: only the FC can deploy it, on
    # the channel it read from the file ([events.drogue] channel = 8)
    path = rocket_copy(
        tmp_path,
        CANARD.name,
        replace=(("cd_area = 0.15\ndelay = 0.5", "cd_area = 0.15\ndelay = 60.0"),),
    )
    rocket = load_rocket(path)
    opts = SessionOptions(
        clock="lockstep",
        duration_s=24.0,
        launch_on="arm",
        log_dir=str(tmp_path / "runs"),
        status=False,
    )
    log = open_run_log(rocket, opts)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    proc = cli(
        "mock-fc",
        f"tcp:127.0.0.1:{link.conn.local_port}",
        "--config",
        str(path),
        "--arm-after",
        "1",
        "--duration",
        "120",
    )
    try:
        assert link.wait_for_peer(20.0)
        summary = Session(rocket, link, opts, out=io.StringIO(), log=log).run()
    finally:
        proc.terminate()
        out, _err = proc.communicate(timeout=10)
    assert "canard fins 0:0,1:90,2:180,3:270" in out and "drogue channel 8" in out
    assert summary["ended"] == "completed"
    ev = events(log.dir)
    names = [e["event"] for e in ev]
    fired = [e for e in ev if e["event"] == "fc_event" and e["what"] == "drogue"]
    assert len(fired) == 1 and fired[0]["how"] == "channel"
    assert names.index("drogue_deploy") > names.index("fc_event")
    # the FC confirms apogee once the baro altitude is 5 m below its peak, about
    # sqrt(2 * 5 / g) = 1.0 s after the true apogee (plus baro noise and rate)
    assert 0.5 < summary["fc_drogue_minus_apogee_s"] < 2.0

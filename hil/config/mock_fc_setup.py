"""The loopback flight computer's configuration, built in one place for the ``mock-fc``
command, missions (their ``[fc]`` table) and ``replay --with-mock-fc`` (from the rocket)."""

from __future__ import annotations

import math
from dataclasses import replace

from hil.config import RocketFile
from links.mocks.fc_mixer import FinChannel
from links.mocks.fc_staging import StagingConfig
from links.mocks.mock_fc import MockFcConfig


def mock_fc_config(settings, **mapping) -> MockFcConfig:
    """The config from ``settings`` with ``kp``, ``kq``, ``kr``, ``lockstep`` and
    ``arm_after`` (the mock-fc options or a mission's [fc] table) and the fin ``mapping``
    (MockFcConfig fields: fins, placement, channels)."""
    return MockFcConfig(
        **mapping,
        kp=settings.kp,
        kq=settings.kq,
        kr=settings.kr,
        lockstep=settings.lockstep,
        arm_after_s=settings.arm_after,
    )


def mock_fc_for_rocket(rocket: RocketFile, x_cg0: float) -> MockFcConfig:
    """The default gains, armed at once, mixing the rocket's first directly driven fin set
    (canard or tail by where its CP sits against the CG ``x_cg0``), firing its drogue."""
    from dynamics.aero.fins import fin_geometry

    cfg = MockFcConfig(arm_after_s=0.0)
    sets = {f.name: f for f in rocket.airframe.fins}
    for surf in rocket.hil.surfaces:
        if surf.mix == "direct" and surf.channels:
            fins = sets[surf.fins]
            az0 = math.radians(fins.roll_offset_deg)
            cfg.fins = [
                FinChannel(ch, az0 + 2.0 * math.pi * k / len(surf.channels))
                for k, ch in enumerate(surf.channels)
            ]
            cfg.placement = "canard" if fin_geometry(fins).x_cp < x_cg0 else "tail"
            break
    for ev in rocket.hil.events:
        if ev.name == "drogue" and ev.channel >= 0:
            cfg.drogue_channel = ev.channel
    cfg.staging = staging_for_rocket(rocket)
    return cfg


def staging_for_rocket(rocket: RocketFile, **overrides) -> StagingConfig | None:
    """How the loopback FC stages a staged rocket (None for one stage): the channels of
    its [events.separation] and [events.ignition] (-1 where an event is not on a
    channel), the bottom stage's separation delay and the next stage's ignition delay
    (it stages the bottom pair only); ``overrides``: StagingConfig fields given (None:
    keep)."""
    if not rocket.stages:
        return None
    ch = {e.name: e.channel for e in rocket.hil.events}
    cfg = StagingConfig(
        separation_channel=ch.get("separation", -1),
        ignition_channel=ch.get("ignition", -1),
        separation_delay_s=rocket.stages[-1].separation_delay,
        ignition_delay_s=rocket.stages[-2].ignition_delay,
    )
    return replace(cfg, **{k: v for k, v in overrides.items() if v is not None})

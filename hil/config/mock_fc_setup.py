"""The loopback flight computer's configuration, built in one place for the ``mock-fc``
command, missions (their ``[fc]`` table) and ``replay --with-mock-fc`` (from the rocket)."""

from __future__ import annotations

import math

from hil.config import RocketFile
from links.mocks.fc_mixer import FinChannel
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
    return cfg

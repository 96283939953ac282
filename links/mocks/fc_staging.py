"""The loopback flight computer's staging: burnout, separation, a tilt check, ignition.

From its own sensors only: the axial specific force (the accelerometer's body x, +g at
rest on the pad) marks boost once it has been above ``boost_accel_mps2`` and the
booster's burnout when it then stays below ``burnout_accel_mps2`` for ``samples``
samples in a row; ``separation_delay_s`` later it drives the separation channel,
``ignition_delay_s`` after that it checks its attitude estimate's tilt from vertical
(and that it is armed) and drives the ignition channel, or inhibits the ignition. Each
decision is said in a STATUSTEXT (50 characters at most, MAVLink's). ``light_check_s``
after an ignition command it looks for the sustainer's thrust (the axial specific force
above ``boost_accel_mps2``) and says whether the motor lit.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StagingConfig:
    """What the mock's staging does (channels -1: that event is not driven)."""

    separation_channel: int = -1
    ignition_channel: int = -1
    boost_accel_mps2: float = 20.0  # about 2 g: the booster is burning
    burnout_accel_mps2: float = 5.0  # under half a g after boost: burnt out
    samples: int = 3  # IMU samples in a row under the burnout threshold
    separation_delay_s: float = 0.3  # after the burnout it detects
    ignition_delay_s: float = 1.0  # after its separation command
    max_tilt_deg: float = 20.0  # tilt from vertical past which it inhibits the ignition
    light_check_s: float = 0.5  # after the ignition command: thrust seen, or "did not light"


class StagingLogic:
    """One flight's staging decisions; ``update`` once per IMU sample returns the
    STATUSTEXTs (text, severity name) it decided to send now."""

    def __init__(self, cfg: StagingConfig) -> None:
        self.cfg = cfg
        self.state = "pad"  # pad | boost | coast | separated | ignited | inhibited | done
        self._below = 0
        self.t_burnout: float | None = None
        self.t_separation: float | None = None
        self.t_ignition: float | None = None
        self.separation_out = False
        self.ignition_out = False
        self.lit: bool | None = None

    def update(self, t: float, ax: float, tilt_deg: float, armed: bool) -> list[tuple[str, str]]:
        """Advance with one IMU sample at ``t`` s: axial specific force ``ax`` m/s^2, the
        estimate's tilt from vertical in deg; the messages to send."""
        cfg, out = self.cfg, []
        if self.state == "pad" and ax > cfg.boost_accel_mps2:
            self.state = "boost"
        elif self.state == "boost":
            self._below = self._below + 1 if ax < cfg.burnout_accel_mps2 else 0
            if self._below >= cfg.samples:
                self.state = "coast"
                self.t_burnout = t
                out.append((f"booster burnout at {t:.2f} s", "NOTICE"))
        if self.state == "coast" and t >= self.t_burnout + cfg.separation_delay_s:
            self.state = "separated"
            self.t_separation = t
            self.separation_out = cfg.separation_channel >= 0
            out.append((f"separation commanded at {t:.2f} s", "NOTICE"))
        if self.state == "separated" and t >= self.t_separation + cfg.ignition_delay_s:
            if not armed:
                self.state = "inhibited"
                out.append(("ignition INHIBITED: not armed", "WARNING"))
            elif tilt_deg > cfg.max_tilt_deg:
                self.state = "inhibited"
                out.append(
                    (
                        f"ignition INHIBITED: tilt {tilt_deg:.1f} deg > {cfg.max_tilt_deg:g}",
                        "WARNING",
                    )
                )
            else:
                self.state = "ignited"
                self.t_ignition = t
                self.ignition_out = cfg.ignition_channel >= 0
                out.append(
                    (
                        f"sustainer ignition: tilt {tilt_deg:.1f} deg <= {cfg.max_tilt_deg:g}",
                        "NOTICE",
                    )
                )
        if self.state == "ignited":
            if ax > cfg.boost_accel_mps2:
                self.state, self.lit = "done", True
                out.append(("sustainer lit", "INFO"))
            elif t >= self.t_ignition + cfg.light_check_s:
                self.state, self.lit = "done", False
                out.append(
                    (
                        f"sustainer did not light: no thrust {cfg.light_check_s:g} s",
                        "CRITICAL",
                    )
                )
        return out

    def drive(self, controls: list[float]) -> None:
        """Hold the fired channels at 1 (as the chute channels are held)."""
        if self.separation_out:
            controls[self.cfg.separation_channel] = 1.0
        if self.ignition_out:
            controls[self.cfg.ignition_channel] = 1.0

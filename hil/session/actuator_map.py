"""From HIL_ACTUATOR_CONTROLS to fin and TVC commands, and flight-computer events.

Mix contract, whatever the layout or roll offset: a positive roll command gives a
positive (right-hand about body +x) rolling moment, a positive pitch command a nose-up
moment, a positive yaw command a nose-right moment. A fin's deflection is positive when
its own normal force acts toward positive roll; fin k at azimuth phi_k has its normal
n_k = (0, -sin phi_k, cos phi_k), so for a set aft of the CG (s = +1; s = -1 ahead of it)
delta_k = max_deflection (roll + s (pitch cos phi_k + yaw sin phi_k)).
Commands are clamped to [-1, 1] (counted); a non-finite command (NaN, +-inf) is counted
and taken as 0: nothing non-finite reaches the physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dynamics.aero.fins import fin_geometry
from dynamics.rocket import Airframe
from hil.config.hil_sections import FcEventMap, HilSpec


@dataclass
class MapStats:
    """Rejected command values: ``nan`` and ``inf`` (taken as 0), ``clamped`` (to +-1)."""

    nan: int = 0
    inf: int = 0
    clamped: int = 0
    by_channel_nan: dict[int, int] = field(default_factory=dict)
    by_channel_nonfinite: dict[int, int] = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The summary's ``actuator_map`` table (channel keys as strings)."""
        return {
            "nan": self.nan,
            "inf": self.inf,
            "clamped": self.clamped,
            "nonfinite_by_channel": {
                str(k): v for k, v in sorted(self.by_channel_nonfinite.items())
            },
        }


class ActuatorMap:
    """Channels -> the flat per-fin deflection tuple (rad) and TVC angles (rad)."""

    def __init__(self, spec: HilSpec, airframe: Airframe, x_cg: float) -> None:
        self.spec = spec
        self.stats = MapStats()
        self.n_fins = sum(f.count for f in airframe.fins)
        self._plan = []  # (surface, first index, fin count, s, azimuths)
        # per mapped set: (fin azimuths in rad, s = +1 aft of the CG (a tail), -1 canards)
        self.layout: dict[str, tuple[tuple[float, ...], float]] = {}
        start = 0
        fins_by_name = {}
        for fins in airframe.fins:
            fins_by_name[fins.name] = (start, fins)
            start += fins.count
        for surf in spec.surfaces:
            first, fins = fins_by_name[surf.fins]
            geom = fin_geometry(fins)
            s = 1.0 if geom.x_cp > x_cg else -1.0
            self.layout[surf.fins] = (geom.azimuths, s)
            self._plan.append((surf, first, fins.count, s, geom.azimuths))
        self.neutral = tuple(0.0 for _ in range(self.n_fins))

    def _cmd(self, controls: tuple[float, ...], ch: int) -> float:
        if ch < 0 or ch >= len(controls):
            return 0.0
        v = controls[ch]
        if not math.isfinite(v):
            st = self.stats
            if v != v:
                st.nan += 1
                st.by_channel_nan[ch] = st.by_channel_nan.get(ch, 0) + 1
            else:
                st.inf += 1
            st.by_channel_nonfinite[ch] = st.by_channel_nonfinite.get(ch, 0) + 1
            return 0.0
        if v > 1.0 or v < -1.0:
            self.stats.clamped += 1
            return 1.0 if v > 1.0 else -1.0
        return v

    def fins(self, controls: tuple[float, ...]) -> tuple[float, ...]:
        """Per-fin deflection commands (rad) for the whole rocket (fixed fins 0)."""
        out = list(self.neutral)
        for surf, first, n, s, az in self._plan:
            full = math.radians(surf.max_deflection_deg)
            if surf.mix == "direct":
                for k in range(n):
                    c = self._cmd(controls, surf.channels[k])
                    out[first + k] = surf.signs[k] * c * full + math.radians(surf.trims_deg[k])
            else:
                roll = self._cmd(controls, surf.roll)
                pitch = self._cmd(controls, surf.pitch)
                yaw = self._cmd(controls, surf.yaw)
                for k in range(n):
                    u = roll + s * (pitch * math.cos(az[k]) + yaw * math.sin(az[k]))
                    u = max(-1.0, min(1.0, u))
                    out[first + k] = u * full
        return tuple(out)

    def tvc(self, controls: tuple[float, ...]) -> tuple[float, float]:
        """Thrust-vector (pitch, yaw) angles in rad from the controls."""
        t = self.spec.tvc
        if t is None:
            return (0.0, 0.0)
        full = math.radians(t.max_deg)
        return (self._cmd(controls, t.pitch) * full, self._cmd(controls, t.yaw) * full)


class EventWatch:
    """Flight-computer events from channels crossing a threshold, or from commands.

    Values from the flight computer are untrusted: a non-finite channel value never fires
    an event; a command whose deciding parameters are not finite is ``rejected`` (counted,
    never raises). A DO_SET_SERVO servo number must be that integer exactly (9.0, not 9.7).
    """

    MAV_CMD_DO_SET_SERVO = 183
    MAV_CMD_DO_PARACHUTE = 208
    PARACHUTE_RELEASE = 2

    def __init__(self, events: tuple[FcEventMap, ...]) -> None:
        self.events = events
        self.fired: dict[str, float] = {}
        self.rejected = 0  # commands with a non-finite servo number, PWM or parachute action

    def channels(self, t: float, controls: tuple[float, ...]) -> list[str]:
        """The events whose channel crossed its threshold at session time ``t``."""
        out = []
        for ev in self.events:
            if ev.name in self.fired or ev.channel < 0 or ev.channel >= len(controls):
                continue
            v = controls[ev.channel]
            if math.isfinite(v) and v >= ev.threshold:
                self.fired[ev.name] = t
                out.append(ev.name)
        return out

    def command(self, t: float, command: int, params: tuple[float, ...]) -> list[str]:
        """Events fired by one COMMAND_LONG (``params``: its param1..param7)."""
        out = []
        if command not in (self.MAV_CMD_DO_SET_SERVO, self.MAV_CMD_DO_PARACHUTE):
            return out
        p = [_finite_or_none(x) for x in tuple(params[:2]) + (None,) * (2 - len(params[:2]))]
        if p[0] is None or (command == self.MAV_CMD_DO_SET_SERVO and p[1] is None):
            self.rejected += 1
            return out
        for ev in self.events:
            if ev.name in self.fired or not ev.command:
                continue
            if ev.command == "parachute":
                hit = command == self.MAV_CMD_DO_PARACHUTE and p[0] == self.PARACHUTE_RELEASE
            else:
                servo = int(ev.command[6:])
                hit = (
                    command == self.MAV_CMD_DO_SET_SERVO
                    and p[0] == servo
                    and p[1] >= ev.pwm_threshold
                )
            if hit:
                self.fired[ev.name] = t
                out.append(ev.name)
        return out


def _finite_or_none(x) -> float | None:
    """``x`` as a finite float, else None (NaN, inf, not a number at all)."""
    try:
        v = float(x)
    except (TypeError, ValueError, OverflowError):
        return None
    return v if math.isfinite(v) else None

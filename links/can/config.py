"""The rocket file's ``[can]`` table and its ``[[can.servos]]`` as frozen data.

Servo mapping (one fin): the servo-side angle is
``servo = sign * scale * deflection + trim``, clipped to the servo travel
``[min_deg, max_deg]``; a measured servo angle maps back with the inverse. With
``command_type = "unitless"`` the value on the wire is ``servo / max_deflection_deg``
clipped to [-1, 1]. A fin's deflection is positive when the fin's own normal force acts
toward positive roll (right-hand about body +x).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from links.errors import ConfigError, UserError

MODES = ("sim-drives", "fc-drives", "simulated")
COMMAND_TYPES = ("position", "unitless")
FAULT_POLICIES = ("hold-last", "model", "abort")

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class CanServo:
    """One CAN-driven fin: which fin, which node and actuator, and the servo-side mapping."""

    fins: str
    index: int
    node_id: int
    actuator_id: int
    sign: int = 1
    trim_deg: float = 0.0
    scale: float = 1.0
    min_deg: float = -20.0
    max_deg: float = 20.0
    max_deflection_deg: float = 20.0  # full scale of a UNITLESS command

    @property
    def name(self) -> str:
        """``fins[index]`` as shown in health events."""
        return f"{self.fins}[{self.index}]"

    def servo_angle(self, deflection: float) -> float:
        """Servo-side angle (rad) for a fin deflection (rad), within the travel limits."""
        a = self.sign * self.scale * deflection + self.trim_deg * _DEG
        lo = self.min_deg * _DEG
        hi = self.max_deg * _DEG
        return lo if a < lo else (hi if a > hi else a)

    def deflection(self, servo_angle: float) -> float:
        """Fin deflection (rad) for a servo-side angle (rad): sign, scale and trim undone."""
        return (servo_angle - self.trim_deg * _DEG) / (self.sign * self.scale)


@dataclass(frozen=True)
class CanConfig:
    """The ``[can]`` table. Keys after ``on_fault`` are extensions with defaults.

    ``priority`` is the ArrayCommand transfer priority (0 highest .. 31). ``ramp_rate_deg_s``
    slews commands from the measured position when the servos are first enabled.
    ``tracking_error_deg`` for ``tracking_timeout_s`` flags a servo that does not follow
    (stuck, slow, wrong sign); ``noise_deg`` is the median second difference of successive
    Status positions above which feedback is called noisy (0: off); ``node_offline_s`` is how long a
    node may be silent (DroneCAN: 3 s). A measured position more than
    ``feedback_margin_deg`` outside a servo's travel ``[min_deg, max_deg]`` is refused.
    ``options`` are extra python-can bus keyword arguments as (name, value) pairs.
    """

    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int = 1_000_000
    node_id: int = 100
    mode: str = "sim-drives"
    command_rate_hz: float = 100.0
    command_type: str = "position"
    feedback_timeout_s: float = 0.1
    on_fault: str = "hold-last"
    servos: tuple[CanServo, ...] = ()
    priority: int = 6
    ramp_rate_deg_s: float = 30.0
    tracking_error_deg: float = 3.0
    tracking_timeout_s: float = 0.3
    noise_deg: float = 0.5
    node_offline_s: float = 3.0
    node_status_rate_hz: float = 1.0
    feedback_margin_deg: float = 2.0
    options: tuple[tuple[str, object], ...] = ()

    @property
    def url(self) -> str:
        """The bus as INTERFACE:CHANNEL."""
        return f"{self.interface}:{self.channel}"

    def with_url(self, url: str) -> CanConfig:
        """This config on another bus (``--can INTERFACE:CHANNEL`` overrides the file)."""
        interface, sep, channel = url.partition(":")
        if not sep or not interface or not channel:
            raise UserError(f"--can {url!r}: expected INTERFACE:CHANNEL, e.g. socketcan:can0")
        return dataclasses.replace(self, interface=interface, channel=channel)


def validate_can_config(cfg: CanConfig, file: str = "<can>") -> None:
    """Raise ConfigError naming the ``can.*`` key of the first bad value in ``cfg``."""
    if cfg.mode not in MODES:
        raise ConfigError(file, "can.mode", "unknown mode", cfg.mode, " | ".join(MODES))
    if cfg.command_type not in COMMAND_TYPES:
        raise ConfigError(
            file, "can.command_type", "unknown type", cfg.command_type, " | ".join(COMMAND_TYPES)
        )
    if cfg.on_fault not in FAULT_POLICIES:
        raise ConfigError(
            file, "can.on_fault", "unknown policy", cfg.on_fault, " | ".join(FAULT_POLICIES)
        )
    if not 1 <= cfg.node_id <= 127:
        raise ConfigError(file, "can.node_id", "out of range", cfg.node_id, "1..127")
    if not 0 <= cfg.priority <= 31:
        raise ConfigError(file, "can.priority", "out of range", cfg.priority, "0..31")
    positive = ("command_rate_hz", "feedback_timeout_s", "ramp_rate_deg_s", "tracking_error_deg")
    for key in positive + ("tracking_timeout_s", "node_offline_s"):
        v = getattr(cfg, key)
        if not (isinstance(v, int | float) and v > 0.0 and math.isfinite(v)):
            raise ConfigError(file, f"can.{key}", "must be a positive number", v, "> 0")
    if not (math.isfinite(cfg.feedback_margin_deg) and 0.0 <= cfg.feedback_margin_deg <= 90.0):
        raise ConfigError(
            file, "can.feedback_margin_deg", "out of range", cfg.feedback_margin_deg, "0..90"
        )
    if not cfg.noise_deg >= 0.0:
        raise ConfigError(file, "can.noise_deg", "must not be negative", cfg.noise_deg, ">= 0")
    if cfg.command_rate_hz > 1000.0:
        raise ConfigError(
            file, "can.command_rate_hz", "above the bus capacity", cfg.command_rate_hz, "<= 1000"
        )
    if cfg.mode != "simulated" and not cfg.servos:
        raise ConfigError(
            file, "can.servos", "no servos for a CAN mode", None, "[[can.servos]] entries"
        )
    seen_act: dict[int, int] = {}
    seen_fin: dict[tuple[str, int], int] = {}
    for i, s in enumerate(cfg.servos):
        key = f"can.servos[{i}]"
        if not 1 <= s.node_id <= 127 or s.node_id == cfg.node_id:
            raise ConfigError(
                file, f"{key}.node_id", "out of range or ours", s.node_id, "1..127, not can.node_id"
            )
        if not 0 <= s.actuator_id <= 255:
            raise ConfigError(file, f"{key}.actuator_id", "out of range", s.actuator_id, "0..255")
        # ArrayCommand is a broadcast: two servos with one actuator_id would move together
        if s.actuator_id in seen_act:
            raise ConfigError(
                file,
                f"{key}.actuator_id",
                f"already used by can.servos[{seen_act[s.actuator_id]}]",
                s.actuator_id,
                "a unique actuator_id per servo",
            )
        seen_act[s.actuator_id] = i
        if (s.fins, s.index) in seen_fin:
            raise ConfigError(
                file,
                f"{key}",
                f"fin {s.name} already driven by can.servos[{seen_fin[(s.fins, s.index)]}]",
            )
        seen_fin[(s.fins, s.index)] = i
        if s.sign not in (1, -1):
            raise ConfigError(file, f"{key}.sign", "must be 1 or -1", s.sign)
        if not s.scale > 0.0:
            raise ConfigError(file, f"{key}.scale", "must be positive", s.scale, "> 0")
        if not s.min_deg < s.max_deg:
            raise ConfigError(
                file, f"{key}.min_deg", "must be below max_deg", (s.min_deg, s.max_deg)
            )
        if not s.min_deg <= s.trim_deg <= s.max_deg:
            raise ConfigError(file, f"{key}.trim_deg", "outside the travel limits", s.trim_deg)
        if not s.max_deflection_deg > 0.0:
            raise ConfigError(
                file, f"{key}.max_deflection_deg", "must be positive", s.max_deflection_deg, "> 0"
            )


def parse_servo_list(text: str, fins: str = "fin") -> tuple[CanServo, ...]:
    """``NODE:ACT[:SIGN],...`` from the command line as servos ``fins[0]``, ``fins[1]``, ..."""
    out = []
    for k, item in enumerate(p for p in text.split(",") if p.strip()):
        parts = item.strip().split(":")
        try:
            if len(parts) not in (2, 3):
                raise ValueError
            node, act = int(parts[0]), int(parts[1])
            sign = int(parts[2]) if len(parts) == 3 else 1
        except ValueError:
            raise UserError(
                f"--servo {item.strip()!r}: expected NODE:ACT or NODE:ACT:SIGN"
            ) from None
        if not 1 <= node <= 127 or not 0 <= act <= 255 or sign not in (1, -1):
            raise UserError(f"--servo {item.strip()!r}: node 1..127, actuator 0..255, sign 1 or -1")
        out.append(CanServo(fins, k, node, act, sign))
    if not out:
        raise UserError("--servo: no servos given (NODE:ACT[:SIGN],...)")
    return tuple(out)

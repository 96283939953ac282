"""Rocket-file tables for the HIL loop: [actuators], [events], [sensors], [hil]."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dynamics.rocket import Airframe
from dynamics.sensors import BaroConfig, GpsConfig, ImuConfig, MagConfig, PitotConfig
from hil.config.dataclass_table import from_table
from hil.config.reader import Table

MIXES = ("direct", "x", "plus", "tri")
EVENT_NAMES = ("drogue", "main", "ignition", "separation")
N_CHANNELS = 16


@dataclass(frozen=True)
class SurfaceMap:
    """How HIL_ACTUATOR_CONTROLS channels drive one steerable fin set."""

    fins: str
    mix: str = "direct"
    channels: tuple[int, ...] = ()  # direct: one per fin, fin 1 first
    signs: tuple[float, ...] = ()
    trims_deg: tuple[float, ...] = ()
    roll: int = -1  # x | plus | tri: channel indices, -1 for none
    pitch: int = -1
    yaw: int = -1
    max_deflection_deg: float = 10.0


@dataclass(frozen=True)
class TvcMap:
    """How two channels drive the thrust vector."""

    pitch: int = -1
    yaw: int = -1
    max_deg: float = 5.0


@dataclass(frozen=True)
class FcEventMap:
    """A flight-computer event: a channel crossing ``threshold`` or a MAVLink command."""

    # drogue | main | ignition (launch; on a staged rocket the air start) | separation
    name: str
    channel: int = -1
    threshold: float = 0.5
    command: str = ""  # "parachute" (MAV_CMD_DO_PARACHUTE) | "servo:N" (DO_SET_SERVO N)
    pwm_threshold: float = 1700.0
    # a chute's (a stage event's) own trigger waits this much longer, so it fires only if
    # the FC has not
    fallback_delay_s: float = 5.0


@dataclass(frozen=True)
class SensorSpec:
    """The sensor models of [hil.sensors]."""

    imu: ImuConfig = field(default_factory=ImuConfig)
    baro: BaroConfig = field(default_factory=BaroConfig)
    mag: MagConfig = field(default_factory=MagConfig)
    gps: GpsConfig = field(default_factory=GpsConfig)
    pitot: PitotConfig | None = None
    decimal_year: float = 2026.9


@dataclass(frozen=True)
class HilOptions:
    """[hil] options: rates, lockstep timing, ground truth."""

    rate_hz: float = 1000.0
    sensor_rate_hz: float = 250.0
    ground_truth: bool = False  # HIL_STATE_QUATERNION (off by default: HITL takes it as state)
    peer_hold_s: float = 0.5  # realtime: hold the last command this long, then neutral
    lockstep_timeout_s: float = 3.0  # lockstep: say so after this long without an answer
    lockstep_resend_s: float = 0.2  # lockstep: resend the unanswered HIL_SENSOR this often
    lockstep_spin_s: float = 0.002  # lockstep: poll for the answer without sleeping this long
    # realtime: a stall that leaves a tick later than this re-bases the clock (its ticks
    # are not replayed fast); 5 ms is five ticks at the default 1 kHz
    max_catch_up_s: float = 0.005
    system_time_every: int = 1000  # SYSTEM_TIME every N sensor messages


@dataclass(frozen=True)
class HilSpec:
    """[hil]: the channel map, events, sensors and options."""

    surfaces: tuple[SurfaceMap, ...] = ()
    tvc: TvcMap | None = None
    events: tuple[FcEventMap, ...] = ()
    sensors: SensorSpec = field(default_factory=SensorSpec)
    options: HilOptions = field(default_factory=HilOptions)


# Physical ranges of the [sensors.*] and [hil] keys (inclusive; the sensor models' own
# checks add "> 0" where a zero is meaningless). A key not listed takes +-1e6.
SENSOR_RANGES = {
    "rate_hz": (0.1, 10_000.0),
    "latency_s": (0.0, 1.0),
    "jitter_s": (0.0, 0.1),
    # imu
    "lever_arm_m": (-100.0, 100.0),  # the stations' range: an IMU anywhere on the body
    "accel_range_g": (1.0, 1000.0),
    "gyro_range_dps": (10.0, 50_000.0),
    "accel_lsb": (1e-9, 10.0),
    "gyro_lsb": (1e-9, 1.0),
    "accel_noise_density": (0.0, 10.0),
    "gyro_noise_density": (0.0, 1.0),
    "accel_bias": (-100.0, 100.0),
    "gyro_bias": (-10.0, 10.0),
    "accel_bias_rw": (0.0, 10.0),
    "gyro_bias_rw": (0.0, 1.0),
    "accel_scale": (-0.5, 0.5),
    "gyro_scale": (-0.5, 0.5),
    "accel_misalignment": (-0.5, 0.5),
    "gyro_misalignment": (-0.5, 0.5),
    "vib_accel_rms": (0.0, 1000.0),
    "vib_gyro_rms": (0.0, 100.0),
    "vib_bandwidth_hz": (0.1, 10_000.0),
    # baro, pitot
    "noise_pa": (0.0, 10_000.0),
    "offset_pa": (-10_000.0, 10_000.0),
    "drift_pa_per_sqrt_s": (0.0, 1000.0),
    "static_error_coeff": (-2.0, 2.0),
    "temperature_c": (-80.0, 150.0),
    "temperature_noise_c": (0.0, 10.0),
    "range_pa": (0.0, 1e7),
    # mag
    "noise_gauss": (0.0, 10.0),
    "hard_iron_gauss": (-10.0, 10.0),
    "soft_iron": (-10.0, 10.0),
    "field_ned_gauss": (-10.0, 10.0),
    # gps
    "eph_m": (0.0, 1000.0),
    "epv_m": (0.0, 1000.0),
    "satellites": (0, 64),
    "pos_white_h_m": (0.0, 1000.0),
    "pos_white_v_m": (0.0, 1000.0),
    "pos_rw_m_per_sqrt_s": (0.0, 100.0),
    "vel_noise_h_mps": (0.0, 100.0),
    "vel_noise_v_mps": (0.0, 100.0),
    "max_accel_g": (0.1, 1000.0),
    "max_speed_mps": (1.0, 100_000.0),
    "reacquire_s": (0.0, 3600.0),
    "lost_accuracy_m": (0.01, 100_000.0),
}
HIL_RANGES = {
    "rate_hz": (10.0, 5000.0),  # the same limits as run --rate
    "sensor_rate_hz": (1.0, 5000.0),
    "peer_hold_s": (0.0, 60.0),
    "lockstep_timeout_s": (0.01, 3600.0),
    "lockstep_resend_s": (0.01, 10.0),
    "lockstep_spin_s": (0.0, 0.1),
    "max_catch_up_s": (0.0, 60.0),
    "system_time_every": (1, 1_000_000),
}


def _channel(t: Table, key: str, default: int = -1) -> int:
    return t.get(key, int, default, lo=-1, hi=N_CHANNELS - 1)


def _surface(t: Table, airframe: Airframe) -> SurfaceMap:
    name = t.get("fins", str)
    fins = {f.name: f for f in airframe.fins}
    if name not in fins:
        raise t.error("fins", "no fin set of that name", name, "one of " + ", ".join(fins))
    fin = fins[name]
    if not fin.movable:
        raise t.error(
            "fins", "this fin set is fixed", name, 'a set with control = "all-moving" or "flap"'
        )
    mix = t.get("mix", str, "direct", choices=MIXES)
    n = fin.count
    offset = fin.roll_offset_deg % 360.0
    layout_ok = {
        "x": n == 4 and math.isclose(offset % 90.0, 45.0, abs_tol=1e-6),
        "plus": n == 4 and math.isclose(offset % 90.0, 0.0, abs_tol=1e-6),
        "tri": n == 3,
        "direct": True,
    }[mix]
    if not layout_ok:
        raise t.error(
            "mix",
            f"does not match the fin set ({n} fins at {offset:g} deg)",
            mix,
            "x: 4 fins at 45 deg; plus: 4 fins at 0 deg; tri: 3 fins; or direct",
        )
    channels: tuple[int, ...] = ()
    signs: tuple[float, ...] = (1.0,) * n
    trims: tuple[float, ...] = (0.0,) * n
    if mix == "direct":
        channels = tuple(int(c) for c in t.numbers("channels", length=n))
        if any(c != int(c) or not 0 <= c < N_CHANNELS for c in t.numbers("channels")):
            raise t.error(
                "channels", "channel out of range", list(channels), f"0..{N_CHANNELS - 1}"
            )
        signs = t.numbers("signs", signs, length=n)
        if any(s not in (-1.0, 1.0) for s in signs):
            raise t.error("signs", "signs are +1 or -1", list(signs))
        trims = t.numbers(
            "trims_deg",
            trims,
            length=n,
            lo=-fin.max_deflection_deg,
            hi=fin.max_deflection_deg,
            unit="deg",
        )
    spec = SurfaceMap(
        fins=name,
        mix=mix,
        channels=channels,
        signs=signs,
        trims_deg=trims,
        roll=_channel(t, "roll", 0 if mix != "direct" else -1),
        pitch=_channel(t, "pitch", 1 if mix != "direct" else -1),
        yaw=_channel(t, "yaw", 2 if mix != "direct" else -1),
        max_deflection_deg=t.get(
            "max_deflection_deg",
            float,
            min(10.0, fin.max_deflection_deg),
            positive=True,
            hi=fin.max_deflection_deg,
        ),
    )
    t.finish()
    return spec


def _event(name: str, t: Table) -> FcEventMap:
    command = t.get("command", str, "")
    if (
        command
        and command != "parachute"
        and not (command.startswith("servo:") and command[6:].isdigit())
    ):
        raise t.error(
            "command",
            "unknown flight-computer command",
            command,
            '"parachute" (MAV_CMD_DO_PARACHUTE) or "servo:N" (MAV_CMD_DO_SET_SERVO)',
        )
    ev = FcEventMap(
        name=name,
        channel=_channel(t, "channel"),
        threshold=t.get("threshold", float, 0.5, lo=-1.0, hi=1.0),
        command=command,
        pwm_threshold=t.get("pwm_threshold", float, 1700.0, lo=800.0, hi=2200.0),
        fallback_delay_s=t.get("fallback_delay_s", float, 5.0, nonneg=True, unit="s"),
    )
    if ev.channel < 0 and not ev.command:
        raise t.error(
            "channel",
            "an event needs a channel or a command",
            None,
            'channel = N or command = "parachute"',
        )
    t.finish()
    return ev


def hil_spec(top: Table, airframe: Airframe, staged: bool = False) -> HilSpec:
    """Parse the HIL tables of a rocket file (each optional); ``staged``: it has
    [[stages]] (only a staged rocket takes [events.separation])."""
    act = top.table("actuators")
    surfaces = tuple(_surface(t, airframe) for t in act.tables("surface"))
    seen = [s.fins for s in surfaces]
    if len(set(seen)) != len(seen):
        raise act.error("surface", "a fin set is mapped twice", seen)
    tvc = None
    if act.has("tvc"):
        tt = act.table("tvc")
        tvc = TvcMap(
            pitch=_channel(tt, "pitch"),
            yaw=_channel(tt, "yaw"),
            max_deg=tt.get("max_deg", float, 5.0, positive=True, hi=20.0),
        )
        tt.finish()
    act.finish()
    ev_t = top.table("events")
    if ev_t.has("separation") and not staged:
        raise ev_t.error(
            "separation",
            "a one-stage rocket has nothing to separate",
            None,
            "[[stages]] (a staged rocket), or no [events.separation]",
        )
    events = tuple(_event(n, ev_t.table(n)) for n in EVENT_NAMES if ev_t.has(n))
    ev_t.finish()
    st = top.table("sensors")
    sensors = SensorSpec(
        imu=from_table(ImuConfig, st.table("imu"), SENSOR_RANGES),
        baro=from_table(BaroConfig, st.table("baro"), SENSOR_RANGES),
        mag=from_table(MagConfig, st.table("mag"), SENSOR_RANGES),
        gps=from_table(GpsConfig, st.table("gps"), SENSOR_RANGES),
        pitot=from_table(PitotConfig, st.table("pitot"), SENSOR_RANGES)
        if st.has("pitot")
        else None,
        decimal_year=st.get("decimal_year", float, 2026.9, lo=2025.0, hi=2030.0),
    )
    st.finish()
    ht = top.table("hil")
    options = from_table(HilOptions, ht, HIL_RANGES)
    return HilSpec(surfaces=surfaces, tvc=tvc, events=events, sensors=sensors, options=options)

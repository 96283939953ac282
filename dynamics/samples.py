"""Plain value types passed between dynamics, the links and the loop (no behaviour)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ImuSample:
    """Specific force (m/s^2) and angular rate (rad/s), body FRD, at the IMU."""

    t: float
    ax: float
    ay: float
    az: float
    gx: float
    gy: float
    gz: float


@dataclass(frozen=True, slots=True)
class BaroSample:
    """Static pressure (Pa), temperature (degC) and pressure altitude (m)."""

    t: float
    pressure_pa: float
    temperature_c: float
    pressure_alt_m: float


@dataclass(frozen=True, slots=True)
class MagSample:
    """Magnetic field in body FRD, gauss."""

    t: float
    mx: float
    my: float
    mz: float


@dataclass(frozen=True, slots=True)
class DiffPressureSample:
    """Pitot differential pressure (Pa)."""

    t: float
    diff_pressure_pa: float


@dataclass(frozen=True, slots=True)
class GpsSample:
    """A GPS fix: WGS-84 geodetic position, NED velocity, accuracy."""

    t: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    vn: float
    ve: float
    vd: float
    fix_type: int
    eph_m: float
    epv_m: float
    satellites: int


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """The true state sent as HIL_STATE_QUATERNION (for a flight computer that wants it)."""

    q: tuple[float, float, float, float]  # attitude, body to NED, (w, x, y, z)
    rates: tuple[float, float, float]  # body p, q, r, rad/s
    lat_deg: float
    lon_deg: float
    alt_m: float  # above mean sea level
    v_ned: tuple[float, float, float]  # m/s
    ind_airspeed: float  # m/s
    true_airspeed: float  # m/s
    accel_body: tuple[float, float, float]  # specific force, m/s^2, body FRD


@dataclass(frozen=True, slots=True)
class ActuatorControls:
    """One HIL_ACTUATOR_CONTROLS as received: 16 normalised outputs and flags."""

    time_usec: int
    controls: tuple[float, ...]
    mode: int
    flags: int

    @property
    def armed(self) -> bool:
        """The armed bit of the mode field."""
        return bool(self.mode & 128)

    @property
    def lockstep(self) -> bool:
        """The lockstep bit of the flags field."""
        return bool(self.flags & 1)

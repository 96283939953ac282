"""Every simulated sensor of a run, sampled from the true state each tick."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from dynamics import state as sv
from dynamics.flight import Evaluation
from dynamics.quaternion import body_to_ned, dcm
from dynamics.samples import BaroSample, DiffPressureSample, GpsSample, ImuSample, MagSample
from dynamics.sensors import BaroModel, GpsModel, ImuModel, NoiseStreams, PitotModel
from dynamics.simulation import Observation, Simulation
from hil.config import RocketFile
from hil.session.magnetic_field import mag_at_site
from links.mavlink.encode import fields_updated

_NOT_READ = Observation((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), Evaluation(mass=1.0))


@dataclass(slots=True)
class SensorFrame:
    """What is fresh this tick (None where nothing new) and the HIL_SENSOR mask."""

    imu: ImuSample | None
    baro: BaroSample | None
    mag: MagSample | None
    diff: DiffPressureSample | None
    gps: GpsSample | None


class SensorSuite:
    """IMU, barometer, magnetometer, GPS and (optional) pitot of one run, one seed."""

    def __init__(self, rocket: RocketFile, seed: int, sensor_rate_hz: float | None = None):
        spec = rocket.hil.sensors
        site = rocket.launch
        streams = NoiseStreams(seed)
        imu_cfg = spec.imu if sensor_rate_hz is None else replace(spec.imu, rate_hz=sensor_rate_hz)
        self.imu = ImuModel(imu_cfg, streams)
        self._atm = None
        self.baro = BaroModel(spec.baro, streams, self._pressure, self._temperature)
        self.mag = mag_at_site(
            spec.mag, streams, site.latitude, site.longitude, site.altitude, spec.decimal_year
        )
        self.gps = GpsModel(spec.gps, streams, site.latitude, site.longitude, site.altitude)
        self.pitot = PitotModel(spec.pitot, streams) if spec.pitot is not None else None
        # the sensors that read the physics' evaluation (the magnetometer reads the attitude)
        self._readers = tuple(
            m for m in (self.imu, self.baro, self.gps, self.pitot) if m is not None
        )
        self.pad_alt = site.altitude

    def bind(self, sim: Simulation) -> None:
        """Sample the state of ``sim`` from now on."""
        self._atm = sim.model.atmosphere
        self.sim = sim
        self.max_thrust = sim.model.motor.peak_thrust or 1.0

    def _pressure(self, h: float) -> float:
        return self._atm.at_clamped(h)[1]

    def _temperature(self, h: float) -> float:
        return self._atm.at_clamped(h)[0]

    def poll(self, t: float, observe: Callable[[], Observation]) -> SensorFrame:
        """Sample every sensor that is due at loop time ``t`` from the simulation's state
        and the physics evaluated there (``observe()``: the tick's ``Simulation.observe``,
        asked for only when a sensor that reads it takes a sample this tick)."""
        sim = self.sim
        s = sim.s
        if any(m.due_at(t) for m in self._readers):
            obs = observe()
        else:
            obs = _NOT_READ  # nothing below samples: the values are not used
        f, wdot, diag = obs.specific_force, obs.angular_accel, obs.loads
        omega = (s[sv.P], s[sv.Q], s[sv.R])
        q = (s[sv.Q0], s[sv.Q1], s[sv.Q2], s[sv.Q3])
        frac = diag.thrust / self.max_thrust
        imu = self.imu.poll(t, f, omega, wdot, frac)
        h = self.pad_alt - s[sv.D]
        baro = self.baro.poll(t, h, diag.qbar)
        mag = self.mag.poll(t, q)

        def gps_inputs() -> tuple:  # a fix is due a few times a second, not every tick
            an, ae, ad = body_to_ned(dcm(*q), *f)
            accel = math.sqrt(an * an + ae * ae + (ad + diag.gravity) ** 2)
            return (s[sv.N], s[sv.E], s[sv.D]), sim.velocity_ned(), accel

        gps = self.gps.poll_with(t, gps_inputs)
        diff = self.pitot.poll(t, diag.pressure, diag.mach) if self.pitot else None
        return SensorFrame(imu, baro, mag, diff, gps)

    @staticmethod
    def mask(frame: SensorFrame) -> int:
        """HIL_SENSOR fields_updated for the samples in ``frame``."""
        return fields_updated(
            accel=frame.imu is not None,
            gyro=frame.imu is not None,
            mag=frame.mag is not None,
            baro=frame.baro is not None,
            diff=frame.diff is not None,
        )

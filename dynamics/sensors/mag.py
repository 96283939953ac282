"""Magnetometer: the Earth field at the pad (World Magnetic Model), in body axes, with errors.

The Earth field in NED is given at construction (``hil.session.magnetic_field`` evaluates the
World Magnetic Model at the pad once; dynamics itself stays free of that dependency).
Over a rocket flight the field is taken as constant in the NED frame.

Measurement: m = S_soft (R_bn^T B_ned) + b_hard + noise, in gauss (1 G = 1e5 nT), where
R_bn is the body-to-NED rotation of the attitude quaternion [w, x, y, z].
"""

from __future__ import annotations

from dataclasses import dataclass

from dynamics.samples import MagSample
from dynamics.sensors._vec import IDENTITY, Mat3, Vec3, as_mat3, as_vec3
from dynamics.sensors.noise import NoiseStreams
from dynamics.sensors.timing import SensorTiming, TimedSensor

NT_PER_GAUSS = 1.0e5


def ned_to_body(q: tuple[float, float, float, float], v: Vec3) -> Vec3:
    """Rotate an NED vector into body axes: R(q)^T v, q = [w, x, y, z] body -> NED."""
    w, x, y, z = q
    vx, vy, vz = v
    # Columns of R(q) (body -> NED) dotted with v give the body components.
    bx = (1 - 2 * (y * y + z * z)) * vx + 2 * (x * y + w * z) * vy + 2 * (x * z - w * y) * vz
    by = 2 * (x * y - w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z + w * x) * vz
    bz = 2 * (x * z + w * y) * vx + 2 * (y * z - w * x) * vy + (1 - 2 * (x * x + y * y)) * vz
    return (bx, by, bz)


@dataclass(frozen=True)
class MagConfig:
    """Magnetometer errors and timing (gauss, s).

    ``field_ned_gauss`` replaces the WMM field with a fixed NED vector when given.
    """

    rate_hz: float = 100.0
    latency_s: float = 0.002
    jitter_s: float = 0.5e-3
    noise_gauss: float = 0.003
    hard_iron_gauss: Vec3 = (0.0, 0.0, 0.0)
    soft_iron: Mat3 = IDENTITY
    field_ned_gauss: Vec3 | None = None

    def __post_init__(self) -> None:
        if self.noise_gauss < 0.0:
            raise ValueError(f"mag noise_gauss must be >= 0, got {self.noise_gauss!r}")
        object.__setattr__(self, "hard_iron_gauss", as_vec3(self.hard_iron_gauss, "hard_iron"))
        object.__setattr__(self, "soft_iron", as_mat3(self.soft_iron, "mag soft_iron"))
        if self.field_ned_gauss is not None:
            object.__setattr__(
                self, "field_ned_gauss", as_vec3(self.field_ned_gauss, "mag field_ned_gauss")
            )


class MagModel(TimedSensor):
    """Stateful magnetometer: ``sample(t, q_body_to_ned) -> MagSample``.

    ``field_ned`` (gauss) is the Earth field; build it with ``wmm_field_ned`` or use
    ``MagModel.at_site``.
    """

    def __init__(
        self,
        config: MagConfig,
        streams: NoiseStreams,
        field_ned: Vec3,
        name: str = "mag",
    ) -> None:
        c = config
        self.config = c
        self.name = name
        self.field_ned = as_vec3(field_ned, "mag field_ned")
        self._n = streams.get(name)
        self.timing = SensorTiming(c.rate_hz, c.latency_s, c.jitter_s, streams.get(name + ".clock"))
        self._s = tuple(v for row in c.soft_iron for v in row)

    def sample(self, t: float, q: tuple[float, float, float, float]) -> MagSample:
        """Measure at time ``t`` with the body at attitude ``q``."""
        c = self.config
        n = self._n.normal
        bx, by, bz = ned_to_body(q, self.field_ned)
        s = self._s
        h = c.hard_iron_gauss
        sig = c.noise_gauss
        return MagSample(
            t,
            s[0] * bx + s[1] * by + s[2] * bz + h[0] + sig * n(),
            s[3] * bx + s[4] * by + s[5] * bz + h[1] + sig * n(),
            s[6] * bx + s[7] * by + s[8] * bz + h[2] + sig * n(),
        )

"""Unit quaternions (scalar first, body -> NED) and the 3-2-1 Euler angles derived from them.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math


def from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Quaternion of the 3-2-1 (yaw, pitch, roll) rotation, body -> NED."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def to_euler(q0: float, q1: float, q2: float, q3: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad, 3-2-1; output only (singular at pitch = +-90 deg)."""
    roll = math.atan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 * q1 + q2 * q2))
    s = max(-1.0, min(1.0, 2 * (q0 * q2 - q3 * q1)))
    pitch = math.asin(s)
    yaw = math.atan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 * q2 + q3 * q3))
    return roll, pitch, yaw


def dcm(q0: float, q1: float, q2: float, q3: float) -> tuple[float, ...]:
    """Row-major 3x3 matrix R with v_NED = R v_body."""
    return (
        1 - 2 * (q2 * q2 + q3 * q3),
        2 * (q1 * q2 - q0 * q3),
        2 * (q1 * q3 + q0 * q2),
        2 * (q1 * q2 + q0 * q3),
        1 - 2 * (q1 * q1 + q3 * q3),
        2 * (q2 * q3 - q0 * q1),
        2 * (q1 * q3 - q0 * q2),
        2 * (q2 * q3 + q0 * q1),
        1 - 2 * (q1 * q1 + q2 * q2),
    )


def body_to_ned(r: tuple[float, ...], x: float, y: float, z: float) -> tuple[float, float, float]:
    """Rotate body-axis vector (x, y, z) to NED with the DCM ``r``."""
    return (
        r[0] * x + r[1] * y + r[2] * z,
        r[3] * x + r[4] * y + r[5] * z,
        r[6] * x + r[7] * y + r[8] * z,
    )


def ned_to_body(r: tuple[float, ...], n: float, e: float, d: float) -> tuple[float, float, float]:
    """R^T applied (errata 3: R maps body to NED, its transpose maps NED to body)."""
    return (
        r[0] * n + r[3] * e + r[6] * d,
        r[1] * n + r[4] * e + r[7] * d,
        r[2] * n + r[5] * e + r[8] * d,
    )

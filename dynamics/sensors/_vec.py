"""Scalar 3x3 helpers for sensor error models (tuples of floats, no numpy on the hot path)."""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

IDENTITY: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def rotation_from_vector(rv: Vec3) -> Mat3:
    """Rotation matrix of the rotation vector ``rv`` (rad), Rodrigues' formula."""
    x, y, z = rv
    th = math.sqrt(x * x + y * y + z * z)
    if th < 1e-12:
        return IDENTITY
    kx, ky, kz = x / th, y / th, z / th
    c, s = math.cos(th), math.sin(th)
    v = 1.0 - c
    return (
        (c + kx * kx * v, kx * ky * v - kz * s, kx * kz * v + ky * s),
        (ky * kx * v + kz * s, c + ky * ky * v, ky * kz * v - kx * s),
        (kz * kx * v - ky * s, kz * ky * v + kx * s, c + kz * kz * v),
    )


def matmul(a: Mat3, b: Mat3) -> Mat3:
    """The 3x3 matrix product a b."""
    return tuple(
        tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)) for i in range(3)
    )  # type: ignore[return-value]


def as_mat3(m: object, what: str) -> Mat3:
    """Validate a nested 3x3 sequence of numbers into a tuple matrix."""
    try:
        rows = tuple(tuple(float(v) for v in row) for row in m)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a 3x3 matrix of numbers, got {m!r}") from exc
    if len(rows) != 3 or any(len(r) != 3 for r in rows):
        raise ValueError(f"{what} must be a 3x3 matrix of numbers, got {m!r}")
    return rows  # type: ignore[return-value]


def as_vec3(v: object, what: str) -> Vec3:
    """``v`` as 3 floats (ValueError naming ``what`` otherwise)."""
    try:
        t = tuple(float(x) for x in v)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be 3 numbers, got {v!r}") from exc
    if len(t) != 3:
        raise ValueError(f"{what} must be 3 numbers, got {v!r}")
    return t  # type: ignore[return-value]

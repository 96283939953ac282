"""The loop as flown: plant, servo, sensor and compute delay, and the flight computer's hold.

A channel's loop L = k G is flown through more than the plant G: the fin servo (the
rocket file's ``[servo]``: second order wn^2 / (s^2 + 2 zeta wn s + wn^2), or first order
1 / (tau s + 1)), a delay tau_d (the IMU's latency plus the flight computer's compute
time) as the diagonal Pade approximant of order n,

    e^(-s tau_d) ~ N(s) / N(-s),  N(s) = sum_k c_k (-s tau_d)^k,
    c_k = (2n - k)! n! / ((2n)! k! (n - k)!),

and, at the flight computer's rate 1/T, a sampler and zero-order hold. The continuous
loop is the product of the factors; the discrete one is the exact ZOH equivalent of the
continuous chain u -> delay -> servo -> plant -> y,

    [Ad Bd; 0 I] = expm([A B; 0 0] T),

whose transfer function in z is taken with the same minimal-realisation rule as the
plant's (``transfer.from_state_space``). Its frequency response is L(e^(j w T)) for
w up to the Nyquist frequency pi / T.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from dynamics.linear.statespace import LinearModel
from dynamics.linear.transfer import (
    TransferFunction,
    _minimal_states,
    channel_states,
    from_state_space,
    output_row,
)


@dataclass(frozen=True)
class Servo:
    """A fin servo's small-signal response: ``order`` 2 (``wn_rad_s``, ``zeta``) or 1
    (``tau_s``). ``source`` says where it came from (for the report)."""

    order: int
    wn_rad_s: float = 0.0
    zeta: float = 1.0
    tau_s: float = 0.0
    source: str = "[servo]"

    @property
    def bandwidth_rad_s(self) -> float:
        """The frequency above which the servo no longer follows: wn, or 1 / tau."""
        return self.wn_rad_s if self.order == 2 else 1.0 / self.tau_s

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(A, B, C, D) of the servo, deflection as output, unit DC gain."""
        if self.order == 2:
            w, z = self.wn_rad_s, self.zeta
            a = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
            return a, np.array([0.0, w * w]), np.array([1.0, 0.0]), 0.0
        return np.array([[-1.0 / self.tau_s]]), np.array([1.0 / self.tau_s]), np.ones(1), 0.0


@dataclass(frozen=True)
class LoopSetup:
    """What the loop is flown through besides the plant (None / 0: left out)."""

    servo: Servo | None = None
    delay_s: float = 0.0
    pade_order: int = 2
    rate_hz: float | None = None

    @property
    def has_delay(self) -> bool:
        """Whether a delay is modelled."""
        return self.delay_s > 0.0 and self.pade_order > 0

    @property
    def nyquist_rad_s(self) -> float | None:
        """pi times the rate, rad/s (None without a rate)."""
        return None if not self.rate_hz else math.pi * self.rate_hz

    def describe(self) -> str:
        """One line naming the elements, e.g. "servo 12 Hz zeta 0.7, ...", or "plant only"."""
        parts = []
        if self.servo is not None:
            s = self.servo
            if s.order == 2:
                parts.append(f"servo {s.wn_rad_s / (2 * math.pi):.3g} Hz zeta {s.zeta:.3g}")
            else:
                parts.append(f"servo tau {s.tau_s:.3g} s")
        if self.has_delay:
            parts.append(f"delay {self.delay_s * 1e3:.3g} ms (Pade order {self.pade_order})")
        if self.rate_hz:
            parts.append(f"ZOH at {self.rate_hz:g} Hz")
        return ", ".join(parts) if parts else "plant only"


def pade_coefficients(delay_s: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) polynomial coefficients (highest power first) of the Pade approximant."""
    n = order
    c = [
        math.factorial(2 * n - k)
        * math.factorial(n)
        / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k))
        for k in range(n + 1)
    ]
    num = np.array([c[k] * (-delay_s) ** k for k in range(n, -1, -1)])
    den = np.array([c[k] * delay_s**k for k in range(n, -1, -1)])
    return num / den[0], den / den[0]


def _pade_state_space(delay_s: float, order: int):
    """(A, B, C, D) of the Pade approximant in controller canonical form."""
    num, den = pade_coefficients(delay_s, order)  # den monic, both of degree ``order``
    a = np.zeros((order, order))
    a[0] = -den[1:]
    a[1:, :-1] = np.eye(order - 1)
    b = np.zeros(order)
    b[0] = 1.0
    d = float(num[0])
    return a, b, num[1:] - d * den[1:], d


def _factor_tf(
    tf: TransferFunction, zeros, poles, gain: float, output: str, input_name: str
) -> TransferFunction:
    z = np.concatenate([tf.zeros, np.asarray(zeros, dtype=complex)])
    p = np.concatenate([tf.poles, np.asarray(poles, dtype=complex)])
    g = tf.gain * gain
    return TransferFunction(
        output,
        input_name,
        z,
        p,
        g,
        g * np.real(np.poly(z)) if len(z) else np.array([g]),
        np.real(np.poly(p)) if len(p) else np.array([1.0]),
    )


def continuous_loop(tf: TransferFunction, setup: LoopSetup) -> TransferFunction:
    """G times the servo and the delay's Pade approximant, as one factored G(s)."""
    zeros: list[complex] = []
    poles: list[complex] = []
    gain = 1.0
    s = setup.servo
    if s is not None:
        if s.order == 2:
            poles += list(np.roots([1.0, 2.0 * s.zeta * s.wn_rad_s, s.wn_rad_s**2]))
            gain *= s.wn_rad_s**2
        else:
            poles.append(complex(-1.0 / s.tau_s))
            gain /= s.tau_s
    if setup.has_delay:
        num, den = pade_coefficients(setup.delay_s, setup.pade_order)
        zeros += list(np.roots(num))
        poles += list(np.roots(den))
        gain *= num[0]
    return _factor_tf(tf, zeros, poles, gain, tf.output, tf.input)


def channel_realisation(
    lin: LinearModel, output: str, input_name: str, decoupled: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a, b, c) of a channel on its states, structurally dead states removed (as
    ``transfer.transfer_function`` takes them)."""
    j = lin.input_index(input_name)
    idx = channel_states(lin, output, input_name, decoupled)
    a = lin.A[np.ix_(idx, idx)]
    b = lin.B[idx, j]
    c = output_row(lin, output)[idx]
    keep = _minimal_states(a, b, c)
    return a[np.ix_(keep, keep)], b[keep], c[keep]


def chain(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, setup: LoopSetup, with_servo: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of u -> delay -> servo -> plant (a, b, c) -> y; states: plant, servo, delay."""
    blocks = []
    if setup.has_delay:
        blocks.append(_pade_state_space(setup.delay_s, setup.pade_order))
    if with_servo and setup.servo is not None:
        blocks.append(setup.servo.state_space())
    # compose from the input side: (A1, B1, C1, D1) then (A2, B2, C2, D2)
    acc = None
    for blk in blocks:
        acc = blk if acc is None else _series(acc, blk)
    if acc is None:
        return a, b, c
    return _series(acc, (a, b, c, 0.0))[:3]


def _series(first, second):
    a1, b1, c1, d1 = first
    a2, b2, c2, d2 = second
    n1, n2 = len(b1), len(b2)
    a = np.zeros((n1 + n2, n1 + n2))
    a[:n2, :n2] = a2
    a[:n2, n2:] = np.outer(b2, c1)
    a[n2:, n2:] = a1
    b = np.concatenate([b2 * d1, b1])
    c = np.concatenate([c2, d2 * c1])
    return a, b, c, d2 * d1


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of x' = a x + b u with u held over each step ``dt`` (matrix exponential)."""
    b2 = b.reshape(len(a), -1)
    n, m = b2.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a
    big[:n, n:] = b2
    e = linalg.expm(big * dt)
    bd = e[:n, n:]
    return e[:n, :n], bd.reshape(b.shape)


def discrete_loop(
    lin: LinearModel, tf: TransferFunction, setup: LoopSetup, decoupled: bool
) -> TransferFunction | None:
    """The ZOH equivalent of the flown chain as G(z) (``dt`` set), or None without a rate.

    Only the fin inputs go through the servo (TVC gimbals have no servo model here).
    """
    if not setup.rate_hz:
        return None
    a, b, c = channel_realisation(lin, tf.output, tf.input, decoupled)
    with_servo = tf.input in ("de", "da", "dr")
    ac, bc, cc = chain(a, b, c, setup, with_servo)
    # a diagonal similarity evens the scales (a Pade companion block's are 1/tau^n)
    _, (scale, _) = linalg.matrix_balance(ac, permute=False, separate=True)
    ac = ac * scale[None, :] / scale[:, None]
    bc, cc = bc / scale, cc * scale
    dt = 1.0 / setup.rate_hz
    ad, bd = zoh(ac, bc, dt)
    return from_state_space(ad, bd, cc, tf.output, tf.input, prune=False, dt=dt)


def flown_loops(
    lin: LinearModel, tf: TransferFunction, setup: LoopSetup, decoupled: bool
) -> tuple[TransferFunction, TransferFunction | None]:
    """(continuous loop with servo and delay, its discrete equivalent or None)."""
    cont_setup = setup if tf.input in ("de", "da", "dr") else LoopSetup(None, *_rest(setup))
    return continuous_loop(tf, cont_setup), discrete_loop(lin, tf, setup, decoupled)


def _rest(setup: LoopSetup):
    return setup.delay_s, setup.pade_order, setup.rate_hz


def successive_loops(
    lin: LinearModel,
    outer: TransferFunction,
    inner: TransferFunction,
    k_inner: float,
    setup: LoopSetup,
    decoupled: bool,
) -> dict[str, TransferFunction]:
    """The outer (attitude) channel with the inner (rate) loop delta = v - k_inner y_i
    closed, from v: the bare plant's, with servo and delay, and sampled (both loops at
    the rate), by the keys of ``loop_margins`` ("plant", "continuous", "discrete")."""
    j = lin.input_index(outer.input)
    idx = channel_states(lin, outer.output, outer.input, decoupled)
    idx = sorted(set(idx) | set(channel_states(lin, inner.output, inner.input, decoupled)))
    a = lin.A[np.ix_(idx, idx)]
    b = lin.B[idx, j]
    c_o = output_row(lin, outer.output)[idx]
    c_i = output_row(lin, inner.output)[idx]
    name = (outer.output, outer.input)
    out = {"plant": from_state_space(a - k_inner * np.outer(b, c_i), b, c_o, *name)}
    fins = outer.input in ("de", "da", "dr")
    if (fins and setup.servo is not None) or setup.has_delay:
        ac, bc, cc_o = chain(a, b, c_o, setup, fins)
        _, _, cc_i = chain(a, b, c_i, setup, fins)
        out["continuous"] = from_state_space(ac - k_inner * np.outer(bc, cc_i), bc, cc_o, *name)
    if setup.rate_hz:
        ac, bc, cc_o = chain(a, b, c_o, setup, fins)
        _, _, cc_i = chain(a, b, c_i, setup, fins)
        _, (scale, _) = linalg.matrix_balance(ac, permute=False, separate=True)
        ac = ac * scale[None, :] / scale[:, None]
        bc, cc_o, cc_i = bc / scale, cc_o * scale, cc_i * scale
        dt = 1.0 / setup.rate_hz
        ad, bd = zoh(ac, bc, dt)
        out["discrete"] = from_state_space(
            ad - k_inner * np.outer(bd, cc_i), bd, cc_o, *name, prune=False, dt=dt
        )
    return out

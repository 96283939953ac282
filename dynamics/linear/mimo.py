"""A margin for the fin loops together: the multivariable balanced disk margin.

Every loop with a gain on a fin input -- the rate loops de = -k_q q, da = -k_p p,
dr = -k_r r and the attitude loops beside them (de = -k_q q - k_theta theta, ...) -- is
closed at once on the 9-state rigid-body block (as the transfer functions, without
the position states: their integrators and the altitude feedback are no loop's
business), each fin input flown through its own servo and
delay (``loop.LoopSetup``) and, with a rate, sampled and held. Broken at the plant's
inputs the loop is L = K G: row j of K C sums the loops of input j (k_q c_q + k_theta
c_theta for de); the balanced disk margin

    alpha = 2 / max_w sigma_max((I - L) (I + L)^-1)

bounds every simultaneous gain and phase change of the three inputs that is inside the
disk, even one that mixes them (an unstructured perturbation): a lower bound on the
margin against independent changes per channel. When the planes are decoupled, L is
diagonal and alpha is the smallest of the inputs' own disk margins; the planes'
coupling (a spinning rocket) can only lower it. 0 when the closed loop is unstable (the
rate loops alone leave a climbing rocket's drift poles unstable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg
from scipy.optimize import minimize_scalar

from dynamics.linear.loop import LoopSetup, _pade_state_space, zoh
from dynamics.linear.statespace import LinearModel
from dynamics.linear.transfer import output_row

RATE_TRIPLE = (("q", "de"), ("p", "da"), ("r", "dr"))
ATTITUDE_TRIPLE = (("theta", "de"), ("phi", "da"), ("psi", "dr"))
RIGID = 9  # du dv dw dp dq dr dphi_x dphi_y dphi_z


@dataclass(frozen=True)
class MimoMargin:
    """The rate loops' joint margin: gains, closed-loop stability, disk margin and the
    frequency of its peak."""

    keys: tuple[str, ...]
    gains: tuple[float, ...]
    sampled: bool
    closed_loop_stable: bool
    disk_margin: float
    peak_rad_s: float | None

    @property
    def disk_gain_margin_db(self) -> float | None:
        """The disk's gain margin in dB (None: unbounded)."""
        a = self.disk_margin
        if a >= 2.0 * (1.0 - 1e-9):
            return None
        return 20.0 * math.log10((1.0 + a / 2.0) / (1.0 - a / 2.0))

    @property
    def disk_phase_margin_deg(self) -> float:
        """The disk's phase margin, 2 atan(alpha / 2), in degrees."""
        return math.degrees(2.0 * math.atan(self.disk_margin / 2.0))


def _actuator(setup: LoopSetup):
    """(A, B, C, D) of one input's delay and servo in series (None: a direct input)."""
    blocks = []
    if setup.has_delay:
        blocks.append(_pade_state_space(setup.delay_s, setup.pade_order))
    if setup.servo is not None:
        blocks.append(setup.servo.state_space())
    if not blocks:
        return None
    a, b, c, d = blocks[0]
    for a2, b2, c2, d2 in blocks[1:]:
        n1, n2 = len(b), len(b2)
        big = np.zeros((n1 + n2, n1 + n2))
        big[:n1, :n1] = a
        big[n1:, :n1] = np.outer(b2, c)
        big[n1:, n1:] = a2
        a, b, c, d = big, np.concatenate([b, b2 * d]), np.concatenate([d2 * c, c2]), d2 * d
    return a, b, c, d


def fin_loop_system(lin: LinearModel, setup: LoopSetup):
    """(A, B, E) of the rigid-body plant with an actuator (delay, servo) on each of de,
    da, dr: the three inputs, and E the map from its 9 states into the augmented ones."""
    cols = [lin.input_index(i) for _, i in RATE_TRIPLE]
    ap, bp = lin.A[:RIGID, :RIGID], lin.B[:RIGID, cols]
    n = len(ap)
    act = _actuator(setup)
    if act is None:
        return ap, bp, np.eye(n)
    a1, b1, c1, d1 = act
    m = len(b1)
    a = np.zeros((n + 3 * m, n + 3 * m))
    b = np.zeros((n + 3 * m, 3))
    a[:n, :n] = ap
    for j in range(3):
        s = n + j * m
        a[s : s + m, s : s + m] = a1
        a[:n, s : s + m] = np.outer(bp[:, j], c1)
        b[s : s + m, j] = b1
        b[:n, j] = bp[:, j] * d1
    return a, b, np.hstack([np.eye(n), np.zeros((n, 3 * m))])


def mimo_margin(lin: LinearModel, gains: dict[str, float], setup: LoopSetup, points: int = 3000):
    """The joint margin of every fin loop in ``gains`` (by "q/de", "theta/de", ...), or
    None when the model lacks a fin input or a rate loop."""
    rate_keys = [f"{o}/{i}" for o, i in RATE_TRIPLE]
    if not all(lin.has_input(i) for _, i in RATE_TRIPLE) or not all(k in gains for k in rate_keys):
        return None
    keys = tuple(f"{o}/{i}" for o, i in RATE_TRIPLE + ATTITUDE_TRIPLE if f"{o}/{i}" in gains)
    a, b, e = fin_loop_system(lin, setup)
    kc = np.zeros((3, RIGID))
    for key in keys:
        out, inp = key.split("/")
        row = output_row(lin, out)[:RIGID]
        kc[[i for _, i in RATE_TRIPLE].index(inp)] += gains[key] * row
    c = kc @ e  # K C on the augmented states
    _, (scale, _) = linalg.matrix_balance(a, permute=False, separate=True)
    a = a * scale[None, :] / scale[:, None]
    b, c = b / scale[:, None], c * scale[None, :]
    n = len(a)
    if setup.rate_hz:
        dt = 1.0 / setup.rate_hz
        a, b = zoh(a, b, dt)
        closed = np.linalg.eigvals(a - b @ c)
        stable = bool(np.all(np.abs(closed) < 1.0))
        hi = math.pi / dt
    else:
        dt = None
        closed = np.linalg.eigvals(a - b @ c)
        stable = bool(np.all(closed.real < 0.0))
        hi = 10.0 * max(float(np.max(np.abs(np.linalg.eigvals(a)))), 1.0)
    ks = tuple(gains[k] for k in keys)
    if not stable:
        return MimoMargin(keys, ks, dt is not None, False, 0.0, None)

    eye = np.eye(3)

    def sizes(lw: np.ndarray) -> np.ndarray:
        w = 10.0 ** np.asarray(lw, dtype=float)
        x = 1j * w if dt is None else np.exp(1j * w * dt)
        ell = c @ np.linalg.solve(x[:, None, None] * np.eye(n) - a, b)  # (N, 3, 3)
        m = np.linalg.solve((eye + ell).transpose(0, 2, 1), (eye - ell).transpose(0, 2, 1))
        return np.linalg.svd(m.transpose(0, 2, 1), compute_uv=False)[:, 0]

    def size(lw: float) -> float:
        return float(sizes(np.array([lw]))[0])

    lw = np.linspace(-3.0, math.log10(hi) - (1e-9 if dt else 0.0), points)
    vals = sizes(lw)
    i = int(np.argmax(vals))
    peak, at = float(vals[i]), float(lw[i])
    if 0 < i < len(lw) - 1:
        r = minimize_scalar(
            lambda x: -size(x),
            bounds=(lw[i - 1], lw[i + 1]),
            method="bounded",
            options={"xatol": 1e-10},
        )
        if -float(r.fun) > peak:
            peak, at = -float(r.fun), float(r.x)
    return MimoMargin(keys, ks, dt is not None, True, 2.0 / peak, 10.0**at)

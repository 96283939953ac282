"""Transfer functions of the control channels: zeros, poles, gain and polynomials.

G(s) = C (sI - A)^-1 B (eq 146) for one output row C and one input column.
Outputs (all perturbations, rad or m):

    theta, phi, psi   pitch, roll and yaw attitude: dphi_y, dphi_x, dphi_z of the body-axis
                      rotation vector (valid in vertical flight; equal to the Euler
                      perturbations for a level reference, errata 13)
    q, p, r           body rates
    alpha, beta       (u0 dw - w0 du) / (u0^2 + w0^2) and dv / V0
    h                 height, -dd

Each channel is computed on the subsystem that holds it (longitudinal for theta, alpha,
q, h with de or TVC pitch; lateral for phi, p, psi, beta, r with da, dr or TVC yaw; the
9-state rigid-body block for cross channels or when the subsystems are coupled), plus
the height state for h.

One minimal-realisation rule holds for every transfer function: states nothing drives
or nothing sees are removed (structurally: entries below 1e-9 of the matrices' scale),
then a pole p and a zero z cancel when

    |p - z| <= CANCEL_REL max(|p|, |z|),   or   |p|, |z| <= CANCEL_FLOOR

(CANCEL_REL = 1e-3, CANCEL_FLOOR = 1e-3 rad/s, the margins' floor; closest pairs
first; a discrete G(z)'s roots are compared as ln z / dt). A near-cancelling pair is a
mode nearly uncontrollable or unobservable from this channel (the spiral seen in phi
from da, the heading drift in psi from dr); cancelling it changes G(jw) by at most
about CANCEL_REL above the pair's frequency, and by CANCEL_FLOOR / w for a drift-band
pair. So the same pair is cancelled at every point of a flight, where a tolerance
relative to the largest pole kept it at one time and dropped it at the next.

``dc_gain_or_reason`` gives G(0) only where a steady state exists: a pole in the right
half plane (no steady state) or within CANCEL_FLOOR of the origin (an integrator as far
as any loop can tell) makes it None, with the reason.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from dynamics.linear.statespace import (
    LATERAL,
    LONGITUDINAL,
    PHI_X,
    PHI_Y,
    PHI_Z,
    D,
    LinearModel,
    P,
    Q,
    R,
    U,
    V,
    W,
)
from dynamics.linear.subsystems import split

CANCEL_REL = 1e-3  # a pole and a zero closer than this fraction of their size cancel
CANCEL_FLOOR = 1e-3  # rad/s: a pole and a zero both this near the origin cancel
CANCEL = CANCEL_REL  # the former name

OUTPUTS = ("theta", "alpha", "q", "h", "phi", "p", "psi", "beta", "r")
LONG_OUTPUTS = ("theta", "alpha", "q", "h")
LONG_INPUTS = ("de", "tvc_pitch")
# the channels the reference lists (11.2-11.4) and their TVC twins
CHANNELS = (
    ("theta", "de"),
    ("alpha", "de"),
    ("q", "de"),
    ("h", "de"),
    ("phi", "da"),
    ("p", "da"),
    ("psi", "dr"),
    ("beta", "dr"),
    ("r", "dr"),
    ("phi", "dr"),
    ("p", "dr"),
    ("psi", "da"),
    ("beta", "da"),
    ("theta", "tvc_pitch"),
    ("alpha", "tvc_pitch"),
    ("q", "tvc_pitch"),
    ("psi", "tvc_yaw"),
    ("beta", "tvc_yaw"),
    ("r", "tvc_yaw"),
)


@dataclass(frozen=True)
class TransferFunction:
    """G(s) = gain prod(s - zeros) / prod(s - poles) = num(s) / den(s), den monic.

    With ``dt`` (s) the function is discrete, G(z), and its frequency response is taken
    at z = e^(j w dt).
    """

    output: str
    input: str
    zeros: np.ndarray
    poles: np.ndarray
    gain: float
    num: np.ndarray
    den: np.ndarray
    dt: float | None = None

    @property
    def key(self) -> str:
        """'output/input', the transfer function's name."""
        return f"{self.output}/{self.input}"

    def __call__(self, s: complex | np.ndarray) -> complex | np.ndarray:
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def dc_gain(self) -> float:
        """G(0) (G(1) for a discrete G(z)); infinite with a pole at the origin (at 1)."""
        if self.dt is not None:
            d1 = float(np.polyval(self.den, 1.0))
            if d1 == 0.0 or np.min(np.abs(self.poles - 1.0), initial=np.inf) < 1e-12:
                return float("inf")
            return float(np.polyval(self.num, 1.0) / d1)
        d0 = self.den[-1]
        if d0 == 0.0 or np.min(np.abs(self.poles), initial=np.inf) < 1e-12:
            return float("inf")
        return float(self.num[-1] / d0)

    def dc_gain_or_reason(self) -> tuple[float | None, str | None]:
        """(G(0), None) where a steady state exists, else (None, why): a right-half-plane
        pole, or one within ``CANCEL_FLOOR`` of the origin (module docstring)."""
        if self.gain == 0.0:
            return 0.0, None
        poles = _s_roots(self.poles, self.dt)
        unstable = [p for p in poles if p.real > 0.0 and abs(p) > 1e-12]
        if unstable:
            p = max(unstable, key=lambda x: x.real)
            return None, f"unstable pole {_short(p)} 1/s: no steady state"
        near = [p for p in poles if abs(p) <= CANCEL_FLOOR]
        if near:
            p = min(near, key=abs)
            return None, (
                f"pole {_short(p)} 1/s within {CANCEL_FLOOR:g} rad/s of the origin: "
                "an integrator to any loop"
            )
        return self.dc_gain(), None


def _short(z: complex) -> str:
    return f"{z.real:.4g}" if z.imag == 0.0 else f"{z.real:.4g}{z.imag:+.4g}j"


def _s_roots(roots: np.ndarray, dt: float | None) -> np.ndarray:
    """Roots as s-plane values (ln z / dt for a discrete function; z = 0 as -inf)."""
    roots = np.asarray(roots, dtype=complex)
    if dt is None:
        return roots
    with np.errstate(divide="ignore"):
        return np.array([np.log(r) / dt if r != 0 else complex(-np.inf) for r in roots])


def cancel_pairs(
    poles: np.ndarray, zeros: np.ndarray, dt: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(poles, zeros) with the pairs of the minimal-realisation rule removed (module
    docstring), the closest pairs first."""
    ps, zs = _s_roots(poles, dt), _s_roots(zeros, dt)
    pairs = []
    for i, p in enumerate(ps):
        for j, z in enumerate(zs):
            if not (np.isfinite(p) and np.isfinite(z)):
                close = not np.isfinite(p) and not np.isfinite(z)
                d = 0.0
            else:
                d = abs(p - z)
                close = d <= CANCEL_REL * max(abs(p), abs(z)) or (
                    abs(p) <= CANCEL_FLOOR and abs(z) <= CANCEL_FLOOR
                )
            if close:
                pairs.append((d, i, j))
    gone_p, gone_z = set(), set()
    for _, i, j in sorted(pairs):
        if i not in gone_p and j not in gone_z:
            gone_p.add(i)
            gone_z.add(j)
    keep_p = [poles[i] for i in range(len(poles)) if i not in gone_p]
    keep_z = [zeros[j] for j in range(len(zeros)) if j not in gone_z]
    return np.array(keep_p, dtype=complex), np.array(keep_z, dtype=complex)


def output_row(lin: LinearModel, name: str) -> np.ndarray:
    """The 12-entry output row C of output ``name``."""
    c = np.zeros(12)
    cond = lin.condition
    if name == "alpha":
        u0 = cond.airspeed * np.cos(cond.alpha) * np.cos(cond.beta)
        w0 = cond.airspeed * np.sin(cond.alpha) * np.cos(cond.beta)
        den = u0 * u0 + w0 * w0
        c[W], c[U] = u0 / den, -w0 / den
    elif name == "beta":
        c[V] = 1.0 / cond.airspeed
    elif name == "h":
        c[D] = -1.0
    else:
        index = {"theta": PHI_Y, "phi": PHI_X, "psi": PHI_Z, "q": Q, "p": P, "r": R}
        if name not in index:
            raise ValueError(f"unknown output {name!r}; outputs: {', '.join(OUTPUTS)}")
        c[index[name]] = 1.0
    return c


def _minimal_states(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> list[int]:
    """Drop states that are structurally uncontrollable (nothing drives them) or
    unobservable (they drive nothing that is seen), such as the roll angle seen from p."""
    keep = list(range(len(b)))
    scale = np.abs(a).max(initial=0.0) + np.abs(b).max(initial=0.0) + np.abs(c).max(initial=0.0)
    tiny = 1e-9 * scale
    changed = True
    while changed:
        changed = False
        for i in list(keep):
            others = [j for j in keep if j != i]
            driven = abs(b[i]) > tiny or any(abs(a[i, j]) > tiny for j in others)
            seen = abs(c[i]) > tiny or any(abs(a[j, i]) > tiny for j in others)
            if not (driven and seen) and len(keep) > 1:
                keep.remove(i)
                changed = True
    return keep


def from_state_space(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    output: str = "y",
    input_name: str = "u",
    prune: bool = True,
    dt: float | None = None,
) -> TransferFunction:
    """The SISO transfer function c (sI - a)^-1 b (b a column, c a row).

    Poles are the eigenvalues of ``a`` and zeros the finite generalised eigenvalues of
    the Rosenbrock pencil [[a, b], [c, 0]] (better conditioned than the roots of the
    numerator polynomial), after structurally dead states are removed; remaining
    pole-zero pairs cancel by the rule of the module docstring (``dt``: a discrete
    realisation, its roots compared in the s plane; the result carries ``dt``). The
    gain is matched to c (s0 I - a)^-1 b at a point s0 away from the poles
    (``signal.ss2tf`` gives the same polynomials, before any cancellation).
    ``prune`` False keeps every state (a dense realisation, such as a ZOH equivalent, has
    no structurally dead state, and its entries' scales are no guide to one).
    """
    keep = _minimal_states(a, b, c) if prune else list(range(len(b)))
    a = a[np.ix_(keep, keep)]
    b, c = b[keep], c[keep]
    n = len(b)
    poles = np.linalg.eigvals(a)
    radius = max(float(np.max(np.abs(poles), initial=0.0)), 1e-3)
    s0 = radius * (0.7 + 1.3j)

    def direct(s: complex) -> complex:
        return complex(c @ np.linalg.solve(s * np.eye(n) - a, b))

    g0 = direct(s0)
    reference = np.linalg.norm(c) * np.linalg.norm(b) / radius
    if abs(g0) <= 1e-9 * reference and abs(direct(-0.3 * s0.conjugate())) <= 1e-9 * reference:
        return TransferFunction(
            output,
            input_name,
            np.array([]),
            _tidy(poles),
            0.0,
            np.zeros(1),
            np.real(np.poly(poles)),
            dt,
        )
    pencil = np.block([[a, b.reshape(-1, 1)], [c.reshape(1, -1), np.zeros((1, 1))]])
    mass = np.zeros((n + 1, n + 1))
    mass[:n, :n] = np.eye(n)
    gen = linalg.eigvals(pencil, mass)
    zeros = np.array([z for z in gen if np.isfinite(z) and abs(z) < 1e8 * radius], dtype=complex)
    kept_poles, zeros = cancel_pairs(poles, zeros, dt)
    z = _tidy(np.array(zeros, dtype=complex), radius)
    p = _tidy(np.array(kept_poles, dtype=complex), radius)
    shape = np.prod(s0 - z) / np.prod(s0 - p) if len(p) else np.prod(s0 - z)
    gain = float(np.real(g0 / shape))
    return TransferFunction(
        output,
        input_name,
        z,
        p,
        gain,
        gain * np.real(np.poly(z)) if len(z) else np.array([gain]),
        np.real(np.poly(p)) if len(p) else np.array([1.0]),
        dt,
    )


def _tidy(r: np.ndarray, radius: float = 1.0) -> np.ndarray:
    """Roots with round-off removed (real roots' imaginary parts, roots at the origin)."""
    tiny = 1e-9 * max(1.0, radius)
    out = np.array(
        [0j if abs(x) < tiny else (complex(x.real, 0.0) if abs(x.imag) < tiny else x) for x in r],
        dtype=complex,
    )
    return out[np.lexsort((out.imag, out.real))] if len(out) else out


def channel_states(lin: LinearModel, output: str, input_name: str, decoupled: bool) -> list[int]:
    """The states a channel is computed on (see the module docstring)."""
    out_long = output in LONG_OUTPUTS
    in_long = input_name in LONG_INPUTS
    if decoupled and out_long == in_long:
        states = list(LONGITUDINAL if out_long else LATERAL)
    else:
        states = list(range(9))
    if output == "h":
        states.append(D)
    return sorted(states)


def transfer_function(
    lin: LinearModel, output: str, input_name: str, decoupled: bool | None = None
) -> TransferFunction:
    """G(s) of ``output`` to ``input_name`` (see the module docstring)."""
    if decoupled is None:
        decoupled = split(lin).decoupled
    j = lin.input_index(input_name)
    idx = channel_states(lin, output, input_name, decoupled)
    c = output_row(lin, output)[idx]
    return from_state_space(lin.A[np.ix_(idx, idx)], lin.B[idx, j], c, output, input_name)


def channel_transfer_functions(lin: LinearModel) -> dict[str, TransferFunction]:
    """Every channel of ``CHANNELS`` whose input the model has, by "output/input"."""
    decoupled = split(lin).decoupled
    out = {}
    for output, input_name in CHANNELS:
        if lin.has_input(input_name):
            tf = transfer_function(lin, output, input_name, decoupled)
            out[tf.key] = tf
    return out


NEGLIGIBLE = 1e-9  # a channel below this fraction of its input's largest is round-off


def negligible_channels(tfs: dict[str, TransferFunction]) -> set[str]:
    """Keys of the channels whose response is round-off (or exactly zero).

    |G(jw)| is taken on one log grid spanning three decades beyond every pole and zero
    of all channels; a channel whose largest |G| is below ``NEGLIGIBLE`` times that of
    the largest channel with the same input (psi/da and beta/da of an axisymmetric
    rocket, about 1e-18 of phi/da) has no path from its input in this model.
    """
    mags = [abs(x) for tf in tfs.values() for x in (*tf.poles, *tf.zeros) if abs(x) > 1e-9]
    lo, hi = (min(mags) * 1e-3, max(mags) * 1e3) if mags else (1e-3, 1e3)
    jw = 1j * np.logspace(np.log10(lo), np.log10(hi), 61)
    size = {}
    for key, tf in tfs.items():
        if tf.gain == 0.0:
            size[key] = 0.0
            continue
        mag = np.full(jw.shape, abs(tf.gain))
        for z in tf.zeros:
            mag = mag * np.abs(jw - z)
        for p in tf.poles:
            mag = mag / np.maximum(np.abs(jw - p), 1e-300)
        size[key] = float(np.max(mag))
    out = set()
    for key, tf in tfs.items():
        peers = [size[k] for k, t in tfs.items() if t.input == tf.input]
        if size[key] <= NEGLIGIBLE * max(peers, default=0.0) or size[key] == 0.0:
            out.add(key)
    return out

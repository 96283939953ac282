"""Bode data, gain and phase margins (errata 15) and the root locus of a proportional loop.

For the loop L(s) = k G(s) closed by delta = -k e (eq 160): the gain margin is
1 / |L(j w_180)| at a phase crossover (angle L = -180 deg mod 360), the phase margin
180 deg + angle L(j w_c) at a gain crossover (|L| = 1). The phase is summed from the
factors, angle k + sum angle(jw - z) - sum angle(jw - p), so it is continuous in w with no
unwrapping. Crossovers are bracketed on a log grid and refined with Brent's method.
With several crossovers the smallest margins are reported (gain margin nearest 0 dB).
Margins alone mislead when G has poles in the right half plane (a rocket's slow
pitch-drift or spiral pole): the Nyquist criterion then wants encirclements, so the
open-loop unstable pole count and the stability of the closed loop (its poles) are
reported beside them.
Implemented on numpy/scipy (python-control is not a dependency).

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from dynamics.linear.transfer import TransferFunction

FLOOR_RAD_S = 1e-3  # crossovers below this are the drift poles', no loop closes there


@dataclass(frozen=True)
class Crossover:
    """One crossover: ``kind`` "gain" (|L| = 1, ``margin`` the phase margin in deg) or
    "phase" (angle L = -180, ``margin`` the gain margin in dB); ``design`` marks the gain
    crossover the loop gain was chosen for."""

    kind: str
    rad_s: float
    margin: float | None
    design: bool = False


@dataclass(frozen=True)
class Margins:
    """Margins of k G(s). None where there is no crossover (infinite margin).

    With a ``design_rad_s``, the phase margin is that of the gain crossover nearest it
    (the design crossover), else the smallest; with a ``floor_rad_s``, crossovers below
    it are left out (``below_floor`` counts them). ``crossovers``: every one kept, the
    design crossover first, then by frequency. ``disk_margin``: the balanced disk margin
    alpha (module docstring), 0 when the closed loop is unstable.
    """

    loop_gain: float
    gain_margin: float | None
    gain_margin_db: float | None
    phase_crossover_rad_s: float | None
    phase_margin_deg: float | None
    gain_crossover_rad_s: float | None
    open_loop_unstable_poles: int
    closed_loop_stable: bool
    crossovers: tuple[Crossover, ...] = ()
    below_floor: int = 0
    floor_rad_s: float | None = None
    design_rad_s: float | None = None
    disk_margin: float | None = None

    @property
    def disk_gain_margin_db(self) -> float | None:
        """The disk's gain margin, 20 log10((1 + a/2) / (1 - a/2)) (None: unbounded)."""
        a = self.disk_margin
        if a is None or a >= 2.0 * (1.0 - 1e-9):  # round-off of an all-pass 2
            return None
        return 20.0 * math.log10((1.0 + a / 2.0) / (1.0 - a / 2.0))

    @property
    def disk_phase_margin_deg(self) -> float | None:
        """The disk's phase margin, 2 atan(a / 2) in degrees."""
        return (
            None
            if self.disk_margin is None
            else math.degrees(2.0 * math.atan(self.disk_margin / 2.0))
        )


def _s_plane(tf: TransferFunction, roots) -> list[complex]:
    """The roots as s-plane frequencies (ln z / dt for a discrete G(z); z = 0 left out)."""
    if tf.dt is None:
        return [complex(r) for r in roots]
    return [complex(np.log(r)) / tf.dt for r in roots if abs(r) > 1e-12]


def frequency_range(tf: TransferFunction) -> tuple[float, float]:
    """A frequency range (rad/s) two decades either side of the poles and zeros (for a
    discrete G(z), of their s-plane equivalents, and up to the Nyquist frequency)."""
    mags = [abs(x) for x in _s_plane(tf, (*tf.poles, *tf.zeros)) if abs(x) > 1e-9]
    lo, hi = (1e-2, 1e2) if not mags else (1e-2 * min(mags), 1e2 * max(mags))
    if tf.dt is not None:
        hi = math.pi / tf.dt
        lo = min(lo, 1e-3 * hi)
    return lo, hi


def is_stable_root(tf: TransferFunction, r: complex) -> bool:
    """Re r < 0 (continuous) or |r| < 1 (discrete)."""
    return bool(r.real < 0.0) if tf.dt is None else bool(abs(r) < 1.0)


def loop_frequency_range(tf: TransferFunction, k: float = 1.0) -> tuple[float, float]:
    """``frequency_range`` widened by decades until it holds every gain crossover of k G.

    A high-gain loop (roll rate to aileron, say) crosses 0 dB far above its last pole:
    while the asymptote beyond an end still heads for |L| = 1, that end moves out.
    """
    lo, hi = frequency_range(tf)
    if tf.dt is not None:  # the response is periodic: nothing beyond the Nyquist frequency
        return lo, hi
    at_origin = sum(abs(z) <= 1e-9 for z in tf.zeros) - sum(abs(p) <= 1e-9 for p in tf.poles)
    excess = len(tf.poles) - len(tf.zeros)  # |L| ~ w^-excess far above the singularities
    for _ in range(30):
        m = _magnitude_at(tf, lo, k)
        if not ((at_origin > 0 and m > 1.0) or (at_origin < 0 and m < 1.0)):
            break
        lo /= 10.0
    for _ in range(30):
        m = _magnitude_at(tf, hi, k)
        if not ((excess > 0 and m > 1.0) or (excess < 0 and m < 1.0)):
            break
        hi *= 10.0
    return lo, hi


def _point(tf: TransferFunction, w) -> np.ndarray:
    """Where the frequency response is taken: jw, or e^(jw dt) for a discrete G(z)."""
    jw = 1j * np.asarray(w, dtype=float)
    return jw if tf.dt is None else np.exp(jw * tf.dt)


def phase_deg(tf: TransferFunction, w: np.ndarray, k: float = 1.0) -> np.ndarray:
    """Continuous phase of k G(jw) (or k G(e^(jw dt))) in degrees."""
    x = _point(tf, w)
    ph = np.full(x.shape, 0.0 if k * tf.gain >= 0.0 else -180.0)
    for z in tf.zeros:
        ph += _factor_angle(tf, np.asarray(w, dtype=float), x, z)
    for p in tf.poles:
        ph -= _factor_angle(tf, np.asarray(w, dtype=float), x, p)
    return ph


def _factor_angle(tf: TransferFunction, w: np.ndarray, x: np.ndarray, r: complex) -> np.ndarray:
    """angle(x - r) in degrees, continuous along the frequency axis.

    Continuous time: for Re r < 0, jw - r has a positive real part (the principal angle
    is continuous); for Re r > 0, r - jw has, and angle(jw - r) = angle(r - jw) +- 180
    (the sign of Im r, so that a conjugate pair starts at 0 and a real root at 180).
    Discrete: with |r| < 1, x - r = x (1 - r/x) and 1 - r/x has a positive real part;
    with |r| > 1, x - r = -r (1 - x/r) likewise. Only a root on the imaginary axis (the
    unit circle) makes the phase step, by 180 deg: there it truly does.
    """
    if tf.dt is None:
        if r.real > 0.0:
            return np.degrees(np.angle(r - x)) + (180.0 if r.imag >= 0.0 else -180.0)
        return np.degrees(np.angle(x - r))
    if abs(r) < 1.0:
        return np.degrees(w * tf.dt + np.angle(1.0 - r / x))
    if abs(r) > 1.0:
        return np.degrees(np.angle(-r) + np.angle(1.0 - x / r))
    return np.degrees(np.angle(x - r))


def magnitude(tf: TransferFunction, w: np.ndarray, k: float = 1.0) -> np.ndarray:
    """|k G(jw)| (or |k G(e^(jw dt))|), from the factored form."""
    jw = _point(tf, w)
    mag = np.full(jw.shape, abs(k * tf.gain))
    for z in tf.zeros:
        mag = mag * np.abs(jw - z)
    for p in tf.poles:
        mag = mag / np.abs(jw - p)
    return mag


def _magnitude_at(tf: TransferFunction, w: float, k: float) -> float:
    return float(magnitude(tf, np.array([w]), k)[0])


def bode(
    tf: TransferFunction, w: np.ndarray | None = None, k: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w rad/s, magnitude dB, phase deg) of k G(jw) on ``w`` (default: 400 log points)."""
    if w is None:
        lo, hi = loop_frequency_range(tf, k)
        w = np.logspace(math.log10(lo), math.log10(hi), 400)
    mag = magnitude(tf, w, k)
    with np.errstate(divide="ignore"):
        db = 20.0 * np.log10(mag)
    return w, db, phase_deg(tf, w, k)


def _roots(f, w: np.ndarray, values: np.ndarray, ok) -> list[float]:
    out = []
    for i in range(len(w) - 1):
        a, b = values[i], values[i + 1]
        if a == 0.0:
            out.append(float(w[i]))
        elif a * b < 0.0 and ok(i):
            out.append(brentq(f, w[i], w[i + 1], xtol=1e-14 * w[i], rtol=1e-13))
    return out


def _wrapped(ph: np.ndarray) -> np.ndarray:
    return (ph + 180.0 + 180.0) % 360.0 - 180.0  # phase + 180 wrapped to [-180, 180)


def crossovers(
    tf: TransferFunction, k: float = 1.0, points: int = 4000
) -> tuple[list[float], list[float]]:
    """(every gain crossover |k G| = 1, every phase crossover angle k G = -180 mod 360),
    in rad/s, ascending."""
    lo, hi = loop_frequency_range(tf, k)
    w = np.logspace(math.log10(lo), math.log10(hi), points)

    def log_mag(x: float) -> float:
        return float(np.log(max(_magnitude_at(tf, x, k), 1e-300)))

    mags = np.log(np.maximum(magnitude(tf, w, k), 1e-300))
    gains = _roots(log_mag, w, mags, lambda i: True)
    ph_w = _wrapped(phase_deg(tf, w, k))

    def phase_f(x: float) -> float:
        return float(_wrapped(phase_deg(tf, np.array([x]), k))[0])

    # a sign change of the wrapped phase is a crossover only where it is small (not a wrap)
    phases = _roots(phase_f, w, ph_w, lambda i: abs(ph_w[i]) < 90.0 and abs(ph_w[i + 1]) < 90.0)
    return gains, phases


def margins(
    tf: TransferFunction,
    k: float = 1.0,
    points: int = 4000,
    design_rad_s: float | None = None,
    floor_rad_s: float | None = None,
) -> Margins:
    """Gain and phase margins of the loop k G(s) (module docstring; ``Margins``)."""
    gains, phases = crossovers(tf, k, points)
    floor = 0.0 if floor_rad_s is None else floor_rad_s
    below = sum(1 for x in (*gains, *phases) if x < floor)
    gains = [x for x in gains if x >= floor]
    phases = [x for x in phases if x >= floor]
    gm = gm_db = w180 = None
    gms = []
    for x in phases:
        m = _magnitude_at(tf, x, k)
        gms.append((1.0 / m, x) if m > 0.0 else (None, x))
    cand = [c for c in gms if c[0] is not None]
    if cand:
        gm, w180 = min(cand, key=lambda c: abs(math.log(c[0])))
        gm_db = 20.0 * math.log10(gm)
    pm = wc = None
    pms = [(float(_wrapped(phase_deg(tf, np.array([x]), k))[0]), x) for x in gains]
    design = None
    if pms:
        if design_rad_s is not None:
            design = min(pms, key=lambda c: abs(math.log(c[1] / design_rad_s)))
            pm, wc = design
        else:
            pm, wc = min(pms, key=lambda c: c[0])
    listed = [Crossover("gain", x, m, (m, x) == design) for m, x in pms]
    listed += [Crossover("phase", x, None if g is None else 20.0 * math.log10(g)) for g, x in gms]
    listed.sort(key=lambda c: (not c.design, c.rad_s))
    unstable = sum(1 for p in tf.poles if not is_stable_root(tf, p) and _off_boundary(tf, p))
    stable = all(is_stable_root(tf, p) for p in closed_loop_poles(tf, k))
    disk = disk_margin(tf, k, points) if stable else 0.0
    return Margins(
        k,
        gm,
        gm_db,
        w180,
        pm,
        wc,
        unstable,
        stable,
        tuple(listed),
        below,
        floor_rad_s,
        design_rad_s,
        disk,
    )


def disk_margin(tf: TransferFunction, k: float = 1.0, points: int = 4000) -> float:
    """The balanced disk margin alpha = 2 / max_w |(1 - L) / (1 + L)| of L = k G, for a
    stable closed loop: every simultaneous gain and phase change inside the disk
    (gain in [(1 - a/2)/(1 + a/2), (1 + a/2)/(1 - a/2)], phase within 2 atan(a/2)) keeps
    it stable. Taken on the loop's frequency grid and refined at the peak."""
    from scipy.optimize import minimize_scalar

    lo, hi = loop_frequency_range(tf, k)
    lw = np.linspace(math.log10(lo), math.log10(hi), points)

    def size(x: float) -> float:
        w = np.array([10.0**x])
        ell = magnitude(tf, w, k) * np.exp(1j * np.radians(phase_deg(tf, w, k)))
        return float(np.abs((1.0 - ell) / (1.0 + ell))[0])

    w = 10.0**lw
    ell = magnitude(tf, w, k) * np.exp(1j * np.radians(phase_deg(tf, w, k)))
    with np.errstate(divide="ignore", invalid="ignore"):
        vals = np.abs((1.0 - ell) / (1.0 + ell))
    vals = np.nan_to_num(vals, nan=np.inf)
    i = int(np.argmax(vals))
    peak = float(vals[i])
    if math.isfinite(peak) and 0 < i < len(lw) - 1:
        r = minimize_scalar(
            lambda x: -size(x),
            bounds=(lw[i - 1], lw[i + 1]),
            method="bounded",
            options={"xatol": 1e-10},
        )
        peak = max(peak, -float(r.fun))
    return 0.0 if not math.isfinite(peak) or peak == 0.0 else 2.0 / peak


def _off_boundary(tf: TransferFunction, p: complex) -> bool:
    return p.real != 0.0 if tf.dt is None else abs(p) != 1.0


def feedback_sign(tf: TransferFunction) -> float:
    """The sign of k for which delta = -k y is negative feedback where a loop is closed.

    At the frequency of the channel's fastest pole, a left-half-plane root looks like s or
    like a positive constant either way; only the gain and the real right-half-plane roots
    beyond that frequency (the canards' non-minimum-phase zero of alpha/de, say) flip the
    sign. Low-frequency roots (a pitch-drift pole) do not count: a loop is not closed there.
    """
    w_fast = max([abs(p) for p in tf.poles] + [1e-9])
    sign = 1.0 if tf.gain >= 0.0 else -1.0
    for r in (*tf.zeros, *tf.poles):
        if abs(r.imag) <= 1e-12 * max(abs(r), 1.0) and r.real > 0.0 and abs(r) > w_fast:
            sign = -sign
    return sign


def locus_gains(tf: TransferFunction, k_max: float, max_step: float, limit: int = 6000):
    """Gains 0 .. ``k_max`` (sign included) refined until no closed-loop pole moves more
    than ``max_step`` between neighbours (or ``limit`` gains): smooth break-aways."""
    g = list(np.concatenate([[0.0], np.logspace(-5, 0, 200) * k_max]))
    poles = [closed_loop_poles(tf, float(x)) for x in g]
    for _ in range(12):
        out_g, out_p, added = [g[0]], [poles[0]], 0
        for i in range(1, len(g)):
            a, b = poles[i - 1], poles[i]
            jump = max(np.min(np.abs(b[:, None] - a[None, :]), axis=1), default=0.0)
            if jump > max_step and len(g) + added < limit:
                mid = 0.5 * (g[i - 1] + g[i])
                out_g.append(mid)
                out_p.append(closed_loop_poles(tf, float(mid)))
                added += 1
            out_g.append(g[i])
            out_p.append(b)
        g, poles = out_g, out_p
        if not added:
            break
    return np.array(g)


def closed_loop_poles(tf: TransferFunction, k: float) -> np.ndarray:
    """Roots of den(s) + k num(s): the poles of the loop closed by delta = -k y."""
    n = max(len(tf.den), len(tf.num))
    den = np.pad(tf.den, (n - len(tf.den), 0))
    num = np.pad(tf.num, (n - len(tf.num), 0))
    return np.roots(den + k * num)


def root_locus(tf: TransferFunction, gains: np.ndarray) -> np.ndarray:
    """Closed-loop poles (one row per gain), each branch kept in its column."""
    rows = []
    prev = None
    for k in gains:
        r = closed_loop_poles(tf, float(k))
        if prev is not None and len(r) == len(prev):
            ordered = np.empty_like(r)
            free = list(range(len(r)))
            for i, p in enumerate(prev):
                j = min(free, key=lambda m: abs(r[m] - p))
                ordered[i] = r[j]
                free.remove(j)
            r = ordered
        rows.append(r)
        prev = r
    return np.array(rows)


# the loops a designer closes first: rates (inner) and attitudes (outer), by plane
RATE_LOOPS = {
    "q/de": "short period",
    "r/dr": "weathercock",
    "p/da": "roll",
    "q/tvc_pitch": "short period",
    "r/tvc_yaw": "weathercock",
}
ATTITUDE_LOOPS = {
    "theta/de": "q/de",
    "psi/dr": "r/dr",
    "phi/da": "p/da",
    "theta/tvc_pitch": "q/tvc_pitch",
    "psi/tvc_yaw": "r/tvc_yaw",
}
RATE_BANDWIDTH = 2.0  # rate-loop crossover at this multiple of its plane's fast-mode wn
OUTER_SEPARATION = 3.0  # attitude-loop crossover this many times below the rate loop's


@dataclass(frozen=True)
class DesignGain:
    """A loop gain and the rule it came from."""

    k: float
    crossover_rad_s: float
    rule: str


def design_gain(tf: TransferFunction, w_c: float) -> float:
    """The gain k (of the sign ``feedback_sign``) with |k G(j w_c)| = 1."""
    return feedback_sign(tf) / _magnitude_at(tf, w_c, 1.0)


def design_loop_gains(
    tfs: dict[str, TransferFunction], found, magnitude_of=None
) -> dict[str, DesignGain]:
    """Gains for the rate and attitude loops, each placing the loop's gain crossover at a
    stated frequency: a rate loop at ``RATE_BANDWIDTH`` times the natural frequency of its
    plane's fast mode (short period for q/de, weathercock for r/dr, the roll pole for
    p/da: above a lightly damped resonance, so that it crosses 0 dB once there), an
    attitude loop ``OUTER_SEPARATION`` times lower. ``found`` is the list of modes.
    ``magnitude_of(key, w, inner)``: |G(jw)| of the loop as flown (servo, delay, hold;
    ``inner`` the (key, k) of the rate loop an attitude loop is closed around, or None),
    so that the crossover is where it is flown; default the plant's. The sign is the
    plant's."""

    def gain_at(key: str, w_c: float, inner=None) -> float:
        if magnitude_of is None:
            return design_gain(tfs[key], w_c)
        return feedback_sign(tfs[key]) / magnitude_of(key, w_c, inner)

    wn = {}
    for m in found:
        base = m.name.split(" (")[0]
        if base in RATE_LOOPS.values() and m.wn_rad_s > 0.0:
            wn[base] = max(wn.get(base, 0.0), m.wn_rad_s)
    out = {}
    for key, mode in RATE_LOOPS.items():
        if key in tfs and tfs[key].gain != 0.0 and mode in wn:
            w_c = RATE_BANDWIDTH * wn[mode]
            out[key] = DesignGain(
                gain_at(key, w_c),
                w_c,
                f"crossover {w_c:.3g} rad/s = {RATE_BANDWIDTH:g} x the {mode} wn",
            )
    for key, inner in ATTITUDE_LOOPS.items():
        if key in tfs and tfs[key].gain != 0.0 and inner in out:
            w_c = out[inner].crossover_rad_s / OUTER_SEPARATION
            out[key] = DesignGain(
                gain_at(key, w_c, (inner, out[inner].k)),
                w_c,
                f"crossover {w_c:.3g} rad/s = 1/{OUTER_SEPARATION:g} of the {inner} loop's",
            )
    return out

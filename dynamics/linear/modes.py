"""Natural modes: the eigenvalues of the reported 12-state A, named from their eigenvectors.

Every mode is an eigenvalue of the full A, position states included (errata 14; the
altitude feeds back through density, which moves the slow speed and pitch-drift modes):
natural frequency |lambda|, damping ratio -Re(lambda) / |lambda|, time constant
-1 / Re(lambda) (negative when the mode diverges), time to half (stable) or to double
(unstable) amplitude ln 2 / |Re(lambda)|. Each is named from the dominant states of its
eigenvector (velocities over V0, rates over |lambda| and altitude times |lambda| / V0 make
every entry an angle); a repeated eigenvalue (for an axisymmetric rocket the short period
and the weathercock) has its eigenspace split into vectors that each live on as few states
as possible. The north and east position integrators (eigenvalue 0, pure position) are
left out. Beside each mode, labelled as approximations: the eigenvalue of the subsystem
it belongs to (the 4- or 5-state block when the planes are decoupled, else the 9-state
rigid-body block; no altitude feedback), and the closed forms of errata 24 from the same
model's entries:

    short period   wn ~ sqrt(-u0 M_w),  zeta ~ -(M_q + Z_w) / (2 wn)
    weathercock    wn ~ sqrt(u0 N_v),   zeta ~ -(N_r + Y_v) / (2 wn)
    roll           tau ~ -1 / L_p
    pitch drift    lambda ~ g sin(gamma) / V (gravity turns the flight path)
    spiral         lambda ~ g sin(gamma) / V, its yaw-plane twin (0 in level flight,
                   where errata 24's axisymmetric L_v ~ 0 gives lambda ~ 0)

See docs/equations.md for the equations and errata cited here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from dynamics.linear.statespace import (
    LATERAL,
    LONGITUDINAL,
    PHI_X,
    PHI_Y,
    PHI_Z,
    D,
    E,
    LinearModel,
    N,
    P,
    Q,
    R,
    U,
    V,
    W,
)
from dynamics.linear.subsystems import split

ZERO = 1e-6  # |lambda| (1/s) below which a mode is a neutral (integrator) mode


@dataclass(frozen=True)
class Mode:
    """One mode (a complex pair appears once, with Im >= 0)."""

    name: str
    subsystem: str
    eigenvalue: complex
    wn_rad_s: float
    zeta: float
    tau_s: float | None
    time_to_half_s: float | None
    time_to_double_s: float | None
    approx_wn_rad_s: float | None = None
    approx_zeta: float | None = None
    approx_tau_s: float | None = None
    approx_eigenvalue: complex | None = None  # closed form given as an eigenvalue (spiral)
    subsystem_eigenvalue: complex | None = None  # of the block without altitude feedback

    @property
    def oscillatory(self) -> bool:
        """Whether the mode is an oscillation (the upper of a complex pair)."""
        return self.eigenvalue.imag > 0.0


def figures(lam: complex) -> tuple[float, float, float | None, float | None, float | None]:
    """(wn, zeta, tau, time to half, time to double) of eigenvalue ``lam``."""
    wn = abs(lam)
    zeta = -lam.real / wn if wn > 0.0 else 1.0
    if lam.real == 0.0:
        return wn, zeta, None, None, None
    tau = -1.0 / lam.real
    t = math.log(2.0) / abs(lam.real)
    return wn, zeta, tau, (t if lam.real < 0.0 else None), (t if lam.real > 0.0 else None)


_Approx = tuple[float | None, float | None, float | None, complex | None]


def _approximations(lin: LinearModel) -> dict[str, _Approx]:
    a = lin.A
    u0 = lin.condition.airspeed
    out: dict[str, _Approx] = {}
    for name, k, c in (
        ("short period", -u0 * a[Q, W], a[Q, Q] + a[W, W]),
        ("weathercock", u0 * a[R, V], a[R, R] + a[V, V]),
    ):
        if k > 0.0:
            wn = math.sqrt(k)
            out[name] = (wn, -c / (2.0 * wn), None, None)
    if a[P, P] < 0.0:
        out["roll"] = (None, None, -1.0 / a[P, P], None)
    c = lin.condition
    drift = complex(c.gravity * math.sin(c.pitch - c.alpha) / max(u0, 1.0), 0.0)
    out["pitch drift"] = (None, None, None, drift)
    out["spiral"] = (None, None, None, drift)
    return out


# scaled eigenvector groups: velocities over V0 and rates over |lambda| are angles; the
# altitude goes with the speed (in climb d' = -u: the speed and altitude modes share them)
_LONG_GROUPS = {"speed": (U, D), "heave": (W,), "pitch": (Q, PHI_Y)}
_LAT_GROUPS = {"sideslip": (V,), "roll": (P, PHI_X), "yaw": (R, PHI_Z)}
_LONG_STATES = (*LONGITUDINAL, D)


def _weights(vec: np.ndarray, states: tuple[int, ...], lam: complex, v0: float) -> dict[int, float]:
    out = {}
    for k, i in enumerate(states):
        x = abs(vec[k])
        if i in (U, V, W):
            x /= v0
        elif i in (P, Q, R):
            x /= max(abs(lam), ZERO)
        elif i > PHI_Z:  # position: metres times |lambda| / V0
            x *= max(abs(lam), ZERO) / v0
        out[i] = x * x
    return out


def _scale(v0: float) -> np.ndarray:
    return np.array([1.0 / v0] * 3 + [1.0] * 6 + [1.0 / v0] * 3)


def _separate_repeated(eigs: np.ndarray, vecs: np.ndarray, v0: float) -> np.ndarray:
    """Eigenvectors with each repeated eigenvalue's eigenspace split state by state.

    For a cluster of equal eigenvalues any basis of the eigenspace is as good to the
    solver, which may mix, say, the pitch-plane and yaw-plane short periods. Within the
    cluster (scaled coordinates) the basis that diagonalises diag(1, 2, ..., n) holds
    vectors living on as few states as possible: one per plane when they are decoupled.
    """
    n = len(eigs)
    out = vecs.copy()
    radius = max(float(np.max(np.abs(eigs))), 1.0)
    tol = 1e-9 * radius
    scale = _scale(v0)[:n]
    done = np.zeros(n, dtype=bool)
    for k in range(n):
        if done[k]:
            continue
        members = [j for j in range(n) if not done[j] and abs(eigs[j] - eigs[k]) <= tol]
        done[members] = True
        if len(members) < 2:
            continue
        basis = vecs[:, members] * scale[:, None]
        u, sv, _ = np.linalg.svd(basis, full_matrices=False)
        rank = int(np.sum(sv > 1e-8 * sv[0]))
        q = u[:, :rank]
        m = q.conj().T @ np.diag(np.arange(1.0, n + 1.0)) @ q
        _, c = np.linalg.eigh(m)
        new = (q @ c) / scale[:, None]
        for i, j in enumerate(members):
            out[:, j] = new[:, min(i, rank - 1)]
    return out


def _classify(
    eigs: np.ndarray, vecs: np.ndarray, states: tuple[int, ...], v0: float
) -> list[tuple[str, str, complex]]:
    """(name, subsystem, eigenvalue) for the eigenvalues of a block over ``states``.

    Eigenvectors that live on the north and east positions alone are skipped.
    """
    items = []
    for k, lam in enumerate(eigs):
        if lam.imag < 0.0:
            continue
        w = _weights(vecs[:, k], states, complex(lam), v0)
        long_w = sum(x for i, x in w.items() if i in _LONG_STATES)
        lat_w = sum(x for i, x in w.items() if i in LATERAL)
        if long_w + lat_w <= 1e-12 * sum(w.values()):
            continue
        sub = "longitudinal" if long_w >= lat_w else "lateral"
        groups = _LONG_GROUPS if sub == "longitudinal" else _LAT_GROUPS
        dom = max(groups, key=lambda g: sum(w.get(i, 0.0) for i in groups[g]))
        items.append((complex(lam), sub, dom))
    named = []
    for sub, osc_names in (
        ("longitudinal", ("short period", "phugoid")),
        ("lateral", ("weathercock", "lateral oscillation")),
    ):
        mine = [it for it in items if it[1] == sub]
        osc = sorted((it for it in mine if it[0].imag > 0.0), key=lambda it: -abs(it[0]))
        real = sorted((it for it in mine if it[0].imag <= 0.0), key=lambda it: -abs(it[0]))
        for j, (lam, _, _) in enumerate(osc):
            named.append((osc_names[min(j, 1)], sub, lam))
        fast_free = not osc  # an overdamped short period / weathercock shows as two reals
        overdamped = 0
        rolled = spiral = speed = False
        for lam, _, dom in real:
            if sub == "longitudinal":
                if dom == "speed":
                    name = "altitude" if speed else "speed"
                    speed = True
                elif fast_free and overdamped < 2 and abs(lam) > ZERO:
                    name = "short period (overdamped)"
                    overdamped += 1
                else:
                    name = "pitch drift"
            elif dom == "roll":
                name = "roll" if not rolled and abs(lam) > ZERO else "roll angle"
                rolled = True
            elif fast_free and overdamped < 2 and abs(lam) > ZERO and dom != "yaw":
                name = "weathercock (overdamped)"
                overdamped += 1
            else:
                name = "heading drift" if spiral else "spiral"
                spiral = True
            named.append((name, sub, lam))
    return named


_PATH = (Q, PHI_Y, N, E)  # a gravity turn: pitch attitude and the horizontal path


def _name_pitch_drift(
    named: list[tuple[str, str, complex]],
    eigs: np.ndarray,
    vecs: np.ndarray,
    v0: float,
    closed_form: float,
) -> list[tuple[str, str, complex]]:
    """The longitudinal slow modes renamed from their eigenvectors and the closed form.

    The pitch drift is the gravity turning the flight path: its eigenvector lives on the
    pitch attitude and the horizontal position, and |lambda| ~ g sin(gamma) / V. Near
    apogee it merges with the speed mode into a complex pair, which ordering by size
    called the phugoid while a slow real mode got the drift's name. Of the longitudinal
    modes other than the short period, the one with the largest share of its (scaled)
    eigenvector on (q, theta, n, e), weighted by 1 / (1 + |ln(|lambda| / closed form)|),
    is the pitch drift ("(oscillatory)" when complex); a real mode that had the name
    becomes the speed (or altitude) mode, a complex one the phugoid.
    """
    if closed_form <= ZERO:
        return named
    n = len(eigs)
    best, score = None, 0.1  # below a tenth no mode looks like a drift
    for i, (name, sub, lam) in enumerate(named):
        if sub != "longitudinal" or name.startswith("short period") or abs(lam) <= ZERO:
            continue
        k = int(np.argmin(np.abs(eigs - lam)))
        w = _weights(vecs[:, k], tuple(range(n)), lam, v0)
        share = sum(w.get(j, 0.0) for j in _PATH) / max(sum(w.values()), 1e-300)
        sc = share / (1.0 + abs(np.log(abs(lam) / closed_form)))
        if sc > score:
            best, score = i, sc
    if best is None:
        return named
    out = []
    speed = any(nm == "speed" for nm, sub, _ in named if sub == "longitudinal")
    for i, (name, sub, lam) in enumerate(named):
        if i == best:
            name = "pitch drift" + (" (oscillatory)" if lam.imag > 0.0 else "")
        elif sub == "longitudinal" and name.startswith("pitch drift"):
            name = "altitude" if speed else "speed"
            speed = True
        out.append((name, sub, lam))
    return out


def _subsystem_eigenvalues(lin: LinearModel) -> dict[str, np.ndarray]:
    """Eigenvalues of the blocks without altitude feedback, by subsystem."""
    parts = split(lin)
    if parts.decoupled:
        return {
            "longitudinal": np.linalg.eigvals(parts.longitudinal.A),
            "lateral": np.linalg.eigvals(parts.lateral.A),
        }
    rigid = np.linalg.eigvals(lin.A[:9, :9])
    return {"longitudinal": rigid, "lateral": rigid}


def _match(named: list[tuple[str, str, complex]], sub_eigs: dict[str, np.ndarray]) -> list:
    """The subsystem eigenvalue nearest each mode, one to one within a subsystem."""
    out: list[complex | None] = [None] * len(named)
    for sub, pool in sub_eigs.items():
        rows = [i for i, it in enumerate(named) if it[1] == sub]
        cand = [complex(z) for z in pool if z.imag >= 0.0]
        if not rows or not cand:
            continue
        cost = np.array([[abs(named[i][2] - z) for z in cand] for i in rows])
        r, c = linear_sum_assignment(cost)
        for ri, ci in zip(r, c, strict=True):
            out[rows[ri]] = cand[ci]
    return out


def modes(lin: LinearModel) -> list[Mode]:
    """The modes of ``lin``: eigenvalues of its full A, named from their eigenvectors."""
    v0 = max(lin.condition.airspeed, 1.0)
    eigs, vecs = np.linalg.eig(lin.A)
    vecs = _separate_repeated(eigs, vecs, v0)
    named = _classify(eigs, vecs, tuple(range(lin.A.shape[0])), v0)
    drift = _approximations(lin)["pitch drift"][3]
    named = _name_pitch_drift(named, eigs, vecs, v0, abs(drift) if drift is not None else 0.0)
    sub_lams = _match(named, _subsystem_eigenvalues(lin))
    approx = _approximations(lin)
    out = []
    for (name, sub, lam), sub_lam in zip(named, sub_lams, strict=True):
        wn, zeta, tau, half, double = figures(lam)
        aw, az, at, ae = approx.get(name.split(" (")[0], (None, None, None, None))
        out.append(Mode(name, sub, lam, wn, zeta, tau, half, double, aw, az, at, ae, sub_lam))
    out.sort(key=lambda m: (m.subsystem, -m.wn_rad_s))
    return out


def find_mode(found: list[Mode], name: str) -> Mode | None:
    """The first mode called ``name`` (or None)."""
    return next((m for m in found if m.name == name), None)

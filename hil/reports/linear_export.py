"""The linear model as a file a control engineer loads in one line (.mat or .json).

``export_model`` writes A, B, C, D, the names, the reference condition and state (body
rates included), the eigenvalues and eigenvectors and, with a rate, the ZOH model Ad, Bd
at dt; ``load_lti`` reads either file back as a ``scipy.signal.StateSpace`` (or a
python-control ``ss`` with ``library="control"``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hil.errors import UserError

STATE13 = ("n", "e", "d", "u", "v", "w", "q0", "q1", "q2", "q3", "p", "q", "r")


def model_arrays(lin, ref, names, c, d, dt: float | None) -> dict:
    """Everything exported, as numpy arrays and strings (the .mat variables)."""
    from dynamics.linear.loop import zoh

    eig, vec = np.linalg.eig(lin.A)
    cond = lin.condition
    out = {
        "A": lin.A,
        "B": lin.B,
        "C": c,
        "D": d,
        "state_names": list(lin.state_names),
        "input_names": list(lin.input_names),
        "output_names": list(names),
        "eigenvalues": eig,
        "eigenvectors": vec,
        "t": cond.t,
        "reference_state": np.array(ref.s),
        "reference_state_names": list(STATE13),
        "reference_rates": np.array(ref.s[10:13]),
        "airspeed": cond.airspeed,
        "mach": cond.mach,
        "qbar": cond.qbar,
        "alpha": cond.alpha,
        "beta": cond.beta,
        "altitude": cond.altitude,
        "mass": cond.mass,
        "x_cg": cond.x_cg,
        "thrust": cond.thrust,
    }
    if dt:
        ad, bd = zoh(lin.A, lin.B, dt)
        out.update({"dt": dt, "Ad": ad, "Bd": bd})
    return out


def export_report(arrays: dict, lever_arm) -> dict:
    """The keys the export adds to ``linearize --json``: C, D, output names, the
    reference state (rates included), eigenvalues and eigenvectors, the ZOH model."""
    vec = arrays["eigenvectors"]
    out = {
        "output_names": arrays["output_names"],
        "C": arrays["C"].tolist(),
        "D": arrays["D"].tolist(),
        "imu_lever_arm_m": list(lever_arm),
        "reference": {
            "state_names": list(STATE13),
            "state": arrays["reference_state"].tolist(),
            "rates_rad_s": arrays["reference_rates"].tolist(),
        },
        "eigenvalues": [[float(z.real), float(z.imag)] for z in arrays["eigenvalues"]],
        "eigenvectors": {"re": np.real(vec).tolist(), "im": np.imag(vec).tolist()},
        "discrete": None,
    }
    if "dt" in arrays:
        out["discrete"] = {
            "dt_s": arrays["dt"],
            "A": arrays["Ad"].tolist(),
            "B": arrays["Bd"].tolist(),
            "hold": "zero-order",
        }
    return out


def _jsonable(v):
    if isinstance(v, np.ndarray):
        if np.iscomplexobj(v):
            return {"re": np.real(v).tolist(), "im": np.imag(v).tolist()}
        return v.tolist()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def schedule_arrays(points, dt: float | None) -> dict:
    """A schedule's models stacked by breakpoint (time order), for ``export_model``."""
    from dynamics.linear.loop import zoh

    a = np.array([p.model.A for p in points])
    b = np.array([p.model.B for p in points])
    conds = [p.model.condition for p in points]
    out = {
        "A": a,
        "B": b,
        "t": np.array([c.t for c in conds]),
        "qbar": np.array([c.qbar for c in conds]),
        "mach": np.array([c.mach for c in conds]),
        "powered": np.array([1.0 if c.thrust > 0.0 else 0.0 for c in conds]),
        "state_names": list(points[0].model.state_names),
        "input_names": list(points[0].model.input_names),
        "events": [p.event or "-" for p in points],
    }
    if dt:
        pairs = [zoh(p.model.A, p.model.B, dt) for p in points]
        out.update(
            {"dt": dt, "Ad": np.array([x for x, _ in pairs]), "Bd": np.array([y for _, y in pairs])}
        )
    return out


def export_model(path: str, arrays: dict, formats=(".mat", ".json")) -> None:
    """Write ``arrays`` as .mat (scipy.io.savemat) or .json, by the file's extension."""
    p = Path(path)
    if p.suffix not in formats:
        raise UserError(f"--export {path}: expected a {' or '.join(formats)} file name")
    try:
        if p.suffix == ".mat":
            from scipy.io import savemat

            mat = {
                k: (np.array(v, dtype=object) if isinstance(v, list) else v)
                for k, v in arrays.items()
            }
            savemat(p, mat, do_compression=True)
        elif p.suffix == ".json":
            p.write_text(json.dumps({k: _jsonable(v) for k, v in arrays.items()}, indent=1) + "\n")
        else:
            raise UserError(f"--export {path}: expected a .mat or .json file name")
    except OSError as exc:
        raise UserError(f"cannot write {p}: {exc.strerror or exc}") from None


def load_model(path: str) -> dict:
    """The arrays of an exported .mat or .json (complex JSON arrays rebuilt)."""
    p = Path(path)
    if p.suffix == ".mat":
        from scipy.io import loadmat

        m = loadmat(p, squeeze_me=True)
        return {k: v for k, v in m.items() if not k.startswith("__")}
    raw = json.loads(p.read_text())
    out = {}
    for k, v in raw.items():
        if isinstance(v, dict) and set(v) == {"re", "im"}:
            out[k] = np.array(v["re"]) + 1j * np.array(v["im"])
        elif isinstance(v, list) and v and not isinstance(v[0], str):
            out[k] = np.array(v, dtype=float)
        else:
            out[k] = v
    return out


def load_lti(path: str, discrete: bool = False, library: str = "scipy"):
    """The exported model as an LTI object: ``scipy.signal.StateSpace`` (or, with
    ``library="control"``, ``control.ss``); ``discrete`` for the ZOH model at its dt."""
    m = load_model(path)
    a, b = (m["Ad"], m["Bd"]) if discrete else (m["A"], m["B"])
    c, d = np.atleast_2d(m["C"]), np.atleast_2d(m["D"])
    b = np.asarray(b).reshape(len(a), -1)
    if library == "control":
        import control

        return control.ss(a, b, c, d, float(m["dt"])) if discrete else control.ss(a, b, c, d)
    from scipy import signal

    if discrete:
        return signal.StateSpace(a, b, c, d, dt=float(m["dt"]))
    return signal.StateSpace(a, b, c, d)

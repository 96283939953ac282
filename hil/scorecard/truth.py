"""The truth of a run from its state log: altitude, vertical speed, position, attitude and
the flight phase (pad, boost, coast, descent, landed) of every tick."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PHASES = ("pad", "boost", "coast", "descent", "landed")
PAD, BOOST, COAST, DESCENT, LANDED = range(5)
LANDED_CODE = 3.0  # the state log's phase column: 3 landed


@dataclass
class Truth:
    """Per tick: session time, altitude and n/e from the first row, vertical speed (up),
    attitude quaternion (body to NED, w first), phase index into ``PHASES``."""

    t: np.ndarray
    alt: np.ndarray
    vz_up: np.ndarray
    n: np.ndarray
    e: np.ndarray
    q: np.ndarray
    phase: np.ndarray
    t_launch_s: float | None  # session time
    t_burnout_s: float | None
    t_apogee_s: float | None

    def at(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """The truth at session times ``t``: linear interpolation between ticks, the
        quaternion normalised after, the phase of the last tick at or before."""
        q = np.stack([np.interp(t, self.t, self.q[:, i]) for i in range(4)], axis=1)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1)
        return {
            "alt": np.interp(t, self.t, self.alt),
            "vz_up": np.interp(t, self.t, self.vz_up),
            "n": np.interp(t, self.t, self.n),
            "e": np.interp(t, self.t, self.e),
            "q": q,
            "phase": self.phase[i],
        }


def truth_from_state(columns: list[str], data: np.ndarray, events: list[dict]) -> Truth:
    """The truth from the state log and the events' burnout and apogee flight times."""
    c = {name: data[:, i] for i, name in enumerate(columns)}
    w, x, y, z = c["q0"], c["q1"], c["q2"], c["q3"]
    # third row of the body-to-NED rotation: the down component of the body velocity
    vd = (
        2.0 * (x * z - w * y) * c["u"]
        + 2.0 * (y * z + w * x) * c["v"]
        + (1.0 - 2.0 * (x * x + y * y)) * c["w"]
    )
    t = c["t_s"]
    launched = c["launched"] == 1.0
    t_launch = float(t[np.argmax(launched)]) if launched.any() else None
    tf = {
        e["event"]: e.get("t_flight_s") for e in events if e.get("event") in ("burnout", "apogee")
    }
    phase = np.full(len(t), PAD, dtype=int)
    if t_launch is not None:
        flight_t = c["t_flight_s"]
        phase[launched] = BOOST
        b, a = tf.get("burnout"), tf.get("apogee")
        if isinstance(b, (int, float)):
            phase[launched & (flight_t >= b)] = COAST
        if isinstance(a, (int, float)):
            phase[launched & (flight_t >= a)] = DESCENT
        phase[launched & (c["phase"] == LANDED_CODE)] = LANDED

    def session(key: str) -> float | None:
        v = tf.get(key)
        return None if t_launch is None or not isinstance(v, (int, float)) else t_launch + v

    return Truth(
        t=t,
        alt=-(c["d"] - c["d"][0]),
        vz_up=-vd,
        n=c["n"] - c["n"][0],
        e=c["e"] - c["e"][0],
        q=np.stack([w, x, y, z], axis=1),
        phase=phase,
        t_launch_s=t_launch,
        t_burnout_s=session("burnout"),
        t_apogee_s=session("apogee"),
    )

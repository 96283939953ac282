"""The flight computer's estimate from its own ULog (PX4 writes one every armed flight),
read with pyulog (the ``ulog`` extra): ``vehicle_local_position`` (x, y, z, vz,
xy_valid, z_valid), ``vehicle_attitude`` (q), ``vehicle_global_position`` (alt, when
there is no local position).

Time: a ULog's timestamps are µs of PX4's clock, which in lockstep is the HIL_SENSOR
time_usec the run sent; session t = (timestamp - time_base_us) / 1e6, exact to 1 µs.
Without lockstep a board's clock is its own, and this slice cannot align it yet.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hil.errors import UserError
from hil.scorecard.fc_track import (
    EST_POS_HORIZ_ABS,
    EST_POS_VERT_ABS,
    Alignment,
    FcTrack,
    Series,
)

TOPICS = ["vehicle_local_position", "vehicle_attitude", "vehicle_global_position"]


def _topic(ulog, name: str) -> dict | None:
    """The first instance (multi_id 0 first) of a topic's data, or None."""
    found = sorted((d for d in ulog.data_list if d.name == name), key=lambda d: d.multi_id)
    return found[0].data if found else None


def read_ulog_track(path: Path, time_base_us: int | None, lockstep: bool) -> FcTrack:
    """The FC's estimate from a ULog, on the run's session clock."""
    try:
        from pyulog import ULog
    except ImportError:
        raise UserError("--ulog needs pyulog: pip install 'rocket-hil[ulog]'") from None
    if not path.is_file():
        raise UserError(f"--ulog {path}: no such file")
    if not lockstep or time_base_us is None:
        raise UserError(
            f"--ulog {path}: the run was not in lockstep, so the flight computer's clock is "
            "its own; aligning a ULog with a real-time run is not yet available (score its "
            "telemetry instead: leave out --ulog)"
        )
    try:
        ulog = ULog(str(path), TOPICS)
    except Exception as exc:  # pyulog raises bare exceptions on corrupt files
        raise UserError(f"--ulog {path}: not a readable ULog ({exc})") from None

    def t_of(d: dict) -> np.ndarray:
        return (d["timestamp"].astype(np.int64) - int(time_base_us)) * 1e-6

    empty1 = Series(np.zeros(0), np.zeros(0))
    lpos, att, gpos = (_topic(ulog, n) for n in TOPICS)
    alt = vz = ne = status = empty1
    alt_src = "none"
    if lpos is not None:
        t = t_of(lpos)
        alt, alt_src = Series(t, -lpos["z"].astype(float)), "vehicle_local_position.z"
        if "vz" in lpos:
            vz = Series(t, -lpos["vz"].astype(float))
        if "x" in lpos and "y" in lpos:
            ne = Series(t, np.stack([lpos["x"], lpos["y"]], axis=1).astype(float))
        if "xy_valid" in lpos and "z_valid" in lpos:
            flags = np.where(lpos["xy_valid"] != 0, EST_POS_HORIZ_ABS, 0) | np.where(
                lpos["z_valid"] != 0, EST_POS_VERT_ABS, 0
            )
            status = Series(t, flags.astype(float))
    elif gpos is not None:
        g = gpos["alt"].astype(float)
        alt, alt_src = Series(t_of(gpos), g - g[0]), "vehicle_global_position.alt (from its first)"
    q = empty1
    if att is not None:
        q = Series(t_of(att), np.stack([att[f"q[{i}]"] for i in range(4)], axis=1).astype(float))
    if ne.v.ndim == 1:
        ne = Series(np.zeros(0), np.zeros((0, 2)))
    if q.v.ndim == 1:
        q = Series(np.zeros(0), np.zeros((0, 4)))
    return FcTrack(
        source=str(path),
        alignment=Alignment(
            "lockstep_ulog_timestamp",
            1e-6,
            "ULog timestamps are PX4's clock, in lockstep the HIL_SENSOR time_usec the run "
            f"sent: session t = (timestamp - time_base_us {time_base_us}) / 1e6",
        ),
        altitude=alt,
        altitude_source=alt_src,
        vertical_speed=vz,
        position_ne=ne,
        attitude=q,
        status=status,
        counts={
            n: (0 if d is None else len(d["timestamp"]))
            for n, d in zip(TOPICS, (lpos, att, gpos), strict=True)
        },
    )

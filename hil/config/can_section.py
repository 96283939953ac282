"""The rocket file's [can] table and its [[can.servos]]: fin servos on a CAN bus."""

from __future__ import annotations

from dynamics.rocket import Airframe
from hil.config.reader import Table
from links.can.config import CanConfig, CanServo, validate_can_config


def can_config(t: Table, airframe: Airframe) -> CanConfig | None:
    """The CAN setup, or None when the file has no [can] table."""
    if not t.data:
        return None
    d = CanConfig()
    servos = []
    fins = {f.name: f for f in airframe.fins}
    for st in t.tables("servos"):
        name = st.get("fins", str)
        if name not in fins:
            raise st.error("fins", "no fin set of that name", name, "one of " + ", ".join(fins))
        fin = fins[name]
        index = st.get("index", int, lo=0, hi=fin.count - 1)
        ds = CanServo(name, index, 1, 0)
        servos.append(
            CanServo(
                fins=name,
                index=index,
                node_id=st.get("node_id", int, lo=1, hi=127),
                actuator_id=st.get("actuator_id", int, lo=0, hi=255),
                sign=st.get("sign", int, 1, choices=None),
                trim_deg=st.get("trim_deg", float, ds.trim_deg, lo=-45.0, hi=45.0, unit="deg"),
                scale=st.get("scale", float, ds.scale, positive=True, lo=0.01, hi=100.0),
                min_deg=st.get("min_deg", float, -fin.max_deflection_deg, lo=-90.0, hi=90.0),
                max_deg=st.get("max_deg", float, fin.max_deflection_deg, lo=-90.0, hi=90.0),
                max_deflection_deg=st.get(
                    "max_deflection_deg", float, fin.max_deflection_deg, positive=True, hi=90.0
                ),
            )
        )
        st.finish()
    options = t.table("options")
    opts = tuple(sorted(options.data.items()))
    for k in options.data:
        options.raw(k)
    options.finish()
    cfg = CanConfig(
        interface=t.get("interface", str, d.interface),
        channel=t.get("channel", str, d.channel),
        bitrate=t.get("bitrate", int, d.bitrate, lo=10_000, hi=8_000_000),
        node_id=t.get("node_id", int, d.node_id),
        mode=t.get("mode", str, d.mode),
        command_rate_hz=t.get("command_rate_hz", float, d.command_rate_hz, lo=0.1, hi=1000.0),
        command_type=t.get("command_type", str, d.command_type),
        feedback_timeout_s=t.get(
            "feedback_timeout_s", float, d.feedback_timeout_s, lo=1e-3, hi=60.0
        ),
        on_fault=t.get("on_fault", str, d.on_fault),
        servos=tuple(servos),
        priority=t.get("priority", int, d.priority),
        ramp_rate_deg_s=t.get("ramp_rate_deg_s", float, d.ramp_rate_deg_s, lo=0.01, hi=1e5),
        tracking_error_deg=t.get(
            "tracking_error_deg", float, d.tracking_error_deg, lo=0.01, hi=90.0
        ),
        tracking_timeout_s=t.get(
            "tracking_timeout_s", float, d.tracking_timeout_s, lo=1e-3, hi=60.0
        ),
        noise_deg=t.get("noise_deg", float, d.noise_deg, lo=0.0, hi=10.0),
        node_offline_s=t.get("node_offline_s", float, d.node_offline_s, lo=1e-3, hi=60.0),
        node_status_rate_hz=t.get(
            "node_status_rate_hz", float, d.node_status_rate_hz, lo=0.01, hi=1000.0
        ),
        feedback_margin_deg=t.get(
            "feedback_margin_deg", float, d.feedback_margin_deg, lo=0.0, hi=90.0
        ),
        options=opts,
    )
    t.finish()
    validate_can_config(cfg, t.file)
    return cfg

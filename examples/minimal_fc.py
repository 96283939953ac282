"""A minimal flight computer for rocket-hil, following docs/flight-computer.md.

It uses pymavlink only, and none of rocket-hil's code, so that it can be read as the
contract in code and copied into a firmware's own language:

- HEARTBEAT at 1 Hz, armed from the start (so ``run --launch-on arm`` launches at once);
- in lockstep, one HIL_ACTUATOR_CONTROLS per HIL_SENSOR, carrying that HIL_SENSOR's
  time_usec and the lockstep flag, all 16 controls neutral (0);
- the drogue at barometric apogee: a COMMAND_LONG MAV_CMD_DO_PARACHUTE (param1 = 2,
  release) once the smoothed pressure altitude has fallen ``--drop`` metres below its
  highest value, after the rocket has climbed ``--armed-above`` metres above the pad;
- a STATUSTEXT saying so.

Run it against a simulator listening for it:

    rocket-hil run configs/canard-controlled.toml --fc tcpin:127.0.0.1:4560 --clock lockstep
    python examples/minimal_fc.py tcp:127.0.0.1:4560
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MAVLINK20", "1")  # MAVLink 2, before pymavlink is imported

from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink

BARO_FIELDS = 0x1A00  # fields_updated: abs_pressure, pressure_alt and temperature are fresh
LOCKSTEP_FLAG = 1  # HIL_ACTUATOR_CONTROLS flags bit 0
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # 128, in HEARTBEAT base_mode and controls mode
PARACHUTE_RELEASE = 2


class ApogeeDetector:
    """Apogee from the barometer alone: a smoothed altitude that stops rising."""

    def __init__(self, armed_above_m: float, drop_m: float, smoothing: float) -> None:
        self.armed_above_m = armed_above_m
        self.drop_m = drop_m
        self.smoothing = smoothing  # weight of a new sample in the running average
        self.ground: float | None = None
        self.alt: float | None = None
        self.highest = float("-inf")
        self.climbed = False

    def feed(self, pressure_alt_m: float) -> bool:
        """True once, at the sample where apogee is declared."""
        if self.ground is None:
            self.ground = self.alt = pressure_alt_m
        self.alt += self.smoothing * (pressure_alt_m - self.alt)
        height = self.alt - self.ground
        self.climbed = self.climbed or height > self.armed_above_m
        if height > self.highest:
            self.highest = height
            return False
        return self.climbed and height < self.highest - self.drop_m


def run(url: str, drop_m: float, armed_above_m: float, quiet_s: float) -> None:
    """Fly one session: until the simulator closes TCP, or nothing has arrived for
    ``quiet_s`` after sensor data."""
    # a flight computer waits for its simulator: a TCP client retries for a minute
    conn = mavutil.mavlink_connection(url, source_system=1, source_component=1, retries=60)
    closed: list[bool] = []  # pymavlink's TCP client would print and reconnect on EOF
    conn.handle_eof = conn.handle_disconnect = lambda: closed.append(True)
    mav = conn.mav
    apogee = ApogeeDetector(armed_above_m, drop_m, smoothing=0.2)
    fired = False
    next_heartbeat = 0.0
    last_rx = None
    neutral = [0.0] * 16
    while not closed:
        now = time.monotonic()
        if now >= next_heartbeat:
            mav.heartbeat_send(
                mavlink.MAV_TYPE_ROCKET, mavlink.MAV_AUTOPILOT_GENERIC, ARMED, 0,
                mavlink.MAV_STATE_ACTIVE,
            )  # fmt: skip
            next_heartbeat = now + 1.0
        try:
            m = conn.recv_match(blocking=True, timeout=0.05)
        except OSError:  # the connection reset
            break
        if m is None:
            if last_rx is not None and now - last_rx > quiet_s:
                break
            continue
        last_rx = now
        if m.get_type() != "HIL_SENSOR":
            continue
        if not fired and m.fields_updated & BARO_FIELDS == BARO_FIELDS:
            if apogee.feed(m.pressure_alt):
                fired = True
                mav.command_long_send(
                    0, 0, mavlink.MAV_CMD_DO_PARACHUTE, 0, PARACHUTE_RELEASE, 0, 0, 0, 0, 0, 0
                )
                mav.statustext_send(
                    mavlink.MAV_SEVERITY_INFO,
                    f"apogee {apogee.highest:.0f} m: drogue".encode(),
                )
        # the answer: this HIL_SENSOR's own time_usec, the lockstep flag, armed, neutral
        mav.hil_actuator_controls_send(m.time_usec, neutral, ARMED, LOCKSTEP_FLAG)
    conn.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("url", nargs="?", default="tcp:127.0.0.1:4560", help="the simulator")
    p.add_argument("--drop", type=float, default=3.0, help="m below the highest: apogee")
    p.add_argument("--armed-above", type=float, default=30.0, help="m above the pad")
    p.add_argument("--quiet-end", type=float, default=2.0, help="s of silence that end it")
    a = p.parse_args()
    run(a.url, a.drop, a.armed_above, a.quiet_end)


if __name__ == "__main__":
    main()

"""Injected faults between the simulator and its peers: the sensors and the FC link.

The sensor wrapper stands in for the suite it wraps, the link is a ``MavlinkLink`` with
faults in its path, so the session does not know a fault is there: that is what the
flight computer sees too. Each also counts what it did, so a mission can check the fault
had an effect.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from collections.abc import Callable

from dynamics.sensors import pressure_altitude
from dynamics.simulation import Observation
from hil.session.sensor_suite import SensorFrame
from links.mavlink.link import MavlinkLink

# mission sensor name -> SensorFrame field
FRAME_FIELD = {"imu": "imu", "baro": "baro", "mag": "mag", "gps": "gps", "pitot": "diff"}


class FaultySensors:
    """Sensor dropouts, bias steps, accelerometer saturation and GPS loss over a suite.

    Bias values: ``imu`` accel m/s^2 (3) and ``gyro_bias`` rad/s (3); ``baro`` Pa (the
    pressure altitude follows the biased pressure); ``mag`` gauss (3); ``pitot`` Pa.
    """

    def __init__(self, suite) -> None:
        self.suite = suite
        self.dropouts: dict[str, float] = {}  # sensor -> until (session time)
        self.bias: dict[str, tuple] = {}  # sensor -> added values
        self.gyro_bias: tuple[float, float, float] | None = None
        self.accel_range: float | None = None  # m/s^2
        self.accel_range_until = math.inf
        self.gps_lost_until = -math.inf
        self.dropped = dict.fromkeys(FRAME_FIELD, 0)  # samples withheld, per sensor
        self.saturated = 0  # IMU samples with an axis clamped
        self.biased = dict.fromkeys(FRAME_FIELD, 0)  # samples with a bias added
        self.gps_no_fix = 0  # GPS samples sent with fix_type 0
        self.gps_fix_lost_s = 0.0  # from the first no-fix sample to the next good one
        self._no_fix_since: float | None = None

    def __getattr__(self, name):
        return getattr(self.suite, name)

    def poll(self, t: float, observe: Callable[[], Observation]) -> SensorFrame:
        """The suite's samples with the injected dropouts, biases and saturation."""
        f = self.suite.poll(t, observe)
        for name, until in self.dropouts.items():
            attr = FRAME_FIELD[name]
            if t < until and getattr(f, attr) is not None:
                setattr(f, attr, None)
                self.dropped[name] += 1
        if f.imu is not None:
            f.imu = self._imu(f.imu, t)
        if f.baro is not None and "baro" in self.bias:
            p = f.baro.pressure_pa + self.bias["baro"][0]
            f.baro = dataclasses.replace(f.baro, pressure_pa=p, pressure_alt_m=pressure_altitude(p))
            self.biased["baro"] += 1
        if f.mag is not None and "mag" in self.bias:
            b = self.bias["mag"]
            f.mag = dataclasses.replace(
                f.mag, mx=f.mag.mx + b[0], my=f.mag.my + b[1], mz=f.mag.mz + b[2]
            )
            self.biased["mag"] += 1
        if f.diff is not None and "pitot" in self.bias:
            dp = f.diff.diff_pressure_pa + self.bias["pitot"][0]
            f.diff = dataclasses.replace(f.diff, diff_pressure_pa=dp)
            self.biased["pitot"] += 1
        if f.gps is not None:
            if t < self.gps_lost_until:
                f.gps = dataclasses.replace(
                    f.gps, fix_type=0, satellites=0, eph_m=99.99, epv_m=99.99
                )
                self.gps_no_fix += 1
                if self._no_fix_since is None:
                    self._no_fix_since = t
            elif self._no_fix_since is not None:
                self.gps_fix_lost_s += t - self._no_fix_since
                self._no_fix_since = None
        return f

    def _imu(self, imu, t: float):
        b = self.bias.get("imu")
        if b is not None:
            imu = dataclasses.replace(imu, ax=imu.ax + b[0], ay=imu.ay + b[1], az=imu.az + b[2])
        g = self.gyro_bias
        if g is not None:
            imu = dataclasses.replace(imu, gx=imu.gx + g[0], gy=imu.gy + g[1], gz=imu.gz + g[2])
        if b is not None or g is not None:
            self.biased["imu"] += 1
        if self.accel_range is not None and t < self.accel_range_until:
            r = self.accel_range
            ax, ay, az = (max(-r, min(r, v)) for v in (imu.ax, imu.ay, imu.az))
            if (ax, ay, az) != (imu.ax, imu.ay, imu.az):
                self.saturated += 1
                imu = dataclasses.replace(imu, ax=ax, ay=ay, az=az)
        return imu

    def fix_lost_s(self, t_end: float) -> float:
        """Time without a GPS fix, counting a loss still running at ``t_end``."""
        open_s = 0.0 if self._no_fix_since is None else t_end - self._no_fix_since
        return self.gps_fix_lost_s + open_s

    def mask(self, frame: SensorFrame) -> int:
        """fields_updated of a frame (as the suite)."""
        return self.suite.mask(frame)


PEER_IDLE_READS = 20  # an in-process peer with nothing new steps every this many reads


class FaultyLink(MavlinkLink):
    """The FC link with drops (nothing passes either way, heartbeats included) and added
    latency (everything to the FC is held back by ``latency_s`` of session time).

    A ``MavlinkLink`` itself (same URL and options), so the session does not know a fault
    is there: that is what the flight computer sees too. With ``lockstep`` (lockstep and
    fast clocks), a delayed HIL_SENSOR is answered when it is released: ``tick`` waits
    for the FC's answer then, and the next ``poll`` hands it over, so the latency is exact
    in session time and the session never blocks on an answer the FC cannot give yet.

    ``peer``: a flight computer in this process stepped by the link itself (before its
    reads), instead of a thread of its own: in lockstep its answers depend on the sensor
    stream alone, so stepping it when the simulator waits flies the same flight without a
    thread handing the interpreter back and forth on every exchange.
    """

    def __init__(
        self, url: str, *, lockstep: bool = False, answer_timeout_s: float = 5.0, **link_options
    ) -> None:
        self._drops = 0  # each drop reads as a new peer: free-wheel until it answers again
        super().__init__(url, **link_options)
        self.lockstep = lockstep
        self.answer_timeout_s = answer_timeout_s
        self.now = 0.0
        self.down_until = -math.inf
        self.latency_s = 0.0
        self.latency_until = -math.inf
        self.dropped = 0
        self.delayed = 0
        self.max_delay_s = 0.0
        self._queue: collections.deque = collections.deque()
        self._held: list = []
        self._sensor_withheld = False  # the last HIL_SENSOR did not go out (yet)
        self.peer: Callable[[], object] | None = None
        self._peer_seen_bytes = -1  # bytes_sent when the peer last stepped
        self._peer_idle = 0  # reads since then

    def _epoch(self) -> int:
        return super()._epoch() + self._drops

    def _step_peer(self) -> None:
        """Step the in-process peer when the link has sent it something since its last
        step (and every PEER_IDLE_READS reads regardless: its heartbeats, its own ports)."""
        if self.peer is None:
            return
        sent = self.counters.bytes_sent
        self._peer_idle += 1
        if sent != self._peer_seen_bytes or self._peer_idle >= PEER_IDLE_READS:
            self._peer_seen_bytes = sent
            self._peer_idle = 0
            self.peer()

    def drop(self, until: float) -> None:
        """Drop everything to and from the FC until session time ``until``."""
        self.down_until = until
        self._drops += 1

    def down(self) -> bool:
        """Whether the link is dropped now."""
        return self.now < self.down_until

    def _out(self, name: str, *args) -> None:
        if name == "send_sensors":
            self._sensor_withheld = True
        if self.down():
            self.dropped += 1
            return
        if self.now < self.latency_until and self.latency_s > 0.0:
            self._queue.append((self.now + self.latency_s, self.now, name, args))
            self.delayed += 1
            return
        self._flush(math.inf)
        getattr(MavlinkLink, name)(self, *args)
        if name == "send_sensors":
            self._sensor_withheld = False

    def _flush(self, until: float) -> None:
        while self._queue and self._queue[0][0] <= until + 1e-9:
            _, sent, name, args = self._queue.popleft()
            self.max_delay_s = max(self.max_delay_s, self.now - sent)
            getattr(MavlinkLink, name)(self, *args)
            if name == "send_sensors" and self.lockstep and self.fc_lockstep_seen:
                self._step_peer()
                self._held.extend(MavlinkLink.poll(self, self.answer_timeout_s))

    def tick(self, now: float) -> None:
        """Advance to session time ``now``: release what is due."""
        self.now = now
        if not self.down():
            self._flush(now)

    def send_sensors(self, *args) -> None:
        """HIL_SENSOR, through the fault's drop / delay."""
        self._out("send_sensors", *args)

    def send_gps(self, *args) -> None:
        """HIL_GPS, through the fault's drop / delay."""
        self._out("send_gps", *args)

    def send_state(self, *args) -> None:
        """HIL_STATE_QUATERNION, through the fault's drop / delay."""
        self._out("send_state", *args)

    def send_system_time(self, *args) -> None:
        """SYSTEM_TIME, through the fault's drop / delay."""
        self._out("send_system_time", *args)

    def send_command_long(self, *args) -> None:
        """COMMAND_LONG, through the fault's drop / delay."""
        self._out("send_command_long", *args)

    def heartbeat_tick(self, monotonic_now: float) -> None:
        """The heartbeat, silent while the link is down."""
        if not self.down():
            super().heartbeat_tick(monotonic_now)

    def await_answer(self, policy, fast: bool = False):
        """The lockstep wait; nothing to await when the sensors were withheld."""
        if self._sensor_withheld:
            return self.poll(0.0)  # nothing went out to answer (dropped, or held back)
        self._step_peer()
        return super().await_answer(policy, fast)

    def poll(self, timeout_s: float = 0.0):
        """What the flight computer sent: dropped while down, held ones released first."""
        self._step_peer()
        if self.down():
            msgs = super().poll(0.0)
            self.dropped += len(msgs)
            return []
        if self._held:
            msgs, self._held = self._held + super().poll(0.0), []
            return msgs
        return super().poll(timeout_s)

    def stats(self) -> dict:
        """The link's counters and the fault's (dropped, delayed, largest delay)."""
        out = super().stats()
        out["fault_dropped"] = self.dropped
        out["fault_delayed"] = self.delayed
        out["fault_max_delay_s"] = self.max_delay_s
        return out

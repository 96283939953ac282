"""Run the loopback flight controller against a simulator (a bench check before the real FC).

It ends with its session: when the simulator disconnects, or sends nothing for
``--quiet-end`` seconds once it has sent sensor data (UDP has no disconnect).
``--persist`` serves one session after another instead, each from a fresh flight
computer (disarmed, no estimate, no apogee, no events).

Bare, it is a complete reference flight computer for ``fc-check``: it arms on its first
HIL_SENSOR (as one armed on the pad), drives the drogue channel (8, the shipped rockets'
and fc-check's) at its barometric apogee, and sends its estimate as telemetry at 20 Hz.
``--no-arm``, ``--no-drogue`` and ``--telemetry-hz 0`` turn each off. Given a staged
rocket (``--config``) it stages it too (``links.mocks.fc_staging``): burnout from its
accelerometer, separation, the tilt check, ignition or inhibit; ``--no-stage`` not.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass

from hil.commands.motor_option import add_motor_argument
from hil.errors import UserError
from hil.process.stop_signals import stop_on_signals

DEFAULT_FINS = "0:0,1:90,2:180,3:270"
QUIET_END_S = 5.0  # well above any pause of a live simulator (lockstep resends within 1 s)
DEFAULT_ARM_AFTER_S = 0.0  # armed from its first HIL_SENSOR on, as a flight computer on the pad
DEFAULT_DROGUE_CHANNEL = 8  # canard-controlled.toml's [events.drogue] and fc-check's flight
DEFAULT_TELEMETRY_HZ = 20.0  # enough for the scorecard's phases; ESTIMATOR_STATUS at 1 Hz
DEFAULT_STAGE_CHANNELS = (10, 11)  # separation, ignition: configs/two-stage.toml's [events]


@dataclass(frozen=True)
class RocketFcMap:
    """What a rocket file tells the mock FC: per-fin mixes, unmixed moment channels, events.

    ``surfaces`` holds one (fins, placement) per ``mix = "direct"`` fin set, placement
    ``"canard"`` when the set's CP is ahead of the CG at t = 0, else ``"tail"``.
    """

    surfaces: tuple  # tuple[tuple[tuple[FinChannel, ...], str], ...]
    moment_channels: object | None  # MomentChannels from the x/plus/tri mixes
    drogue_channel: int | None
    main_channel: int | None
    main_alt_m: float | None
    staging: object | None = None  # StagingConfig of a staged rocket, else None


def fc_map_from_rocket(rocket) -> RocketFcMap:
    """The fin map and event channels of a loaded rocket file ([[actuators.surface]],
    [events.drogue], [events.main]), as the mock FC needs them."""
    from dynamics.mass import MassModel
    from hil.config.mock_fc_setup import staging_for_rocket
    from hil.session.actuator_map import ActuatorMap
    from links.mocks.fc_mixer import FinChannel
    from links.mocks.mock_fc import MomentChannels

    x_cg = MassModel(rocket.structure, rocket.motor).state(0.0)[1]
    layout = ActuatorMap(rocket.hil, rocket.airframe, x_cg).layout  # as the simulator maps
    surfaces = []
    moments = None
    for surf in rocket.hil.surfaces:
        if surf.mix != "direct":
            mc = MomentChannels(surf.roll, surf.pitch, surf.yaw)
            if moments is not None and mc != moments:
                raise UserError(
                    f"mock-fc --config {rocket.path}: [[actuators.surface]] sets with "
                    f"different roll/pitch/yaw channels ({moments} and {mc}); the mock FC "
                    "sends one set of moment commands"
                )
            moments = mc
            continue
        azimuths, s = layout[surf.fins]
        placement = "tail" if s > 0.0 else "canard"
        chans = tuple(
            FinChannel(ch, azimuths[k], float(surf.signs[k])) for k, ch in enumerate(surf.channels)
        )
        surfaces.append((chans, placement))
    ev = {e.name: e.channel for e in rocket.hil.events if e.channel >= 0}
    main_alt = None
    main = rocket.recovery.main
    if main is not None and main.trigger == "altitude" and main.altitude > 0.0:
        main_alt = main.altitude
    return RocketFcMap(
        surfaces=tuple(surfaces),
        moment_channels=moments,
        drogue_channel=ev.get("drogue"),
        main_channel=ev.get("main"),
        main_alt_m=main_alt if "main" in ev else None,
        staging=staging_for_rocket(rocket),
    )


def _parse_fins(text: str) -> list:
    from links.mocks.fc_mixer import FinChannel

    fins = []
    for item in text.split(","):
        parts = item.strip().split(":")
        try:
            if len(parts) not in (2, 3):
                raise ValueError
            ch = int(parts[0])
            az = math.radians(float(parts[1]))
            sign = float(parts[2]) if len(parts) == 3 else 1.0
        except ValueError:
            raise UserError(
                f"--fins: bad fin {item!r}; expected CH:AZDEG[:SIGN], e.g. 0:0,1:90,2:180,3:270"
            ) from None
        if not 0 <= ch < 16:
            raise UserError(f"--fins: channel {ch} out of range; expected 0..15")
        if sign not in (1.0, -1.0):
            raise UserError(f"--fins: sign {parts[2]!r}; expected 1 or -1")
        fins.append(FinChannel(ch, az, sign))
    return fins


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options."""
    parser.add_argument(
        "url",
        metavar="URL",
        nargs="?",
        default="tcp:127.0.0.1:4560",
        help="pymavlink connection string (default tcp:127.0.0.1:4560, as PX4)",
    )
    parser.add_argument(
        "--lockstep",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="answer each HIL_SENSOR (default) or stream at --rate",
    )
    parser.add_argument(
        "--announce-lockstep",
        action="store_true",
        help="lockstep: answer once (outputs zero, time_usec 0, the lockstep flag) before the "
        "first HEARTBEAT, so a simulator that waits for its peer (`run --wait-peer`) waits "
        "for every answer from its first HIL_SENSOR on instead of free-wheeling until this "
        "process first gets the CPU; off by default (time_usec 0 is no FC clock reading: "
        "tlog replay and the scorecard's clock pairing would take it for one)",
    )
    parser.add_argument("--rate", type=float, default=200.0, help="output rate without lockstep")
    arming = parser.add_mutually_exclusive_group()
    arming.add_argument(
        "--arm-after",
        type=float,
        default=DEFAULT_ARM_AFTER_S,
        metavar="S",
        help="arm after S seconds of sensor time (default "
        f"{DEFAULT_ARM_AFTER_S:g}: on its first HIL_SENSOR)",
    )
    arming.add_argument(
        "--no-arm",
        action="store_true",
        help="never arm by itself (only on a COMMAND_LONG ARM_DISARM): outputs stay zero",
    )
    parser.add_argument(
        "--config",
        metavar="ROCKET",
        help="take the fin map ([[actuators.surface]]: channels, signs, azimuths from the "
        "fin set's count and roll_offset_deg, canard or tail from its CP against the CG) "
        "and the drogue/main channels ([events.drogue], [events.main] channel; main "
        "height from [recovery.main] altitude) from this rocket file; the flags below "
        "override it",
    )
    add_motor_argument(parser)
    parser.add_argument(
        "--fins",
        default=None,
        help=f"CH:AZDEG[:SIGN],... azimuth from body +y toward +z (default {DEFAULT_FINS})",
    )
    parser.add_argument(
        "--canard",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="fins forward of the CG (--no-canard: aft)",
    )
    parser.add_argument(
        "--kp",
        type=float,
        default=0.05,
        help="roll-rate gain, command per rad/s (default 0.05: well damped on a typical "
        "rocket; all-moving canards limit-cycle in roll near 0.2)",
    )
    parser.add_argument(
        "--kq",
        type=float,
        default=0.0,
        help="pitch-rate gain per rad/s (default 0: rate damping on canards fights the "
        "gravity turn)",
    )
    parser.add_argument("--kr", type=float, default=0.0, help="yaw-rate gain per rad/s (0)")
    drogue = parser.add_mutually_exclusive_group()
    drogue.add_argument(
        "--drogue-channel",
        type=int,
        default=None,
        metavar="N",
        help="drive channel N to 1 at its barometric apogee (default: --config's "
        f"[events.drogue] channel, else {DEFAULT_DROGUE_CHANNEL})",
    )
    drogue.add_argument(
        "--no-drogue", action="store_true", help="fire no drogue (apogee is still announced)"
    )
    parser.add_argument("--main-channel", type=int, default=None, metavar="N")
    parser.add_argument(
        "--main-alt",
        type=float,
        default=None,
        metavar="M",
        help="main deployment height above the first baro sample (m)",
    )
    parser.add_argument(
        "--stage",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="stage the rocket: booster burnout from the accelerometer, the separation "
        "channel, a tilt check from its attitude estimate, then the ignition channel or an "
        "inhibit, each said in a STATUSTEXT (default: on for a staged --config rocket, on "
        "its [events.separation]/[events.ignition] channels and stage delays)",
    )
    parser.add_argument(
        "--separation-channel", type=int, default=None, metavar="N", help="(default 10)"
    )
    parser.add_argument(
        "--ignition-channel", type=int, default=None, metavar="N", help="(default 11)"
    )
    parser.add_argument(
        "--separation-delay",
        type=float,
        default=None,
        metavar="S",
        help="separation S s after the burnout it detects (default: the rocket's "
        "separation_delay_s, else 0.3)",
    )
    parser.add_argument(
        "--ignition-delay",
        type=float,
        default=None,
        metavar="S",
        help="ignition S s after its separation command (default: the rocket's "
        "ignition_delay_s, else 1)",
    )
    parser.add_argument(
        "--max-tilt",
        type=float,
        default=None,
        metavar="DEG",
        help="inhibit the ignition past DEG from vertical, its estimate (default 20)",
    )
    parser.add_argument(
        "--burnout-accel",
        type=float,
        default=None,
        metavar="M/S2",
        help="burnout: the axial specific force under this after boost (default 5)",
    )
    parser.add_argument(
        "--telemetry-hz",
        type=float,
        default=DEFAULT_TELEMETRY_HZ,
        metavar="HZ",
        help="send its estimate as telemetry, as a PX4 on a HITL link does: "
        "ATTITUDE_QUATERNION, LOCAL_POSITION_NED, ALTITUDE, GLOBAL_POSITION_INT at HZ and "
        "ESTIMATOR_STATUS at 1 Hz, for `rocket-hil scorecard` (default "
        f"{DEFAULT_TELEMETRY_HZ:g}; 0: none)",
    )
    parser.add_argument(
        "--telemetry-port",
        metavar="URL",
        help="send the telemetry and STATUSTEXTs on a ground-station port of their own, as "
        "PX4 SITL does on UDP 18570: udpin:127.0.0.1:18570 (record it with `run "
        "--fc-telemetry udpout:127.0.0.1:18570`); default: on the simulator link",
    )
    parser.add_argument(
        "--hold-for-gcs",
        action="store_true",
        help="with --telemetry-port: send no HEARTBEAT until a ground station has reached "
        "that port, so a simulator waiting for this flight computer (`run --wait-peer`) "
        "starts with the telemetry streaming and records it from the first sample",
    )
    parser.add_argument(
        "--telemetry-alt-bias",
        type=float,
        default=0.0,
        metavar="M",
        help="add M metres to every altitude it reports (a known error to score; not flown)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds of wall clock",
    )
    parser.add_argument(
        "--persist",
        action="store_true",
        help="serve one simulator session after another, the flight computer's state "
        "(arming, estimate, apogee, events) reset for each; by default mock-fc ends with "
        "its first session",
    )
    parser.add_argument(
        "--quiet-end",
        type=float,
        default=QUIET_END_S,
        metavar="S",
        help="a session that has begun ends when the simulator disconnects or sends nothing "
        f"for S s (default {QUIET_END_S:g}; 0: on a disconnect only)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from hil.config.mock_fc_setup import mock_fc_config
    from links.mavlink.urls import exposure_warning, parse_url
    from links.mocks.fc_telemetry import TelemetryConfig

    url = parse_url(args.url)
    gcs_url = getattr(args, "telemetry_port", None)
    gcs = parse_url(gcs_url, "--telemetry-port") if gcs_url else None
    for name in ("drogue_channel", "main_channel"):
        ch = getattr(args, name)
        if ch is not None and not 0 <= ch < 16:
            raise UserError(f"--{name.replace('_', '-')}: {ch} out of range; expected 0..15")
    if args.rate <= 0:
        raise UserError(f"--rate: {args.rate}; expected a positive rate in Hz")
    mapped = _mapping(args)
    if not 0.0 <= args.telemetry_hz <= 1000.0:
        raise UserError(f"--telemetry-hz: {args.telemetry_hz}; expected 0 (none) to 1000 Hz")
    hold = getattr(args, "hold_for_gcs", False)
    if hold and gcs is None:
        raise UserError("--hold-for-gcs: expected --telemetry-port too (the port it waits on)")
    if not math.isfinite(args.telemetry_alt_bias):
        raise UserError(f"--telemetry-alt-bias: {args.telemetry_alt_bias}; expected metres")
    cfg = mock_fc_config(
        args,
        **mapped,
        rate_hz=args.rate,
        telemetry=TelemetryConfig(rate_hz=args.telemetry_hz, alt_bias_m=args.telemetry_alt_bias),
        gcs_url=gcs_url or None,
        hold_for_gcs=hold,
        announce_lockstep=getattr(args, "announce_lockstep", False),
    )
    if getattr(args, "no_arm", False):
        cfg.arm_after_s = None
    if args.quiet_end < 0:
        raise UserError(f"--quiet-end: {args.quiet_end}; expected seconds >= 0")
    warning = exposure_warning(
        url, "mock-fc", "connect as the simulator (feed this flight computer its sensor data)"
    )
    if warning:
        print(f"mock-fc: {warning}", file=sys.stderr, flush=True)
    if gcs is not None:
        warning = exposure_warning(gcs, "--telemetry-port", "read this flight computer's telemetry")
        if warning:
            print(f"mock-fc: {warning}", file=sys.stderr, flush=True)
    t_end = None if args.duration is None else time.monotonic() + args.duration
    # SIGTERM and SIGHUP end it cleanly (its last status line, its sockets closed): Stop,
    # which rocket-hil turns into exit 143 or 129
    with stop_on_signals():
        print(f"mock-fc: {describe(cfg)}", flush=True)
        return _sessions(args, cfg, t_end)


def _sessions(args: argparse.Namespace, cfg, t_end: float | None) -> int:
    """Serve one simulator session, or one after another with --persist."""
    from links.mocks.mock_fc import MockFlightController

    session = 0
    while True:
        session += 1
        left = None if t_end is None else max(0.0, t_end - time.monotonic())
        fc = MockFlightController(
            args.url, cfg, connect_timeout_s=left or 3600.0, on_wait=_say_waiting
        )
        try:
            why = _serve(fc, t_end, args.quiet_end)
        finally:
            print(fc.status_line(), flush=True)
            fc.close()
        for ev in fc.events:
            print(f"  {ev.sim_t:.3f} s session time: {ev.text}{_event_note(fc, ev.text)}")
        if why is None:
            return 0  # --duration
        if not args.persist:
            print(f"mock-fc: session ended ({why})", flush=True)
            return 0
        print(
            f"mock-fc: session {session} ended ({why}); state reset, waiting for the next "
            "simulator (--persist)",
            flush=True,
        )


def _say_waiting(text: str) -> None:
    print(f"mock-fc: {text}", file=sys.stderr, flush=True)


def _event_note(fc, text: str) -> str:
    """Why the apogee is announced later than the status line's apogee_peak."""
    a = fc.apogee
    if text != "apogee detected" or a.apogee_time is None:
        return ""
    return (
        f" (the baro peak was at {a.apogee_time:.3f} s; confirmed once {a.hysteresis_m:g} m "
        "below it)"
    )


def _serve(fc, t_end: float | None, quiet_s: float) -> str | None:
    """Fly one session with a status line a second; why it ended, None at --duration."""
    next_status = 0.0
    while t_end is None or time.monotonic() < t_end:
        fc.step(0.02)
        why = fc.session_over(quiet_s)
        if why is not None:
            return why
        now = time.monotonic()
        if now >= next_status:
            next_status = now + 1.0
            print(fc.status_line(), flush=True)
    return None


def _mapping(args: argparse.Namespace) -> dict:
    """MockFcConfig fields for the fin map and events: --config, then explicit flags."""
    from links.mocks.fc_mixer import cruciform

    out: dict = {
        "fins": cruciform(),
        "placement": "tail",
        "drogue_channel": DEFAULT_DROGUE_CHANNEL,
        "main_channel": None,
        "main_alt_m": None,
    }
    if getattr(args, "config", None):
        from hil.openrocket.rocket_source import load_rocket

        m = fc_map_from_rocket(load_rocket(args.config, args.motor))
        if m.surfaces:
            out["fins"] = list(m.surfaces[0][0])
            out["placement"] = m.surfaces[0][1]
            out["extra_surfaces"] = m.surfaces[1:]
        elif m.moment_channels is not None:
            out["fins"] = []
        out["moment_channels"] = m.moment_channels
        out.update(
            drogue_channel=m.drogue_channel,
            main_channel=m.main_channel,
            main_alt_m=m.main_alt_m,
            staging=m.staging,
        )
    if args.fins is not None:
        out["fins"] = _parse_fins(args.fins)
        out["extra_surfaces"] = ()
        out["moment_channels"] = None
    if args.canard is not None:
        out["placement"] = "canard" if args.canard else "tail"
    if args.drogue_channel is not None:
        out["drogue_channel"] = args.drogue_channel
    if getattr(args, "no_drogue", False):
        out["drogue_channel"] = None
    if args.main_channel is not None:
        out["main_channel"] = args.main_channel
    if args.main_alt is not None:
        out["main_alt_m"] = args.main_alt
    out["staging"] = _staging(args, out.get("staging"))
    if (out["main_channel"] is None) != (out["main_alt_m"] is None):
        raise UserError(
            "--main-channel and --main-alt go together (with --config: [events.main] "
            'channel and [recovery.main] trigger = "altitude" with its altitude)'
        )
    return out


def _staging(args: argparse.Namespace, from_rocket):
    """The staging config: --config's (a staged rocket), on or off by --stage, the
    flags over it; None when it stages nothing."""
    from dataclasses import replace

    from links.mocks.fc_staging import StagingConfig

    stage = getattr(args, "stage", None)
    if stage is False or (stage is None and from_rocket is None):
        return None
    cfg = from_rocket or StagingConfig(*DEFAULT_STAGE_CHANNELS)
    if cfg.separation_channel < 0 and cfg.ignition_channel < 0:
        sep, ign = DEFAULT_STAGE_CHANNELS  # a staged rocket mapping neither on a channel
        cfg = replace(cfg, separation_channel=sep, ignition_channel=ign)
    flags = {
        "separation_channel": getattr(args, "separation_channel", None),
        "ignition_channel": getattr(args, "ignition_channel", None),
        "separation_delay_s": getattr(args, "separation_delay", None),
        "ignition_delay_s": getattr(args, "ignition_delay", None),
        "max_tilt_deg": getattr(args, "max_tilt", None),
        "burnout_accel_mps2": getattr(args, "burnout_accel", None),
    }
    for name in ("separation_channel", "ignition_channel"):
        ch = flags[name]
        if ch is not None and not 0 <= ch < 16:
            raise UserError(f"--{name.replace('_', '-')}: {ch} out of range; expected 0..15")
    for name, lo, hi in (
        ("separation_delay_s", 0.0, 60.0),
        ("ignition_delay_s", 0.0, 60.0),
        ("max_tilt_deg", 0.0, 180.0),
        ("burnout_accel_mps2", -100.0, 100.0),
    ):
        v = flags[name]
        if v is not None and not lo <= v <= hi:
            flag = {
                "separation_delay_s": "--separation-delay",
                "ignition_delay_s": "--ignition-delay",
                "max_tilt_deg": "--max-tilt",
                "burnout_accel_mps2": "--burnout-accel",
            }[name]
            raise UserError(f"{flag}: {v}; expected {lo:g}..{hi:g}")
    return replace(cfg, **{k: v for k, v in flags.items() if v is not None})


def describe(cfg) -> str:
    """One line: which channel drives which fin, and the event channels."""
    sets = [(cfg.fins, cfg.placement), *cfg.extra_surfaces]
    parts = []
    for fins, placement in sets:
        if fins:
            fin_text = ",".join(
                f"{f.channel}:{math.degrees(f.azimuth_rad):g}" + ("" if f.sign > 0 else ":-1")
                for f in fins
            )
            parts.append(f"{placement} fins {fin_text}")
    if cfg.moment_channels is not None:
        mc = cfg.moment_channels
        parts.append(f"roll/pitch/yaw on channels {mc.roll}/{mc.pitch}/{mc.yaw}")
    if cfg.drogue_channel is not None:
        parts.append(f"drogue channel {cfg.drogue_channel}")
    if cfg.main_channel is not None:
        parts.append(f"main channel {cfg.main_channel} at {cfg.main_alt_m:g} m")
    st = getattr(cfg, "staging", None)
    if st is not None:
        parts.append(
            f"stages: separation channel {st.separation_channel} {st.separation_delay_s:g} s "
            f"after burnout, ignition channel {st.ignition_channel} "
            f"{st.ignition_delay_s:g} s later within {st.max_tilt_deg:g} deg of vertical"
        )
    parts.append(f"kp {cfg.kp:g} kq {cfg.kq:g} kr {cfg.kr:g}")
    if cfg.arm_after_s is None:
        parts.append("arms on command only")
    elif cfg.arm_after_s == 0.0:
        parts.append("arms on its first HIL_SENSOR")
    else:
        parts.append(f"arms after {cfg.arm_after_s:g} s")
    hz = cfg.telemetry.rate_hz
    parts.append(f"telemetry {hz:g} Hz" if hz > 0 else "no telemetry")
    return "; ".join(parts)

"""One flight of a flight-computer campaign: a mission file written for the flight, and
flown by the mission machinery (a lockstep session against the campaign's FC).

Flight i's folder ``flight-NNNNN`` holds ``rocket.toml`` (the rocket with its drawn
inputs) and ``mission.toml``: the lockstep clock, the flight's seed, the campaign's FC,
its drawn faults as ``[[event]]``s, ``until`` as an end event, and each of the campaign's
expectations as the bound one flight must keep. ``rocket-hil mission`` of that file
re-flies the flight alone, the same in every outcome (lockstep: the flight computer's
answers are a function of the sensor stream alone, not of when they arrive).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from hil.campaign.fc_spec import DistExpect, FaultSpec
from hil.campaign.sampling import SEED_KEY, flight_data, flight_rocket
from hil.campaign.spec import Campaign
from hil.process.stop_signals import Stop

_FAULT_STREAM = 0x6661_756C  # "faul": the faults' stream of (seed, i), apart from the inputs'
MAX_DURATION_S = 900.0  # no flight of a campaign runs longer (a rocket that never lands)
COMPLETED = ("completed", "completed (mission end event)")
# the summary's scalar outcomes kept per flight, and its tables kept entry by entry
SCALAR_OUTCOMES = (
    "ended",
    "apogee_m",
    "t_apogee_s",
    "max_speed_mps",
    "max_mach",
    "max_alpha_deg",
    "t_landing_s",
    "landing_distance_m",
    "t_end_s",
    "fc_armed",
    "t_fc_armed_s",
    "fc_drogue_minus_apogee_s",
    "max_roll_rate_dps",
    "link_loss_s",
    "fc_answer_lag_max_s",
    "no_unhandled_servo_fault",
    "fc_apogee_detect_delay_s",
    "scorecard_error",
    "fc_fate",
    "fc_crashed",
    "fc_hung",
    "fc_refused",
    "fc_exit_code",
    "fc_stderr_tail",
)
TABLE_OUTCOMES = (
    "chutes_fired_by",
    "chutes_deployed_s",
    "deployment_altitude_m",
    "deployment_speed_mps",
    "servo_health_counts",
)
SCORE_OUTCOMES = (
    "fc_altitude_error_m",
    "fc_vertical_speed_error_mps",
    "fc_attitude_error_deg",
    "fc_position_error_m",
)


def fault_draws(campaign: Campaign, i: int) -> tuple[dict[str, object], list[FaultSpec]]:
    """Flight ``i``'s faults: the inputs.csv cells (each fault's ``at_s`` when it fires,
    else empty, and its drawn keys) and the faults that fire. Every fault draws the same
    numbers whether it fires or not, so one fault's probability moves no other draw."""
    rng = np.random.default_rng([campaign.seed, i, _FAULT_STREAM])
    cells: dict[str, object] = {}
    fired: list[tuple[FaultSpec, float, dict]] = []
    for f in campaign.faults:
        u = float(rng.random())
        at = float(f.at_s.sample(rng))
        params = {k: d.sample(rng) for k, d in f.params}
        on = u < f.probability
        cells[f.column] = at if on else None
        for k, v in params.items():
            cells[f"{f.column}.{k}"] = v if on else None
        if on:
            fired.append((f, at, params))
    return cells, fired


def _expect_entry(e: DistExpect) -> dict:
    entry: dict = {"name": e.name, "key": e.key}
    if e.rule == "share":
        entry["equals"] = e.equals
    else:
        entry["max" if e.rule.endswith("max") else "min"] = e.bound
    return entry


def needs_can(campaign: Campaign) -> bool:
    """Whether the campaign's faults need loopback CAN servos: a bus fault, or a servo
    fault the simulated servo model cannot take (it takes ``stuck``: the flights stay
    off the bus, and as fast as the physics, unless a fault needs one)."""
    from hil.missions.mission_file import MODEL_SERVO_ACTIONS

    return any(
        f.action.startswith("can-")
        or (f.action.startswith("servo-") and f.action not in MODEL_SERVO_ACTIONS)
        for f in campaign.faults
    )


def mission_data(campaign: Campaign, i: int, inputs: dict, slot: int = 0) -> dict:
    """The mission that flies flight ``i`` (in slot ``slot``)."""
    fc = campaign.fc
    assert fc is not None
    _, fired = fault_draws(campaign, i)
    seed = int(inputs.get(SEED_KEY, 0)) % 2**31
    mission: dict = {
        "name": f"{Path(campaign.path).stem}-flight-{i:05d}",
        "rocket": "rocket.toml",
        "clock": "lockstep",
        "launch_on": fc.launch_on,
        "seed": seed,
        "duration": MAX_DURATION_S,
    }
    if fc.rate_hz:
        mission["rate_hz"] = fc.rate_hz
    telemetry = float(fc.mission_fc.get("telemetry_hz", 0.0) or 0.0)
    if fc.kind == "command" or telemetry > 0.0:
        mission["scorecard"] = True
    fc_table: dict = dict(fc.mission_fc)
    if fc.kind == "mock":
        fc_table["url"] = "mock"
        # the flight the same whenever the mock's thread first runs: bit for bit again
        fc_table.setdefault("announce_lockstep", True)
    else:
        port = fc.port_base + slot if fc.port_base else 0
        fc_table.update(
            url="command",
            command=fc.command,
            listen=f"tcpin:127.0.0.1:{port}",
            instance=slot,
            startup_timeout_s=fc.startup_timeout_s,
            answer_timeout_s=fc.answer_timeout_s,
        )
    data: dict = {"mission": mission, "fc": fc_table}
    if needs_can(campaign):
        # every flight on the same loopback servos, whether its own faults need them or not
        data["can"] = {"url": f"virtual:campaign-flight-{i}", "mode": "sim-drives"}
        data["can"]["mock_servos"] = True
    events = [
        {"when": f"t = {at!r}", "do": f.action, **f.where, **params} for f, at, params in fired
    ]
    if campaign.until.endswith(" s"):  # seconds of flight
        events.append({"when": f"t = {campaign.until_after_s!r}", "do": "end"})
    elif campaign.until.startswith(("apogee", "main")):
        ref = campaign.until.split()[0]
        events.append({"when": f"after {ref} + {campaign.until_after_s!r}", "do": "end"})
    if events:
        data["event"] = events
    if campaign.expect:
        data["expect"] = [_expect_entry(e) for e in campaign.expect]
    return data


def write_flight(campaign: Campaign, i: int, inputs: dict, folder: Path, slot: int = 0) -> Path:
    """Write flight ``i``'s rocket.toml and mission.toml into ``folder``; the mission file."""
    from hil.config.toml_write import dumps

    folder.mkdir(parents=True, exist_ok=True)
    head = f"# flight {i} of campaign {Path(campaign.path).name}\n"
    data = flight_data(campaign, inputs)
    motor = data.get("motor")
    if isinstance(motor, dict) and isinstance(motor.get("thrust_curve"), str):
        # the motor file where the rocket file has it, from wherever the flight is written
        base = Path(campaign.rocket_path).parent
        motor["thrust_curve"] = str((base / motor["thrust_curve"]).resolve())
    (folder / "rocket.toml").write_text(head + dumps(data))
    path = folder / "mission.toml"
    path.write_text(
        head
        + "# re-fly it alone: rocket-hil mission mission.toml\n"
        + dumps(mission_data(campaign, i, inputs, slot))
    )
    return path


def _get(summary: dict, key: str) -> object:
    value: object = summary
    for part in key.split("."):
        value = value.get(part) if isinstance(value, dict) else None
    return value


def outcomes_of(summary: dict, expect: tuple[DistExpect, ...] = ()) -> dict[str, object]:
    """A flight's outcomes from its mission summary: scalar keys, tables entry by entry
    (``chutes_fired_by.drogue``), the scorecard's max / rms / mean, and every expected key."""
    out: dict[str, object] = {}
    for key in SCALAR_OUTCOMES:
        if key in summary:
            out[key] = summary[key]
    out.setdefault("fc_fate", "ok")
    for key in ("fc_crashed", "fc_hung", "fc_refused"):
        out.setdefault(key, False)
    for key in TABLE_OUTCOMES:
        for name, v in sorted((summary.get(key) or {}).items()):
            out[f"{key}.{name}"] = v
    for key in SCORE_OUTCOMES:
        table = summary.get(key)
        if isinstance(table, dict):
            for entry in ("max", "rms", "mean"):
                out[f"{key}.{entry}"] = table.get(entry)
    for e in expect:
        out[e.key] = _get(summary, e.key)
    return {k: v for k, v in out.items() if isinstance(v, str | int | float | bool) or v is None}


def fly_fc_flight(campaign: Campaign, i: int, inputs: dict, out: dict, slot: int = 0) -> dict:
    """Fly flight ``i`` as its mission; ``out`` (the Result) gains the flight's summary
    keys, ``outcomes`` and ``expectations`` (campaign expectation -> kept by this flight).
    A flight computer that crashes, hangs or never connects is that flight's outcome."""
    import shutil

    from hil.campaign.result import _take
    from hil.missions.mission_file import load_mission
    from hil.missions.mission_run import MissionRunner

    assert campaign.run_dir is not None
    folder = Path(campaign.run_dir) / f"flight-{i:05d}"
    try:
        flight_rocket(campaign, i, inputs)  # a drawn value the rocket file refuses
        for old in folder.glob("*/"):  # a flight cut short flies again
            shutil.rmtree(old, ignore_errors=True)
        mission = load_mission(write_flight(campaign, i, inputs, folder, slot))
        _, summary = MissionRunner(mission, str(folder), out=io.StringIO()).run()
    except BaseException as exc:  # noqa: BLE001 (a flight that breaks must not end the campaign)
        if isinstance(exc, KeyboardInterrupt | SystemExit | Stop):
            raise
        out.update(status="failed", error=f"{type(exc).__name__}: {exc}", outcomes={})
        out["expectations"] = {e.name: False for e in campaign.expect}
        return out
    ended = str(summary.get("ended", ""))
    if ended == "terminated" and summary.get("signal"):
        raise Stop(summary["signal"])  # the signal was for the campaign: it ends here
    if ended == "interrupted":
        raise KeyboardInterrupt
    _take(out, summary)
    out["outcomes"] = outcomes_of(summary, campaign.expect)
    out["expectations"] = {
        e.name: not e.breaks(out["outcomes"].get(e.key)) for e in campaign.expect
    }
    out["warnings"] = " | ".join(str(w) for w in summary.get("warnings", []) or [])
    if ended not in COMPLETED:
        why = summary.get("why") or ""
        fate = out["outcomes"].get("fc_fate")
        if fate not in (None, "ok"):
            tail = str(out["outcomes"].get("fc_stderr_tail") or "").strip().splitlines()
            why = f"exit status {out['outcomes'].get('fc_exit_code')}" + (
                f": {tail[-1]}" if tail else ""
            )
        out.update(status="failed", error=f"{ended}" + (f" ({why})" if why else ""))
    return out

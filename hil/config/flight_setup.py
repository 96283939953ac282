"""Build a flight (model, simulation, controller) from a loaded rocket file."""

from __future__ import annotations

from dataclasses import replace

from dynamics.control import FinMixer, RollDamper, Schedule
from dynamics.flight import FlightModel, PhysicsOptions
from dynamics.simulation import Simulation
from dynamics.staging import StackSpec, Staging
from dynamics.wind import WindField
from hil.config import RocketFile
from hil.errors import UserError


def build_model(rocket: RocketFile, options: PhysicsOptions = PhysicsOptions()) -> FlightModel:  # noqa: B008
    """The flight model (physics function and its precomputed parts) of a rocket file."""
    refuse_staged(rocket)
    return FlightModel(
        rocket.airframe,
        rocket.structure,
        rocket.motor,
        rocket.launch,
        rocket.environment.temperature_offset,
        options,
        pressure_scale=rocket.environment.pressure_scale,
    )


def refuse_staged(rocket: RocketFile, what: str = "this command") -> None:
    """A staged rocket flies offline only (``fly``, ``analyze``) for now: one line."""
    if rocket.stages:
        raise UserError(
            f"{rocket.path}: a staged rocket ([[stages]]): {what} does not fly stages yet; "
            "`rocket-hil fly` and `rocket-hil analyze` do"
        )


def stack_spec(rocket: RocketFile, options: PhysicsOptions = PhysicsOptions()) -> StackSpec:  # noqa: B008
    """The stages of a staged rocket file and where they fly."""
    return StackSpec(
        name=rocket.airframe.name,
        stages=rocket.stages,
        aero=rocket.airframe.aero,
        site=rocket.launch,
        temperature_offset=rocket.environment.temperature_offset,
        pressure_scale=rocket.environment.pressure_scale,
        options=options,
    )


def stage_holds(rocket: RocketFile) -> dict[str, float] | None:
    """A staged rocket's events the flight computer fires ([events.separation], and
    [events.ignition]: on a staged rocket the air start) and how long the simulator's own
    trigger of each waits as a fallback; None for a one-stage rocket."""
    if not rocket.stages:
        return None
    return {
        e.name: e.fallback_delay_s
        for e in rocket.hil.events
        if e.name in ("separation", "ignition")
    }


def fallback_holds(rocket: RocketFile) -> dict[str, float]:
    """Chutes the flight computer deploys ([events.drogue]/[events.main]) and how long
    their own trigger waits as a fallback (``fallback_delay_s``)."""
    chutes = {c.name for c in rocket.recovery.chutes()}
    return {e.name: e.fallback_delay_s for e in rocket.hil.events if e.name in chutes}


def build_simulation(
    rocket: RocketFile,
    seed: int | None = None,
    wind=None,
    fallback_hold: dict[str, float] | None = None,
    staged: bool = False,
    stage_hold: dict[str, float] | None = None,
) -> Simulation:
    """The simulation of a rocket file on its pad, in its (or the given) wind.

    ``fallback_hold``: see ``Simulation``; a flight-computer run passes
    ``fallback_holds(rocket)``, an offline flight none (its chutes fire on their own).
    ``staged``: the caller flies a staged rocket's stages (an offline flight); without
    it a staged rocket is refused (``refuse_staged``). ``stage_hold``: a HIL session's
    staged rocket, staged by its flight computer (``stage_holds``; see
    ``dynamics.staging.Staging``).
    """
    wind_model = wind if wind is not None else rocket.wind
    field = None
    if wind_model.speed > 0.0 or wind_model.turbulence_w20 > 0.0 or wind_model.table:
        field = WindField(wind_model, rocket.environment.seed if seed is None else seed)
    if rocket.stages and (staged or stage_hold is not None):
        staging = Staging(stack_spec(rocket), stage_hold)
        sim = Simulation(staging.model, rocket.recovery, rocket.servo_map(), field, fallback_hold)
        staging.attach(sim)
        return sim
    model = build_model(rocket)
    return Simulation(model, rocket.recovery, rocket.servo_map(), field, fallback_hold)


def build_controller(rocket: RocketFile, law: str | None = None):
    """The built-in control law named in the file (or overridden), or None."""
    spec = rocket.control if law is None else replace(rocket.control, law=law)
    if spec.law == "none":
        return None
    mixer = FinMixer(rocket.airframe, spec.fins)
    if spec.law == "roll-damping":
        return RollDamper(mixer, spec.roll_gain)
    return Schedule(mixer, spec.schedule)

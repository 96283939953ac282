"""The flight summary: key figures of a flown trajectory (the `fly` JSON keys)."""

from __future__ import annotations

import math
from collections.abc import Iterable

from dynamics import state as sv
from dynamics.aero.validity import ValidityTracker
from dynamics.atmosphere import H_MAX
from dynamics.flight import FREE
from dynamics.simulation import Sample, Simulation
from dynamics.stability import stability_check

ALPHA_MIN_AIRSPEED = 20.0  # m/s: below this (near a vertical apogee) alpha is not meaningful
CHUTE_CLIMB_WARN = 10.0  # m/s: a chute opened climbing faster than this is warned of


class FlightStats:
    """Running extremes of a flight, fed one logged sample at a time.

    ``max_accel_mps2`` is the largest specific force (what an accelerometer at the CG
    reads); ``max_alpha_deg`` the largest total angle of attack in free flight before
    apogee above 20 m/s (and at the airspeed's fall through 20 m/s, interpolated within
    the step); ``min_static_margin_cal`` the smallest margin in that phase.
    """

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self.max_speed = self.max_mach = self.max_accel = self.max_alpha = 0.0
        self.min_sm = math.inf
        self.first_sm: float | None = None
        self.validity = ValidityTracker(sim.model.airframe)
        self.warnings: list[dict] = []
        self._t_prev: float | None = None
        self._alpha_prev: tuple[float, float] | None = None  # (airspeed, alpha deg)
        model = sim.model
        self.stability = stability_check(model.airframe, model.mass, model.aero)
        self.max_h_msl = -math.inf
        self._h_site = model.site.altitude
        self._name = model.airframe.name  # a staged flight's model changes; its name stays

    def update(self, row: Sample, margin: bool = True) -> None:
        """Take one flight sample into the maxima (and the margin, if ``margin``)."""
        s = row.s
        speed = math.sqrt(s[sv.U] * s[sv.U] + s[sv.V] * s[sv.V] + s[sv.W] * s[sv.W])
        if speed > self.max_speed:
            self.max_speed = speed
        if row.mach > self.max_mach:
            self.max_mach = row.mach
        if row.mass > 0.0:
            a = math.sqrt(row.fx * row.fx + row.fy * row.fy + row.fz * row.fz) / row.mass
            if a > self.max_accel:
                self.max_accel = a
        h_msl = self._h_site - s[sv.D]
        if h_msl > self.max_h_msl:
            self.max_h_msl = h_msl
        rec = self.sim.record
        dt = 0.0 if self._t_prev is None else row.t - self._t_prev
        self._t_prev = row.t
        if row.phase == FREE and row.airspeed > ALPHA_MIN_AIRSPEED:
            # the validity envelope of the conventions page, warned once per condition
            for msg in self.validity.update(row.mach, row.alpha, row.beta, dt):
                self.warnings.append({"t_s": row.t, "warning": msg})
        if row.phase == FREE and (rec.t_apogee is None or row.t <= rec.t_apogee):
            ca = math.cos(row.alpha) * math.cos(row.beta)
            alpha = math.degrees(math.acos(max(-1.0, min(1.0, ca))))
            speed_air = row.airspeed
            if speed_air > ALPHA_MIN_AIRSPEED:
                if alpha > self.max_alpha:
                    self.max_alpha = alpha
            elif self._alpha_prev is not None and self._alpha_prev[0] > ALPHA_MIN_AIRSPEED:
                # the airspeed fell through the cut within the step (near apogee, where
                # alpha grows as it falls): alpha at the cut, interpolated in airspeed, so
                # the figure does not depend on where the step ends
                v0, a0 = self._alpha_prev
                f = (v0 - ALPHA_MIN_AIRSPEED) / (v0 - speed_air)
                cut = a0 + f * (alpha - a0)
                if cut > self.max_alpha:
                    self.max_alpha = cut
            self._alpha_prev = (speed_air, alpha)
            if margin:
                sm = self._model(row).aero.static_margin(row.mach, row.x_cg)
                if sm < self.min_sm:
                    self.min_sm = sm
        elif self.first_sm is None:
            self.first_sm = self._model(row).aero.static_margin(row.mach, row.x_cg)

    def _model(self, row: Sample):
        """The model that flew ``row`` (a staged flight's stack, then what is left)."""
        staging = self.sim.staging
        return self.sim.model if staging is None else staging.model_at(row.t)

    def result(self) -> dict:
        """The flight's figures (the ``fly`` summary keys)."""
        sim, rec = self.sim, self.sim.record
        min_sm = self.min_sm if not math.isinf(self.min_sm) else self.first_sm
        landed = rec.t_landing is not None
        negative = self.stability.negative or (min_sm is not None and min_sm < 0.0)
        out = {
            "rocket": self._name,
            "apogee_m": rec.apogee_m,
            "t_apogee_s": rec.t_apogee,
            "max_speed_mps": self.max_speed,
            "max_mach": self.max_mach,
            "max_accel_mps2": self.max_accel,
            "rail_exit_speed_mps": rec.rail_exit_speed if rec.t_rail_exit is not None else None,
            "t_rail_exit_s": rec.t_rail_exit,
            "burnout_time_s": rec.t_burnout,
            "t_landing_s": rec.t_landing,
            "landing_north_m": rec.landing_ne[0] if landed else None,
            "landing_east_m": rec.landing_ne[1] if landed else None,
            "max_alpha_deg": self.max_alpha,
            "min_static_margin_cal": min_sm,
            "chutes_deployed_s": dict(rec.chute_fired),
            "chutes_fired_by": dict(rec.chute_fired_by),
            "t_end_s": sim.t,
            "events": [{"t_s": e.t, "event": e.name, "detail": e.detail} for e in sim.events],
            "validity_warnings": list(self.warnings),
            "outside_envelope": self.validity.summary(),
            "static_margin_negative": negative,
            "static_margin_preflight_cal": self.stability.margin_cal,
            "energy_audit": sim.audit.result(),
            "warnings": self.flight_warnings(min_sm),
        }
        if sim.staging is not None:
            out.update(staged_result(sim))
            for body in sim.staging.dropped:
                audit = body.sim.audit.warning()
                if audit:
                    out["warnings"].append(f"{body.name}: {audit}")
        return out

    def flight_warnings(self, min_sm: float | None) -> list[str]:
        """What the user must not miss: instability, no fins, a chute opened in a fast
        climb (over 10 m/s up), a flight cut short."""
        out = self.stability.warnings()
        if min_sm is not None and min_sm < 0.0 and not self.stability.negative:
            out.append(f"the static margin went negative in flight (min {min_sm:.2f} cal)")
        if self.max_h_msl > H_MAX:
            out.append(
                f"the flight left the standard atmosphere ({self.max_h_msl / 1000:.0f} km "
                f"MSL > {H_MAX / 1000:.0f} km): the air above is held at its {H_MAX / 1000:.0f}"
                " km value"
            )
        audit = self.sim.audit.warning()
        if audit:
            out.append(audit)
        rec = self.sim.record
        for name, climb in rec.chute_climb_mps.items():
            if climb > CHUTE_CLIMB_WARN:
                t = rec.chute_fired[name]
                ahead = (
                    f", {rec.t_apogee - t:.1f} s before apogee"
                    if rec.t_apogee is not None and rec.t_apogee > t
                    else ""
                )
                out.append(
                    f"the {name} opened at {t:.2f} s flight time while the rocket still "
                    f"climbed at {climb:.1f} m/s{ahead}: time it to apogee (a later "
                    'delay or trigger = "apogee")'
                )
        for e in self.sim.events:
            if e.name in ("rail_stuck", "step_limit"):
                out.append(f"the flight ended at {e.t:.1f} s: {e.name} ({e.detail})")
        return out


def staged_result(sim: Simulation) -> dict:
    """A staged flight's keys: ``stage_events`` (separation, ignition: who fired each,
    when, the altitude, speed and tilt from vertical there), and for each stage that
    dropped away its own flight, the first (the bottom stage) also as ``booster``."""
    dropped = []
    for body in sim.staging.dropped:
        rec = body.sim.record
        landed = rec.t_landing is not None
        dropped.append(
            {
                "stage": body.name,
                "apogee_m": rec.apogee_m,
                "t_apogee_s": rec.t_apogee,
                "t_landing_s": rec.t_landing,
                "landing_north_m": rec.landing_ne[0] if landed else None,
                "landing_east_m": rec.landing_ne[1] if landed else None,
                "chutes_deployed_s": dict(rec.chute_fired),
                "events": [
                    {"t_s": e.t, "event": e.name, "detail": e.detail} for e in body.sim.events
                ],
                "energy_audit": body.sim.audit.result(),
            }
        )
    events = sim.staging.events
    out: dict = {"stage_events": [dict(e) for e in events], "dropped_stages": dropped}
    if dropped:
        out["booster"] = dropped[0]
    out.update(stage_figures(events, sim.staging.spec.stages[0].name))
    return out


def stage_figures(events: list[dict], top: str) -> dict:
    """Flat figures of the stage events: who fired each kind (the first of it), when
    (flight time), and at the top stage's (the sustainer's) ignition its tilt from
    vertical, altitude and whether it lit; None where it never happened."""
    first = {}
    for e in events:
        first.setdefault(e["event"], e)
    sep, ign = first.get("separation"), first.get("ignition")
    top_ign = next((e for e in events if e["event"] == "ignition" and e["stage"] == top), None)
    return {
        "stage_fired_by": {k: e["by"] for k, e in first.items()},
        "separation_t_s": None if sep is None else sep["t_s"],
        "separation_altitude_m": None if sep is None else sep["altitude_m"],
        "ignition_t_s": None if ign is None else ign["t_s"],
        "sustainer_ignition_tilt_deg": None if top_ign is None else top_ign["tilt_deg"],
        "sustainer_ignition_altitude_m": None if top_ign is None else top_ign["altitude_m"],
        "sustainer_lit": None if top_ign is None else top_ign.get("lit", True),
    }


def summarize(sim: Simulation, rows: Iterable[Sample]) -> dict:
    """The summary dict of a flight; None where the flight never got there."""
    stats = FlightStats(sim)
    for row in rows:
        stats.update(row)
    return stats.result()

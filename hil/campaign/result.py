"""One flight's row of a campaign: the summary keys kept per flight and its energy audit."""

from __future__ import annotations

import math

# the numeric summary keys of `fly` kept per flight (and landing_distance_m, derived)
OUTPUT_KEYS = (
    "apogee_m",
    "t_apogee_s",
    "max_speed_mps",
    "max_mach",
    "max_accel_mps2",
    "rail_exit_speed_mps",
    "t_rail_exit_s",
    "burnout_time_s",
    "t_landing_s",
    "landing_north_m",
    "landing_east_m",
    "landing_distance_m",
    "max_alpha_deg",
    "min_static_margin_cal",
    "static_margin_preflight_cal",
    "t_end_s",
)

# the flight summary's energy audit, kept per flight (None when the summary has none)
AUDIT_KEYS = ("energy_rise_j_per_kg", "energy_tolerance_j_per_kg", "energy_rise_t_s")

# flight, status ("ok" | "failed"), error, warnings, every OUTPUT_KEYS and AUDIT_KEYS value,
# energy_audit ("passed" | "failed" | "" when the summary has no audit)
Result = dict


def _number(v: object) -> float | None:
    ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
    return float(v) if ok else None


def energy_fields(summary: dict) -> dict:
    """A flight summary's ``energy_audit`` as the Result's ``energy_audit`` ("passed",
    "failed", or "" for a summary without one, which counts as passing) and AUDIT_KEYS."""
    audit = summary.get("energy_audit")
    if not isinstance(audit, dict):
        return {"energy_audit": "", **dict.fromkeys(AUDIT_KEYS)}
    within = audit.get("within_tolerance")
    return {
        "energy_audit": "" if within is None else ("passed" if within else "failed"),
        "energy_rise_j_per_kg": _number(audit.get("max_rise_j_per_kg")),
        "energy_tolerance_j_per_kg": _number(audit.get("tolerance")),
        "energy_rise_t_s": _number(audit.get("t_s")),
    }


def _blank(i: int) -> Result:
    out: Result = {"flight": i, "status": "ok", "error": "", "warnings": ""}
    out.update(dict.fromkeys(OUTPUT_KEYS))
    out.update(energy_fields({}))
    return out


def _take(out: Result, summary: dict) -> None:
    """The summary's numeric OUTPUT_KEYS and its energy audit into ``out``."""
    for key in OUTPUT_KEYS:
        v = _number(summary.get(key))
        if v is not None:
            out[key] = v
    out.update(energy_fields(summary))

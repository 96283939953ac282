"""The campaign file: ``[campaign]`` (rocket or mission, flights, seed, until, the
suspect-flight limits) and ``[vary."key"]``.

Every ``vary`` key is a dotted path into the rocket file (``mass.dry_mass``,
``fins.tail.cant_deg``, ``body.1.length``, ``recovery.drogue.cd_area``...): an array of
tables is indexed by position or by a table's ``name``. A key may be one the rocket file
leaves out (``motor.thrust_scale``, ``launch.azimuth_deg``...): its base value is then the
loader's default; an optional key with no default (``environment.ground_temperature``)
takes ``normal``, ``uniform`` or ``choice``, not ``sigma``. Every problem is a one-line
``ConfigError`` naming the campaign file.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

from hil.campaign.fc_spec import DistExpect, FaultSpec, FcCampaign
from hil.config.reader import Table, load_toml
from hil.config.rocket_file import rocket_from_data
from hil.errors import ConfigError
from hil.openrocket.rocket_source import rocket_data

DISTRIBUTIONS = ("sigma", "normal", "uniform", "choice")
UNTIL = ("ground", "apogee")
MAX_FLIGHTS = 1_000_000
MAX_CHOICES = 10_000
# the suspect-flight rules' defaults (hil/campaign/suspect.py says why these values)
SUSPECT_ALPHA_DEG = 45.0
SUSPECT_SIGMA = 8.0

Step = str | int  # a table key, or an index into an array of tables


@dataclass(frozen=True)
class Variation:
    """One varied key: where it sits in the rocket data and how it is drawn."""

    key: str  # as written in the campaign file: "fins.tail.cant_deg"
    loader_key: str  # as the rocket loader names it: "fins[0].cant_deg"
    steps: tuple[Step, ...]  # the path into the parsed rocket TOML
    base: object  # the rocket file's value (or the loader's default)
    kind: str  # one of DISTRIBUTIONS
    params: tuple  # sigma: (sigma,); normal: (mean, sigma); uniform: (lo, hi); choice: values

    @property
    def numeric(self) -> bool:
        """True when every value it can draw is a number (for correlations)."""
        return self.kind != "choice" or all(_is_number(v) for v in self.params)


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file."""

    path: str
    rocket_path: str
    rocket_data: dict
    flights: int
    seed: int
    until: str
    vary: tuple[Variation, ...] = field(default=())
    mission_path: str | None = None  # a closed-loop campaign: each flight is this mission
    # the mission file's data as a flight flies it (its rocket "rocket.toml" beside it, its
    # name kept): it travels with the campaign, so no worker reads the mission file
    mission_data: dict | None = None
    run_dir: str | None = None  # where mission flights keep their run folders
    # a flight above this max_alpha_deg is suspect (tumbled)
    suspect_alpha_deg: float = SUSPECT_ALPHA_DEG
    # a flight this many robust sigmas from the median is suspect (an outlier)
    suspect_sigma: float = SUSPECT_SIGMA
    # a flight-computer campaign: each flight a lockstep session against this FC
    # (hil/campaign/fc_spec.py), with faults drawn per flight and distribution bounds
    fc: FcCampaign | None = None
    faults: tuple[FaultSpec, ...] = ()
    expect: tuple[DistExpect, ...] = ()
    until_after_s: float = 0.0  # until = "apogee + 5": 5.0
    keep_runs: bool = False  # every flight's run folder kept (else the failing ones)

    def with_overrides(self, flights: int | None = None, seed: int | None = None) -> Campaign:
        """The campaign with the command line's --flights / --seed in place of the file's."""
        from dataclasses import replace

        return replace(
            self,
            flights=self.flights if flights is None else flights,
            seed=self.seed if seed is None else seed,
        )


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def load_campaign(
    path: str | Path, fc_kind: str | None = None, fc_command: str | None = None
) -> Campaign:
    """Read and check a campaign file and its rocket file (nothing is flown); ``fc_kind``
    / ``fc_command`` (--fc, --fc-command) make it a flight-computer campaign."""
    from hil.campaign.fc_spec import parse_expect, parse_faults, parse_fc, parse_until

    path = Path(path)
    top = Table(load_toml(path), path)
    c = top.table("campaign", required=True)
    fc = None
    if c.has("fc") or fc_kind is not None or fc_command is not None:
        fc = parse_fc(c.table("fc"), fc_kind, fc_command)
    faults = parse_faults(c.table("faults"))
    expect = parse_expect(c.table("expect"))
    if fc is None and (faults or expect):
        raise c.error(
            "faults" if faults else "expect",
            "faults and distribution expectations need the flight computer in the loop",
            None,
            '[campaign.fc] kind = "mock", or --fc mock / --fc-command CMD',
        )
    until_after = 0.0
    has_rocket, has_mission = c.has("rocket"), c.has("mission")
    if has_rocket == has_mission:
        raise c.error(
            "rocket",
            "give rocket (offline flights) or mission (closed loop), exactly one",
            None,
            'rocket = "rocket.toml" (relative to the campaign file)',
        )
    mission_path = mission_data = None
    if has_mission:
        rel = c.get("mission", str)
        mission_file = (path.parent / rel).resolve()
        if not mission_file.is_file():
            raise c.error(
                "mission", "no such mission file", rel, "a path relative to the campaign file"
            )
        if c.has("until"):
            raise c.error(
                "until",
                "a mission campaign flies each mission to its own end",
                c.raw("until"),
                "no until with mission = ...",
            )
        mission_path = str(mission_file)
        rocket_path, data = _mission_rocket(mission_file)
        mission_data = _mission_data(mission_file)
        until = "mission"
    else:
        rel = c.get("rocket", str)
        rocket_path = (path.parent / rel).resolve()
        if not rocket_path.is_file():
            raise c.error(
                "rocket", "no such rocket file", rel, "a path relative to the campaign file"
            )
        data = rocket_data(rocket_path)  # a TOML rocket file or an OpenRocket design
        until = None
    flights = c.get("flights", int, 100, lo=1, hi=MAX_FLIGHTS)
    seed = c.get("seed", int, 0, lo=0, hi=2**63 - 1)
    if until is None and fc is not None:
        until, until_after = parse_until(c, c.raw("until", "ground"))
        if until == "time":
            until = f"{until_after:g} s"
        elif until_after:
            until = f"{until} + {until_after:g}"
    elif until is None:
        until = c.get("until", str, "ground", choices=UNTIL)
    alpha_limit = c.get("suspect_alpha_deg", float, SUSPECT_ALPHA_DEG, positive=True, hi=180.0)
    sigma_limit = c.get("suspect_sigma", float, SUSPECT_SIGMA, lo=2.0)
    c.finish()
    defaults: dict[str, object] = {}
    rocket_from_data(data, rocket_path, defaults)  # the unvaried rocket must load
    vary_table = top.table("vary")
    variations = []
    for key, value in vary_table.data.items():
        t = Table(value, path, f'vary."{key}"') if isinstance(value, dict) else None
        if t is None:
            raise vary_table.error(key, "must be a table", value, f'[vary."{key}"] sigma = ...')
        vary_table.raw(key)
        variations.append(_variation(t, str(key), data, defaults, rocket_path))
    vary_table.finish()
    top.finish()
    return Campaign(
        path=str(path),
        rocket_path=str(rocket_path),
        rocket_data=data,
        flights=flights,
        seed=seed,
        until=until,
        vary=tuple(variations),
        mission_path=mission_path,
        mission_data=mission_data,
        suspect_alpha_deg=alpha_limit,
        suspect_sigma=sigma_limit,
        fc=fc,
        faults=faults,
        expect=expect,
        until_after_s=until_after,
    )


def _mission_data(mission_file: Path) -> dict:
    """The mission file's data for a flight's own folder: ``rocket = "rocket.toml"`` (the
    flight's rocket, written beside it) and the name it has here (a mission without a
    name is named after its file)."""
    import copy

    data = copy.deepcopy(load_toml(mission_file))
    mission = data["mission"]  # load_mission has checked it
    mission["rocket"] = "rocket.toml"
    mission.setdefault("name", mission_file.stem)
    return data


def _mission_rocket(mission_file: Path) -> tuple[Path, dict]:
    """The mission's rocket file and its data with the mission's overrides merged in (the
    motor file made absolute, so a flight's rocket can be written anywhere)."""
    import copy

    from hil.missions.mission_file import load_mission
    from hil.missions.mission_run import _merge

    mission = load_mission(mission_file)
    data = _merge(copy.deepcopy(rocket_data(mission.rocket)), mission.overrides)
    motor = data.get("motor", {})
    if isinstance(motor, dict) and isinstance(motor.get("thrust_curve"), str):
        motor["thrust_curve"] = str((mission.rocket.parent / motor["thrust_curve"]).resolve())
    return mission.rocket, data


def _variation(t: Table, key: str, data: dict, defaults: dict, rocket: Path) -> Variation:
    steps, loader_key, base = resolve(t, key, data, defaults, rocket)
    given = [d for d in DISTRIBUTIONS if t.has(d)]
    if len(given) != 1:
        raise _key_error(
            t,
            "give exactly one distribution" + (f", not {' and '.join(given)}" if given else ""),
            None,
            "sigma = S, normal = [mean, sigma], uniform = [lo, hi] or choice = [v, ...]",
        )
    kind = given[0]
    if base is None and kind == "sigma":
        raise t.error(
            kind,
            f"the rocket file leaves {loader_key} out (it has no value of its own): sigma has "
            "nothing to vary about",
            None,
            "normal = [mean, sigma], uniform = [lo, hi] or choice = [v, ...]",
        )
    if base is not None and kind != "choice" and not _is_number(base):
        raise t.error(
            kind,
            f"{loader_key} is not a number in the rocket file ({base!r}): only choice applies",
            None,
            "choice = [v, ...]",
        )
    if kind == "sigma":
        params: tuple = (t.get("sigma", float, nonneg=True),)
    elif kind == "normal":
        mean, sigma = t.numbers("normal", length=2)
        if sigma < 0.0:
            raise t.error("normal", "sigma must not be negative", [mean, sigma], "[mean, sigma]")
        params = (mean, sigma)
    elif kind == "uniform":
        lo, hi = t.numbers("uniform", length=2)
        if not lo <= hi:
            raise t.error("uniform", "lo must not exceed hi", [lo, hi], "[lo, hi]")
        params = (lo, hi)
    else:
        values = t.raw("choice")
        ok = isinstance(values, list) and 0 < len(values) <= MAX_CHOICES
        ok = ok and all(isinstance(v, int | float | str | bool) for v in values)
        ok = ok and all(math.isfinite(v) for v in values if _is_number(v))
        if not ok:
            raise t.error(
                "choice", "wrong type", values, f"a list of 1..{MAX_CHOICES} finite values"
            )
        params = tuple(values)
    t.finish()
    return Variation(key, loader_key, steps, base, kind, params)


def resolve(
    t: Table, key: str, data: dict, defaults: dict, rocket: Path
) -> tuple[tuple[Step, ...], str, object]:
    """The path of dotted ``key`` into the rocket data, its loader name and base value."""
    parts = key.split(".")
    if len(parts) < 2 or not all(parts):
        raise _key_error(t, "not a dotted rocket-file key", None, 'e.g. "mass.dry_mass"')
    node: object = data
    steps: list[Step] = []
    names: list[str] = []
    for depth, part in enumerate(parts[:-1]):
        where = ".".join(parts[:depth]) or "the top level"
        if isinstance(node, dict):
            if part not in node:
                if _absent_table_ok(defaults, names, part):
                    node = {}
                    steps.append(part)
                    names.append(part)
                    continue
                raise _bad_key(t, key, rocket, part, where, _tables_of(node))
            steps.append(part)
            names.append(part)
            node = node[part]
            if isinstance(node, list):  # an array of tables: the next part picks one
                continue
        elif isinstance(node, list):
            index = _pick(node, part)
            if index is None:
                labels = [str(i) for i in range(len(node))]
                labels += [str(v["name"]) for v in node if isinstance(v, dict) and "name" in v]
                raise _bad_key(t, key, rocket, part, where, labels)
            steps.append(index)
            names[-1] = f"{names[-1]}[{index}]"
            node = node[index]
        else:
            raise _bad_key(t, key, rocket, part, where, [])
    if isinstance(node, list):
        raise _key_error(t, f"{'.'.join(parts[:-1])} is an array of tables: name one or index it")
    if not isinstance(node, dict):
        raise _bad_key(t, key, rocket, parts[-1], ".".join(parts[:-1]), [])
    leaf = parts[-1]
    loader_key = ".".join([*names, leaf])
    if leaf in node:
        base = node[leaf]
        if isinstance(base, dict | list):
            raise _key_error(t, f"{loader_key} is not a single value", None, "a scalar key")
    elif loader_key in defaults:
        base = defaults[loader_key]
    else:
        prefix = ".".join(names) + "."
        nearby = [k for k, v in node.items() if not isinstance(v, dict | list)]
        nearby += [k[len(prefix) :] for k in defaults if k.startswith(prefix)]
        nearby = [k for k in nearby if "." not in k]
        raise _bad_key(t, key, rocket, leaf, ".".join(parts[:-1]), nearby)
    return tuple(steps), loader_key, base


def _absent_table_ok(defaults: dict, names: list[str], part: str) -> bool:
    """A table the rocket file leaves out whose keys have defaults ([wind], [aero]...)."""
    prefix = ".".join([*names, part]) + "."
    return any(k.startswith(prefix) for k in defaults)


def _tables_of(node: dict) -> list[str]:
    return [k for k, v in node.items() if isinstance(v, dict | list)]


def _pick(tables: list, part: str) -> int | None:
    for i, v in enumerate(tables):
        if isinstance(v, dict) and v.get("name") == part:
            return i
    if part.isdigit() and int(part) < len(tables):
        return int(part)
    return None


def _key_error(t: Table, problem: str, value: object = None, expected: str = "") -> ConfigError:
    """An error about the varied key itself (named as the campaign file writes it)."""
    return ConfigError(t.file, t.path, problem, value, expected)


def _bad_key(
    t: Table, key: str, rocket: Path, part: str, where: str, valid: list[str]
) -> ConfigError:
    valid = sorted(set(valid))
    close = difflib.get_close_matches(part, valid, n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return _key_error(
        t,
        f"{rocket.name} has no {part!r} in {where}{hint}",
        None,
        f"one of {', '.join(valid)}" if valid else "a key of the rocket file",
    )

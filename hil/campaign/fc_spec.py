"""A campaign's flight computer, its faults and its expectations over the distribution:
``[campaign.fc]``, ``[campaign.faults."TARGET"]`` and ``[campaign.expect]``.

``[campaign.fc]``: ``kind`` ("mock": the loopback FC in each flight's process; "command":
a program started per flight from ``command``), ``port_base`` (flight i of slot s listens
on port_base + s; 0: a free port, given to the command as {port}), ``startup_timeout_s``,
``answer_timeout_s``, ``slots``, ``reuse``, ``launch_on``, ``rate_hz`` and, for the mock,
the keys of a mission's ``[fc]`` table (kp, placement, fins, drogue_channel,
telemetry_hz...).

``[campaign.faults."TARGET"]``: ``kind``, ``probability``, ``at_s`` and the mission
event's own keys; TARGET.kind names a mission fault action (``servo.canards[1]`` with
``stuck`` is ``servo-stuck`` on servo ``canards[1]``; ``sensor.baro`` ``dropout``;
``gps`` ``loss``; ``link`` ``drop`` or ``latency``). Any number may be a distribution
(``{uniform = [lo, hi]}``, ``{normal = [mean, sigma]}``, ``{choice = [...]}``).

``[campaign.expect]``: ``"KEY" = {RULE = BOUND, ...}`` over the flights' outcomes, KEY a
mission summary key (dotted into a table): ``p50_max``... ``p99_max``, ``p01_min``...,
``mean_max``, ``mean_min``, ``max``, ``min``; ``equals`` (with ``share_min``, default 1).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field

from hil.config.reader import Table
from hil.errors import ConfigError

FC_KINDS = ("mock", "command")
# [campaign.fc] keys of the campaign itself; the others go to each flight's mission [fc]
OWN_FC_KEYS = (
    "kind",
    "command",
    "port_base",
    "startup_timeout_s",
    "answer_timeout_s",
    "slots",
    "reuse",
    "launch_on",
    "rate_hz",
)
QUANTILES = {"p01": 1.0, "p05": 5.0, "p50": 50.0, "p95": 95.0, "p99": 99.0}
RULES = (
    *(f"{q}_{side}" for q in QUANTILES for side in ("max", "min")),
    "mean_max",
    "mean_min",
    "max",
    "min",
)
FAULT_GROUPS = {"servo": "servo", "sensor": "sensor", "gps": "gps", "link": "link"}
_UNTIL = re.compile(r"^(ground|apogee|main)(?:\s*\+\s*([0-9.]+)\s*(?:s)?)?$")


@dataclass(frozen=True)
class Draw:
    """A number given as is or drawn per flight: (kind, params), kind "fixed" too."""

    kind: str
    params: tuple

    def sample(self, rng) -> object:
        """One value (a fixed value is returned without touching ``rng``)."""
        if self.kind == "fixed":
            return self.params[0]
        if self.kind == "uniform":
            return float(rng.uniform(*self.params))
        if self.kind == "normal":
            return float(rng.normal(*self.params))
        return self.params[int(rng.integers(len(self.params)))]


@dataclass(frozen=True)
class FaultSpec:
    """One ``[campaign.faults."TARGET"]`` table."""

    target: str  # as written: "servo.canards[1]"
    kind: str  # "stuck"
    action: str  # the mission event: "servo-stuck"
    probability: float
    at_s: Draw  # flight time, s after launch
    params: tuple[tuple[str, Draw], ...]  # the event's own keys (position_deg, duration...)
    where: dict = field(default_factory=dict, compare=False)  # servo / sensor key

    @property
    def column(self) -> str:
        """Its name in inputs.csv and in a flight's faults."""
        return f"fault.{self.target}.{self.kind}"


@dataclass(frozen=True)
class FcCampaign:
    """``[campaign.fc]`` with the command line's --fc / --fc-command in place."""

    kind: str = "mock"
    command: str = ""
    port_base: int = 0
    startup_timeout_s: float = 30.0
    answer_timeout_s: float = 10.0
    slots: int | None = None
    reuse: bool = False
    launch_on: str = "now"
    rate_hz: float | None = None
    mission_fc: dict = field(default_factory=dict)  # the mock's [fc] keys


@dataclass(frozen=True)
class DistExpect:
    """One ``[campaign.expect]`` entry: a bound on the distribution of an outcome key."""

    key: str
    rule: str  # one of RULES, or "share" (equals)
    bound: float | None  # the quantile's or mean's bound; the share's minimum
    equals: object = None

    @property
    def name(self) -> str:
        """How it is named in the output: ``KEY RULE BOUND``."""
        if self.rule == "share":
            return f"{self.key} == {self.equals!r} share >= {self.bound:g}"
        return f"{self.key} {self.rule} {self.bound:g}"

    def breaks(self, value: object) -> bool:
        """Whether one flight's value goes against it (no value always does)."""
        if self.rule == "share":
            return value != self.equals
        if not _is_number(value):
            return True
        return value > self.bound if self.rule.endswith("max") else value < self.bound


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def parse_until(t: Table, text: object) -> tuple[str, float]:
    """``until`` of a flight-computer campaign: ("ground" | "apogee" | "main", seconds
    after; main: the main chute's deployment), or ("time", seconds of flight) for a
    number."""
    if _is_number(text) and text > 0:
        return "time", float(text)
    if not isinstance(text, str):
        raise t.error(
            "until", "not an end", text, '"ground", "apogee", "apogee + 5", "main + 5" or seconds'
        )
    m = _UNTIL.match(" ".join(text.strip().lower().split()))
    if not m or (m.group(1) == "ground" and m.group(2)):
        raise t.error(
            "until", "not an end", text, '"ground", "apogee", "apogee + 5", "main" or "main + 5"'
        )
    return m.group(1), float(m.group(2) or 0.0)


def _no_reuse(t: Table) -> bool:
    """``reuse``: only false. A flight computer kept between flights carries the last
    flight's state (its estimate, arming, parameters, a lockstep clock that cannot run
    backwards), so a flight would depend on those its slot flew before, the flights
    would differ with the slots, and a repro (a fresh FC) would not re-fly its flight."""
    if t.get("reuse", bool, False):
        raise t.error(
            "reuse",
            "not supported: a reused flight computer carries the previous flight's state "
            "(estimate, arming, its lockstep clock), so a flight would depend on the "
            "flights before it in its slot and its repro would not re-fly it",
            True,
            "reuse = false (a fresh flight computer per flight, the default)",
        )
    return False


def parse_fc(t: Table, kind: str | None, command: str | None) -> FcCampaign:
    """``[campaign.fc]`` (``t``), with --fc / --fc-command in place of kind and command."""
    from hil.missions.mission_file import FcSpec

    d = FcCampaign()
    if command is not None:
        kind = "command"
    kind = kind or t.get("kind", str, "command" if t.has("command") else "mock", choices=FC_KINDS)
    t.raw("kind", None)
    command = command if command is not None else t.get("command", str, "")
    if kind == "command" and not command.strip():
        raise t.error(
            "command", "a command flight computer needs its command", None, '"PROG {port}"'
        )
    if kind == "command":
        try:
            command.format(port=0, instance=0, workdir="w", seed=0)
        except (KeyError, IndexError, ValueError) as exc:
            raise t.error(
                "command",
                f"bad template ({exc})",
                command,
                "fields {port} {instance} {workdir} {seed}",
            ) from None
    fc = FcCampaign(
        kind=kind,
        command=command if kind == "command" else "",
        port_base=t.get("port_base", int, 0, lo=0, hi=65000),
        startup_timeout_s=t.get("startup_timeout_s", float, d.startup_timeout_s, positive=True),
        answer_timeout_s=t.get("answer_timeout_s", float, d.answer_timeout_s, positive=True),
        slots=t.get("slots", int, None, lo=1, hi=1024),
        reuse=_no_reuse(t),
        launch_on=t.get("launch_on", str, "now"),
        rate_hz=t.get("rate_hz", float, None, positive=True),
    )
    allowed = {f.name for f in dataclasses.fields(FcSpec)} - {
        "url",
        "listen",
        "command",
        "instance",
        "startup_timeout_s",
        "answer_timeout_s",
        "lockstep",
    }
    mission_fc = {}
    for key in list(t.data):
        if key in OWN_FC_KEYS:
            continue
        if key not in allowed:
            t.raw(key)
            raise t.error(
                key,
                "not a flight-computer key",
                None,
                "one of " + ", ".join(sorted(allowed | set(OWN_FC_KEYS))),
            )
        mission_fc[key] = t.raw(key)
    t.finish()
    return dataclasses.replace(fc, mission_fc=mission_fc)


def parse_draw(t: Table, key: str) -> Draw:
    """A number, or a one-key table ``{uniform = [lo, hi]}`` / ``normal`` / ``choice``."""
    raw = t.raw(key)
    if _is_number(raw):
        return Draw("fixed", (raw,))
    if isinstance(raw, str | bool):
        return Draw("fixed", (raw,))
    if isinstance(raw, dict) and len(raw) == 1:
        ((kind, p),) = raw.items()
        if (
            kind in ("uniform", "normal")
            and isinstance(p, list)
            and len(p) == 2
            and all(map(_is_number, p))
        ):
            if kind == "uniform" and p[0] > p[1]:
                raise t.error(key, "lo must not exceed hi", raw, "{uniform = [lo, hi]}")
            if kind == "normal" and p[1] < 0:
                raise t.error(key, "sigma must not be negative", raw, "{normal = [mean, sigma]}")
            return Draw(kind, (float(p[0]), float(p[1])))
        if kind == "choice" and isinstance(p, list) and p:
            return Draw("choice", tuple(p))
    raise t.error(
        key,
        "not a value or distribution",
        raw,
        "a number, {uniform = [lo, hi]}, {normal = [m, s]} or {choice = [...]}",
    )


def parse_faults(t: Table) -> tuple[FaultSpec, ...]:
    """Every ``[campaign.faults."TARGET"]`` table, in file order."""
    from hil.missions.mission_file import ACTIONS, SENSORS

    out = []
    for target, value in t.data.items():
        ft = Table(value, t.file, f'{t.path}."{target}"') if isinstance(value, dict) else None
        t.raw(target)
        if ft is None:
            raise t.error(target, "must be a table", value, f'[{t.path}."{target}"] kind = ...')
        group, _, rest = str(target).partition(".")
        if group not in FAULT_GROUPS or (group in ("servo", "sensor")) != bool(rest):
            raise ft.error(
                "kind",
                f"not a fault target: {target!r}",
                None,
                '"servo.NAME" (e.g. "servo.canards[1]"), "sensor.imu" (or baro, mag, gps, '
                'pitot), "gps" or "link"',
            )
        kinds = sorted(a[len(group) + 1 :] for a in ACTIONS if a.startswith(group + "-"))
        kind = ft.get("kind", str, choices=tuple(kinds))
        where: dict = {}
        if group == "servo":
            where = {"servo": rest}
        elif group == "sensor":
            if rest not in SENSORS:
                raise ft.error(
                    "kind", f"no sensor {rest!r}", target, "one of " + ", ".join(SENSORS)
                )
            where = {"sensor": rest}
        probability = ft.get("probability", float, 1.0, lo=0.0, hi=1.0)
        at_s = parse_draw(ft, "at_s") if ft.has("at_s") else Draw("fixed", (0.0,))
        params = tuple(
            (k, parse_draw(ft, k))
            for k in list(ft.data)
            if k not in ("kind", "probability", "at_s")
        )
        ft.finish()
        out.append(
            FaultSpec(str(target), kind, f"{group}-{kind}", probability, at_s, params, where)
        )
    t.finish()
    return tuple(out)


def parse_expect(t: Table) -> tuple[DistExpect, ...]:
    """Every ``[campaign.expect]`` entry (a key with several rules gives one per rule)."""
    from hil.missions.mission_file import check_summary_key

    out = []
    for key, value in t.data.items():
        et = Table(value, t.file, f'{t.path}."{key}"') if isinstance(value, dict) else None
        t.raw(key)
        if et is None:
            raise t.error(key, "must be a table", value, f'"{key}" = {{p99_max = 1.0}}')
        check = Table({"key": key}, t.file, f'{t.path}."{key}"')
        check_summary_key(check, str(key))
        if et.has("equals"):
            share = et.get("share_min", float, 1.0, lo=0.0, hi=1.0)
            out.append(DistExpect(str(key), "share", share, et.raw("equals")))
        elif et.has("share_min"):
            raise et.error("share_min", "a share needs equals", None, 'equals = "..."')
        for rule in RULES:
            if et.has(rule):
                out.append(DistExpect(str(key), rule, et.get(rule, float)))
        if not et.data:
            raise t.error(key, "no rule", value, "one of " + ", ".join((*RULES, "equals")))
        try:
            et.finish()
        except ConfigError as exc:
            raise et.error(
                exc.key.rsplit(".", 1)[-1],
                "not a rule",
                None,
                "one of " + ", ".join((*RULES, "equals", "share_min")),
            ) from None
    t.finish()
    return tuple(out)

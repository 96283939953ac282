"""Fuzzing the rocket-file reader with random mutations of the shipped rocket files.

Every mutated file (a value made NaN, inf, huge, tiny, negative, zero or of the wrong
type; a key deleted, renamed or duplicated; deep nesting; bytes that are not UTF-8; a
truncated file; a mutated motor file) is either a rocket that loads and whose analysis,
stability check and first flight steps are all finite numbers, or our ``UserError``
(config error): never another exception, and never a hang (each example runs under an
alarm). The default run is bounded (about 10 s); ``-m soak`` runs the long version and
prints the outcome classes.
"""

from __future__ import annotations

import collections
import json
import math
import re
import shutil
import signal
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dynamics.mass import MassModel
from dynamics.stability import stability_check
from hil.config import load_rocket
from hil.config.configs_path import configs_dir
from hil.config.flight_setup import build_simulation
from hil.errors import UserError
from hil.reports.analysis_report import analysis

SHIPPED = {p.name: p.read_text() for p in sorted(configs_dir().glob("*.toml"))}
MOTORS = {p.name: p.read_text() for p in sorted((configs_dir() / "motors").glob("*.eng"))}
ASSIGN = re.compile(r"^(\s*)([A-Za-z_][A-Za-z0-9_]*)(\s*=\s*)(.*?)(\s*(#.*)?)$")
HEADER = re.compile(r"^\s*\[\[?([A-Za-z0-9_.]+)\]\]?\s*$")
NUMBER = re.compile(r"(?<![A-Za-z_])[-+]?\d+(\.\d*)?([eE][-+]?\d+)?")
NUM_TOKENS = (
    "nan",
    "+nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-300",
    "-1e-300",
    "0",
    "0.0",
    "-0.0",
    "-1",
    "-1e6",
    "1e6",
    "1e12",
    "1e30",
    "123456789012345678901234567890",
)
OTHER_TOKENS = (
    '"text"',
    '""',
    "true",
    "[]",
    "[nan]",
    "[1e308, 1e308, 1e308]",
    "[[nan, nan], [nan, nan]]",
    "[[1.0, 2.0], [3.0]]",
    "{}",
    "{ a = 1 }",
    '"/dev/zero"',
    '"/etc/passwd"',
    '"."',
    '"motors"',
    "1979-05-27",
)
KINDS = (
    "value",
    "number",
    "scale",
    "delete",
    "rename",
    "duplicate",
    "deep",
    "bytes",
    "utf16",
    "truncate",
    "motor",
)
ALARM_S = 20.0  # a hang, not a slow example: each example takes well under a second

OUTCOMES: collections.Counter = collections.Counter()


class Hang(Exception):
    pass


def _on_alarm(signum, frame):
    raise Hang(f"no outcome within {ALARM_S} s")


@st.composite
def mutations(draw):
    """(rocket file name, rocket bytes, motor file name or None, motor text, description)."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    text = SHIPPED[name]
    lines = text.splitlines()
    assigns = [i for i, line in enumerate(lines) if ASSIGN.match(line)]
    headers = [i for i, line in enumerate(lines) if HEADER.match(line)]
    kind = draw(st.sampled_from(KINDS))
    motor_name = None
    motor_text = ""
    data: bytes
    if kind in ("value", "number", "scale", "deep"):
        i = draw(st.sampled_from(assigns))
        indent, key, eq, value, tail, _ = ASSIGN.match(lines[i]).groups()
        if kind == "value":
            new = draw(st.sampled_from(NUM_TOKENS + OTHER_TOKENS))
        elif kind == "deep":
            n = draw(st.sampled_from((10, 200, 1000, 5000)))
            new = "[" * n + "1" + "]" * n
        else:
            nums = list(NUMBER.finditer(value))
            if not nums:
                new = draw(st.sampled_from(NUM_TOKENS))
            else:
                m = draw(st.sampled_from(nums))
                if kind == "number":
                    tok = draw(st.sampled_from(NUM_TOKENS))
                else:
                    k = draw(st.integers(-15, 15))
                    sign = draw(st.sampled_from(("", "-")))
                    tok = f"{sign}{float(m.group()) * 10.0**k!r}"
                new = value[: m.start()] + tok + value[m.end() :]
        lines[i] = f"{indent}{key}{eq}{new}"
        desc = f"{kind}: {key} = {new[:60]}"
    elif kind == "delete":
        i = draw(st.sampled_from(assigns + headers))
        desc = f"delete: {lines[i].strip()}"
        del lines[i]
    elif kind == "rename":
        i = draw(st.sampled_from(assigns + headers))
        m = ASSIGN.match(lines[i]) or HEADER.match(lines[i])
        key = m.group(2) if m.re is ASSIGN else m.group(1)
        j = draw(st.integers(0, len(key) - 1))
        typo = draw(st.sampled_from((key[:j] + key[j + 1 :], key[:j] + "x" + key[j:], key.upper())))
        lines[i] = lines[i].replace(key, typo or "x", 1)
        desc = f"rename: {key} -> {typo}"
    elif kind == "duplicate":
        i = draw(st.sampled_from(assigns + headers))
        lines.insert(i, lines[i])
        desc = f"duplicate: {lines[i].strip()}"
    if kind == "motor":
        motor_name = draw(st.sampled_from(sorted(MOTORS)))
        mlines = MOTORS[motor_name].splitlines()
        j = draw(st.integers(0, len(mlines) - 1))
        nums = list(NUMBER.finditer(mlines[j]))
        if nums:
            m = draw(st.sampled_from(nums))
            tok = draw(st.sampled_from(NUM_TOKENS + ("x", "", "1 2 3")))
            mlines[j] = mlines[j][: m.start()] + tok + mlines[j][m.end() :]
        else:
            mlines[j] = draw(st.sampled_from(("", "X", "0 0", "; comment")))
        motor_text = "\n".join(mlines) + "\n"
        desc = f"motor {motor_name} line {j + 1}: {mlines[j][:60]}"
    data = ("\n".join(lines) + "\n").encode("utf-8")
    if kind == "bytes":
        at = draw(st.integers(0, len(data)))
        junk = draw(st.binary(min_size=1, max_size=8))
        data = data[:at] + junk + data[at:]
        desc = f"bytes: {junk!r} at {at}"
    elif kind == "utf16":
        data = data.decode("utf-8").encode(draw(st.sampled_from(("utf-16", "utf-32"))))
        desc = "utf16/32"
    elif kind == "truncate":
        at = draw(st.integers(0, len(data) - 1))
        data = data[:at]
        desc = f"truncate at {at}"
    return name, data, motor_name, motor_text, desc


def exercise(rocket) -> None:
    """What `analyze` and the start of `fly` compute: every figure must be finite."""
    result = analysis(rocket, 0.3, 0.0, 0.0, 0.0)
    json.dumps(result, allow_nan=False, default=float)  # strict JSON: no NaN anywhere
    for key in ("cd0", "cn_alpha", "x_cp_m", "static_margin_cal", "mass_kg"):
        assert math.isfinite(result[key]), (key, result[key])
    check = stability_check(rocket.airframe, MassModel(rocket.structure, rocket.motor))
    assert math.isfinite(check.margin_cal)
    sim = build_simulation(rocket, staged=True)  # a staged rocket as fly flies it
    for _ in range(25):
        sim.step(0.01)
    assert all(math.isfinite(x) for x in sim.s), sim.s


def outcome(workdir: Path, case) -> str:
    """'loaded' or 'refused: <problem class>'; anything else propagates (a failure)."""
    name, data, motor_name, motor_text, _desc = case
    for m, t in MOTORS.items():
        (workdir / "motors" / m).write_text(motor_text if m == motor_name else t)
    path = workdir / name
    path.write_bytes(data)
    old = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, ALARM_S)
    try:
        try:
            rocket = load_rocket(path)
        except UserError as exc:
            msg = str(exc)
            assert "\n" not in msg and str(path) in msg, msg
            problem = getattr(exc, "problem", msg)
            if getattr(exc, "key", "") == "motor.thrust_curve":
                problem = "motor file: " + problem.split(": ")[-1]
            problem = re.sub(r"/\S+|[\[(].*|\d+", "", problem).strip(" :")
            return f"refused: {problem[:48]}"
        exercise(rocket)
        return "loaded"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(configs_dir() / "motors", d / "motors")
    return d


def run_fuzz(workdir: Path, n: int, seed: int) -> collections.Counter:
    counts: collections.Counter = collections.Counter()

    @settings(
        max_examples=n,
        deadline=None,
        database=None,
        derandomize=seed == 0,
        suppress_health_check=list(HealthCheck),
    )
    @given(mutations())
    def one(case):
        try:
            counts[outcome(workdir, case)] += 1
        except BaseException as exc:
            raise AssertionError(f"{case[4]} in {case[0]}: {type(exc).__name__}: {exc}") from exc

    one()
    return counts


def test_mutated_rocket_files_load_or_are_refused(workdir):
    counts = run_fuzz(workdir, 120, seed=0)
    OUTCOMES.update(counts)
    assert sum(counts.values()) >= 100
    # both classes are exercised: the fuzz is not refusing (or accepting) everything
    assert counts["loaded"] > 0 and sum(counts.values()) > counts["loaded"]


@pytest.mark.soak
def test_mutated_rocket_files_soak(workdir):
    counts = run_fuzz(workdir, 3000, seed=1)
    total = sum(counts.values())
    print(f"\nrocket-file mutations: {total}")
    for k, v in counts.most_common():
        print(f"  {v:6d}  {k}")
    assert total >= 2500

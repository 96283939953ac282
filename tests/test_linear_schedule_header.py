"""The schedule's C header compiles and holds the numbers of the CSV and JSON tables."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from hil.cli import main
from hil.reports.linear_output import c_float_literal
from tests.linear_cases import CONFIGS

CANARD = str(CONFIGS / "canard-controlled.toml")


@pytest.mark.parametrize(
    "x,text",
    [
        (0.0, "0.0f"),
        (-0.0, "0.0f"),
        (5.0, "5.0f"),
        (-12.0, "-12.0f"),
        (0.25, "0.25f"),
        (1e20, "1.0e+20f"),
        (-61.35948372797196, "-61.359486f"),  # nearest float, not the 9-digit double
        (1e39, "INFINITY"),
        (-3.5e-7, "-3.5e-07f"),
        (math.nan, "NAN"),
        (math.inf, "NAN"),
    ],
)
def test_c_float_literal_always_has_a_point_or_an_exponent(x, text):
    assert c_float_literal(x) == text


def _compilers() -> list[tuple[str, str]]:
    found = []
    for lang, names in (("c", ("cc", "gcc", "clang")), ("c++", ("c++", "g++", "clang++"))):
        path = next((shutil.which(n) for n in names if shutil.which(n)), None)
        if path:
            found.append((lang, path))
    return found


@pytest.fixture(scope="module")
def schedule_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("sched")
    # every 2 s through free flight: the coast rows carry thrust 0 (the literal that broke)
    assert main(["schedule", CANARD, "--out", str(out), "--every", "2"]) == 0
    return out


@pytest.mark.parametrize("lang", ["c", "c++"])
def test_schedule_header_compiles_and_reads_back(schedule_dir, tmp_path, lang):
    compiler = dict(_compilers()).get(lang)
    if compiler is None:
        pytest.skip(f"no {lang} compiler on this machine (looked for cc, gcc, clang, c++, g++)")
    doc = json.loads((schedule_dir / "schedule.json").read_text())
    with (schedule_dir / "schedule.csv").open() as f:
        rows = list(csv.DictReader(f))
    columns = doc["columns"]
    header = (schedule_dir / "schedule.h").read_text()
    assert "thrust_n" in columns and any(float(r["thrust_n"]) == 0.0 for r in rows)
    assert not re.search(r"(?<![.\w])\d+f\b", header)  # no integer literal with a suffix

    # a program that prints every array, one value a line, column after column
    names = [
        "RH_SCHED_" + "".join(ch if ch.isalnum() else "_" for ch in c).upper() for c in columns
    ]
    body = "\n".join(
        f'  for (i = 0; i < RH_SCHED_N; ++i) printf("%.9g\\n", (double){n}[i]);' for n in names
    )
    src = tmp_path / ("read.c" if lang == "c" else "read.cpp")
    src.write_text(
        f'#include <stdio.h>\n#include "{schedule_dir / "schedule.h"}"\n'
        f"int main(void) {{\n  int i;\n{body}\n  return 0;\n}}\n"
    )
    exe = tmp_path / "read"
    build = subprocess.run(
        [compiler, "-Wall", "-Werror", "-o", str(exe), str(src), "-lm"],
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stderr
    printed = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert len(printed) == len(columns) * len(rows)
    got = iter(printed)
    for col in columns:
        for i, row in enumerate(rows):
            c_value = float(next(got))
            json_value = doc["points"][i]["row"][col]
            if json_value is None:  # undefined figures are NaN everywhere
                assert math.isnan(c_value) and math.isnan(float(row[col]))
                continue
            # the header holds each double rounded once to the nearest float (9 digits
            # printed round-trip a float, so the printed value reads back to that float)
            assert np.float32(c_value) == np.float32(json_value), (col, i)
            # the CSV's 9 digits of the double agree with it to within one float step
            csv_value = float(row[col])
            assert abs(c_value - csv_value) <= np.spacing(np.float32(abs(csv_value))), (col, i)

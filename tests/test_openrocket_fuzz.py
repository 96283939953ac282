"""Hostile .ork files through `rocket-hil import`: whatever the bytes, the command either
refuses with one line and writes nothing, or writes a rocket file whose numbers are finite
and physical, which exported and imported again comes back the same."""

from __future__ import annotations

import argparse
import math
import re
import shutil
import tomllib
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.cli import main
from hil.commands import import_ork
from hil.errors import UserError
from hil.openrocket.rocket_source import load_rocket
from tests.ork_writer import write
from tests.test_openrocket_import import CONFIGS, model_subsonic

BASE = model_subsonic()
TEXTS = [m.span(1) for m in re.finditer(rb">([^<>]+)<", BASE)]
NASTY = [b"", b"auto", b"nan", b"inf", b"-1e308", b"1e400", b"x", b"0", b"-0.5", b"filled"]
PREFIX = "rocket-hil import: error: "
# what export then import does not carry back as it was: the inertia (export writes the
# mass and CG as overrides; import estimates the inertia from the geometry again)
NOT_ROUND_TRIPPED = {("mass", "dry_inertia")}


def _case(tmp_path: Path) -> Path:
    d = tmp_path / "case"
    d.mkdir(exist_ok=True)
    shutil.copy(CONFIGS / "motors" / "rh-c6.eng", d / "rh-c6.eng")
    return d


def _numbers(x, where=""):
    """Every number in a parsed TOML document, with its key path."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _numbers(v, f"{where}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _numbers(v, f"{where}[{i}]")
    elif isinstance(x, int | float) and not isinstance(x, bool):
        yield where, float(x)


def import_cli(d: Path, ork: Path, capsys, *extra: str) -> tuple[int, Path]:
    """`rocket-hil import ork -o d/x.toml`: refused with exactly one line on stderr and
    nothing written, or written and loadable; (exit code, output path)."""
    out = d / "x.toml"
    out.unlink(missing_ok=True)
    capsys.readouterr()
    rc = main(["import", str(ork), "-o", str(out), *extra])
    cap = capsys.readouterr()
    assert not out.with_name(out.name + ".tmp").exists()  # never a half-written file
    if rc != 0:
        assert rc == 2
        lines = cap.err.splitlines()
        assert len(lines) == 1 and lines[0].startswith(PREFIX), cap.err
        assert len(lines[0]) > len(PREFIX) + 10  # it says what was wrong
        assert not out.exists() and cap.out == ""
        return rc, out
    assert out.is_file() and "Traceback" not in cap.err
    return rc, out


def import_command(d: Path, ork: Path) -> Path | None:
    """The import command's own ``run`` (what the CLI calls, without building its
    argument parser each time): the path written, or None when it refused with a
    UserError of one line (the CLI prints it after "error: " and exits 2)."""
    out = d / "x.toml"
    out.unlink(missing_ok=True)
    args = argparse.Namespace(design=str(ork), output=str(out), motor=None, simulation=1)
    args.compare = False
    try:
        assert import_ork.run(args) == 0
    except UserError as exc:
        text = str(exc)
        assert exc.exit_code == 2 and "\n" not in text and len(text) > 10, text
        assert not out.exists()
        return None
    finally:
        assert not out.with_name(out.name + ".tmp").exists()
    return out


def accepted_property(d: Path, out: Path, capsys) -> None:
    rocket = load_rocket(out)
    raw = rocket.raw
    # finite and physical: OpenRocket's nan, inf and 1e400 never reach a rocket file
    for where, x in _numbers(raw):
        assert math.isfinite(x), where
    for i, b in enumerate(raw["body"]):
        assert b["length"] > 0.0 and b["diameter"] > 0.0, (i, b)
    length = sum(b["length"] for b in raw["body"])
    m = raw["mass"]
    assert m["dry_mass"] > 0.0 and all(i > 0.0 for i in m["dry_inertia"])
    assert 0.0 < m["dry_cg"] < length  # a CG of positive masses inside the airframe
    for f in raw.get("fins", []):
        assert f["count"] >= 1 and f["root_chord"] > 0.0 and f["span"] > 0.0
    # and it round-trips: exported, then imported again, it is the same rocket
    ork2 = d / "again.ork"
    capsys.readouterr()
    assert main(["export", str(out), "-o", str(ork2)]) == 0
    again = d / "again.toml"
    assert main(["import", str(ork2), "-o", str(again), "--motor", str(d / "rh-c6.eng")]) == 0
    capsys.readouterr()
    back = load_rocket(again).raw
    assert set(back) == set(raw)
    for table, value in raw.items():
        if isinstance(value, dict):
            skip = {k for t, k in NOT_ROUND_TRIPPED if t == table}
            got = {k: v for k, v in back[table].items() if k not in skip}
            assert got == {k: v for k, v in value.items() if k not in skip}, table
        else:
            assert back[table] == value, table


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(st.tuples(st.sampled_from(TEXTS), st.sampled_from(NASTY)), max_size=4),
    st.integers(0, len(BASE)),
    st.booleans(),
)
def test_mutated_designs_are_refused_in_one_line_or_round_trip(
    tmp_path, capsys, edits, cut, truncate
):
    xml = bytearray(BASE)
    for (a, b), new in sorted(edits, reverse=True):
        xml[a:b] = new
    if truncate:
        xml = xml[:cut]
    d = _case(tmp_path)
    rc, out = import_cli(d, write(d / "x.ork", bytes(xml), "xml"), capsys)
    if rc == 0:
        accepted_property(d, out, capsys)


def test_every_single_value_replaced_by_every_nasty_one(tmp_path, capsys):
    # exhaustive over one edit: each text value of the design replaced by each nasty value
    # (a -1e308 length once overflowed the mass sums; Hypothesis found it)
    d = _case(tmp_path)
    for a, b in TEXTS:
        for new in NASTY:
            out = import_command(d, write(d / "x.ork", BASE[:a] + new + BASE[b:], "xml"))
            if out is not None:  # written only once loaded back as a rocket file
                for where, x in _numbers(tomllib.loads(out.read_text())):
                    assert math.isfinite(x), (where, BASE[a:b], new)
    # the design itself is taken, and round-trips
    rc, out = import_cli(d, write(d / "x.ork", BASE, "xml"), capsys)
    assert rc == 0
    accepted_property(d, out, capsys)

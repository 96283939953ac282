"""Hostile .ork files: whatever the bytes, import gives a rocket or a UserError, never a crash."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.errors import UserError
from hil.openrocket.design import import_design
from tests.ork_writer import write
from tests.test_openrocket_import import CONFIGS, model_subsonic

BASE = model_subsonic()
TEXTS = [m.span(1) for m in re.finditer(rb">([^<>]+)<", BASE)]
NASTY = [b"", b"auto", b"nan", b"inf", b"-1e308", b"1e400", b"x", b"0", b"-0.5", b"filled"]


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(st.tuples(st.sampled_from(TEXTS), st.sampled_from(NASTY)), max_size=4),
    st.integers(0, len(BASE)),
    st.booleans(),
)
def test_mutated_designs_never_crash(tmp_path, edits, cut, truncate):
    xml = bytearray(BASE)
    for (a, b), new in sorted(edits, reverse=True):
        xml[a:b] = new
    if truncate:
        xml = xml[:cut]
    d = tmp_path / "case"
    d.mkdir(exist_ok=True)
    shutil.copy(CONFIGS / "motors" / "rh-c6.eng", d / "rh-c6.eng")
    ork = write(d / "x.ork", bytes(xml), "xml")
    try:
        import_design(ork, Path(d / "x.toml"))
    except UserError as exc:
        assert "\n" not in str(exc)


def test_every_single_value_replaced_by_every_nasty_one(tmp_path):
    # exhaustive over one edit: each text value of the design replaced by each nasty value
    # (a -1e308 length once overflowed the mass sums; Hypothesis found it)
    d = tmp_path / "case"
    d.mkdir()
    shutil.copy(CONFIGS / "motors" / "rh-c6.eng", d / "rh-c6.eng")
    for a, b in TEXTS:
        for new in NASTY:
            xml = BASE[:a] + new + BASE[b:]
            ork = write(d / "x.ork", xml, "xml")
            try:
                import_design(ork, Path(d / "x.toml"))
            except UserError as exc:
                assert "\n" not in str(exc)

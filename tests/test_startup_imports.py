"""Start-up: each command imports what it needs and no more (the CAN stack only for CAN,
plotting only for plots, scipy.integrate only where a quadrature is done)."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from hil.cli import COMMANDS

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("dronecan", "can", "matplotlib", "scipy.integrate", "pymavlink")

# runs the CLI in a fresh interpreter and reports which top-level packages it loaded
_PROBE = """
import contextlib, io, json, sys
from hil.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        rc = main(sys.argv[1:])
    except SystemExit as exc:
        rc = exc.code
print(json.dumps({"rc": rc, "modules": sorted(sys.modules), "out": out.getvalue()}))
"""


def _probe(*argv: str) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE, *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return json.loads(proc.stdout.splitlines()[-1])


def test_analyze_loads_no_can_stack_plotting_mavlink_or_quadrature():
    res = _probe("analyze", "configs/highpower-transonic.toml", "--json")
    assert res["rc"] == 0
    assert json.loads(res["out"])["static_margin_cal"] > 0  # it did the whole analysis
    loaded = [m for m in HEAVY if m in res["modules"]]
    assert loaded == []


def test_help_imports_no_command():
    res = _probe("--help")
    assert res["rc"] == 0 and "analyze" in res["out"] and "bench" in res["out"]
    commands = [m for m in res["modules"] if m.startswith("hil.commands.")]
    assert commands == []
    assert "numpy" not in res["modules"] and "dynamics" not in res["modules"]


def test_fly_loads_no_can_stack_or_plotting():
    res = _probe("fly", "configs/highpower-transonic.toml", "--until", "apogee", "--json")
    assert res["rc"] == 0 and json.loads(res["out"])["apogee_m"] > 1000
    loaded = [m for m in ("dronecan", "can", "matplotlib", "pymavlink") if m in res["modules"]]
    assert loaded == []


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_command_help_is_its_module_docstring(name):
    # `--help` lists the commands without importing them: the one-line help is kept in
    # hil.cli, and must stay the first paragraph of the command module's docstring
    modname, text = COMMANDS[name]
    doc = importlib.import_module(modname).__doc__.strip().split("\n\n")[0]
    assert " ".join(doc.split()) == text

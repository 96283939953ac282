"""Suite-wide settings: the suite spreads over the cores with pytest-xdist (``-n auto`` in
pyproject: one worker per core, at most two); the tests that share an
expensive module-scoped fixture stay on one worker, so the fixture runs once. The fuzz
tests draw the same examples on every run of the default suite (CI stays reproducible);
``-m soak`` draws new ones each time and keeps Hypothesis's example database."""

from __future__ import annotations

import os
import signal

import pytest
from hypothesis import settings

settings.register_profile("suite", derandomize=True, database=None)
settings.register_profile("soak", derandomize=False)
settings.load_profile("suite")

# The suite sends real SIGINTs to the commands it starts. A shell that ran it as a
# background job left SIGINT ignored, and an ignored signal is inherited across exec: the
# commands would never see Ctrl-C. Give this process (each xdist worker loads this file)
# Python's own handler back, so what it starts gets the default disposition.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

MAX_WORKERS = 2  # CI has two cores; real-time sessions in the suite want one each


def pytest_configure(config: pytest.Config) -> None:
    if (config.option.markexpr or "").strip() == "soak":
        settings.load_profile("soak")


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    return max(1, min(MAX_WORKERS, os.cpu_count() or 1))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        for defs in info.name2fixturedefs.values():
            if defs and defs[-1].scope in ("module", "package", "session"):
                item.add_marker(pytest.mark.xdist_group(item.module.__name__))
                break

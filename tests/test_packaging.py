"""A plain (non-editable) install carries every package of the tree.

The suite imports the source tree itself, so a package missing from pyproject's list
would pass every other test and fail only for a user who ran ``pip install .``
(``rocket-hil campaign``: "No module named 'hil.campaign'").
"""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_in_the_distribution():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])  # fmt: skip
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for top in ("hil", "dynamics", "links")
        for p in (ROOT / top).rglob("__init__.py")
    }
    assert found - listed == set(), "packages missing from pyproject's [tool.setuptools]"
    assert listed - found == {"hil.configs"}  # configs/, shipped as hil.configs

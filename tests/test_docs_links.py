"""Every relative link of the README and the docs pages resolves: the file exists, and a
``#anchor`` names a heading of that file (GitHub's rule: lower case, punctuation dropped,
spaces to hyphens)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _anchors(page: Path) -> set[str]:
    out, fenced = set(), False
    for line in page.read_text().splitlines():
        if line.startswith("```"):
            fenced = not fenced
        m = None if fenced else re.match(r"^#{1,6} (.*)", line)
        if m:
            slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
            out.add(slug)
    return out


def _links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)  # code is not a link
    return [t for t in LINK.findall(text) if not re.match(r"^[a-z]+:", t)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    bad = []
    for target in _links(page):
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            bad.append(target)
        elif anchor and dest.is_file() and dest.suffix == ".md" and anchor not in _anchors(dest):
            bad.append(target)
    assert bad == [], f"{page.relative_to(ROOT)}: {bad}"


def test_the_readme_is_a_front_page():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 260
    first_screen = "\n".join(lines[:60])
    assert "quickstart" in first_screen.lower()  # the bench quickstart is linked up front


def test_every_command_help_names_its_page_and_the_page_exists(capsys):
    from hil.cli import COMMANDS, main

    for name in COMMANDS:
        with pytest.raises(SystemExit):
            main([name, "--help"])
        out = capsys.readouterr().out
        m = re.search(r"Reference: (docs/\S+\.md)", out)
        assert m, name
        assert (ROOT / m.group(1)).is_file(), (name, m.group(1))
        assert f"`rocket-hil {name}" in (ROOT / "README.md").read_text(), name  # the table

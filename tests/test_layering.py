"""The dependency direction of the house: hil -> links -> dynamics, and dynamics pure."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _imports(package: str) -> list[tuple[str, str]]:
    out = []
    for path in sorted((ROOT / package).rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                out += [(str(path.relative_to(ROOT)), a.name) for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.append((str(path.relative_to(ROOT)), node.module))
    return out


def test_dynamics_imports_only_numpy_scipy_and_the_standard_library():
    allowed = {"numpy", "scipy", "dynamics"} | set(sys.stdlib_module_names)
    bad = [(f, m) for f, m in _imports("dynamics") if m.split(".")[0] not in allowed]
    assert bad == []


@pytest.mark.parametrize("package", ["dynamics", "links"])
def test_nothing_below_hil_imports_hil(package):
    bad = [(f, m) for f, m in _imports(package) if m.split(".")[0] == "hil"]
    assert bad == []


def test_links_take_value_types_from_dynamics_and_mocks_its_servo_model():
    # the wire code sees only the sample types; a loopback servo node moves with the
    # same servo model as the simulated servos, so the two bench modes agree
    allowed = {"links": {"dynamics.samples"}, "links/mocks": {"dynamics.actuators"}}
    bad = []
    for f, m in _imports("links"):
        if m.split(".")[0] != "dynamics":
            continue
        ok = allowed["links"] | (allowed["links/mocks"] if f.startswith("links/mocks/") else set())
        if m not in ok:
            bad.append((f, m))
    assert bad == []


def _link_uses(path: Path) -> set[str]:
    """Attributes read off the flight-computer link (``fc``) in a module."""
    tree = ast.parse(path.read_text(), str(path))
    used = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            v = node.value
            is_fc = (isinstance(v, ast.Name) and v.id == "fc") or (
                isinstance(v, ast.Attribute) and v.attr == "fc"
            )
            if is_fc:
                used.add(node.attr)
    return used


def test_the_session_uses_only_the_links_declared_interface():
    # the session (and its tick's stages) talks to any FlightControllerLink: what it
    # touches must be declared on the abstract class, and nothing is probed with getattr
    from links.mavlink.link import FlightControllerLink

    declared = {n for n in dir(FlightControllerLink) if not n.startswith("_")}
    for name in ("hil/session/session.py", "hil/session/tick.py"):
        path = ROOT / name
        assert _link_uses(path) - declared == set(), name
        calls = [
            n
            for n in ast.walk(ast.parse(path.read_text()))
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "getattr"
        ]
        assert not any("fc" in ast.unparse(c.args[0]) for c in calls), name


def test_the_tick_is_its_list_of_stages_declared_in_one_place():
    from hil.session.tick import session_stages

    # the order a reader sees in hil/session/tick.py is the order that runs
    src = (ROOT / "hil/session/tick.py").read_text()
    tree = ast.parse(src)
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "session_stages")
    listed = [
        c.func.id for c in ast.walk(fn) if isinstance(c, ast.Call) and c.func.id != "StageList"
    ]
    assert listed == [
        "FlightComputerIn",
        "ActuatorMap",
        "LaunchTrigger",
        "Servos",
        "Physics",
        "SensorsOut",
        "Log",
        "Chores",
    ]
    assert [type(s).__name__ for s in session_stages(object())] == listed
    # Session.tick only runs the stages; nothing in hil overrides the tick
    session = ast.parse((ROOT / "hil/session/session.py").read_text())
    cls = next(n for n in session.body if isinstance(n, ast.ClassDef) and n.name == "Session")
    tick = next(n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == "tick")
    assert any(
        isinstance(n, ast.For) and ast.unparse(n.iter) == "self.stages" for n in ast.walk(tick)
    )
    for path in sorted((ROOT / "hil").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and any(
                ast.unparse(b).endswith("Session") for b in node.bases
            ):
                methods = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
                assert not methods & {"tick", "_tick", "take_answers", "_take"}, path


# The rooms of hil/ (shared/design.md) and the rooms each may import. Each room's
# package docstring says the same; the graph is acyclic (no two rooms import each other).
ROOMS_MAY_IMPORT = {
    "process": set(),
    "config": set(),
    "openrocket": {"config"},
    "runs": {"config"},
    "session": {"config", "runs", "process"},
    "replays": {"config", "runs", "session"},
    "reports": {"config", "runs", "replays"},
    "scorecard": {"runs", "reports"},
    "missions": {"config", "openrocket", "process", "runs", "session", "scorecard"},
    "campaign": {"config", "openrocket", "process", "missions", "reports"},
    "commands": {
        "campaign", "config", "missions", "openrocket", "process", "replays", "reports",
        "runs", "scorecard", "session",
    },
}  # fmt: skip
SHARED = {"errors", "__version__"}  # hil/errors.py and the version: every room may use them
TOP_LEVEL_MODULES = {"__init__.py", "__main__.py", "cli.py", "errors.py"}


def _room_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "hil" else None


def test_hil_is_rooms_and_four_modules():
    top = {p.name for p in (ROOT / "hil").glob("*.py")}
    assert top == TOP_LEVEL_MODULES
    rooms = {p.name for p in (ROOT / "hil").iterdir() if (p / "__init__.py").is_file()}
    assert rooms - {"configs"} <= set(ROOMS_MAY_IMPORT) | {"configs"}
    assert set(ROOMS_MAY_IMPORT) <= rooms
    for room in ROOMS_MAY_IMPORT:  # each room opens with a docstring saying what it holds
        init = ast.parse((ROOT / "hil" / room / "__init__.py").read_text())
        assert ast.get_docstring(init), room


def test_each_room_imports_only_the_rooms_below_it():
    bad = []
    for f, m in _imports("hil"):
        here, there = _room_of(f.replace("/", ".").removesuffix(".py")), _room_of(m)
        if there is None or there in SHARED or here in (None, "cli", "__main__", there):
            continue
        if there not in ROOMS_MAY_IMPORT.get(here, set()):
            bad.append((f, m))
    assert bad == []


def test_the_rooms_form_no_circle():
    # depth-first over the declared graph: a room reachable from itself is a circle
    def reach(room, seen):
        for r in ROOMS_MAY_IMPORT[room]:
            assert r not in seen, (room, r)
            reach(r, seen | {r})

    for room in ROOMS_MAY_IMPORT:
        reach(room, {room})


def test_no_module_of_hil_imports_another_that_imports_it_back():
    # modules, not only rooms: the session and its tick once imported each other
    graph: dict[str, set[str]] = {}
    for f, m in _imports("hil"):
        mod = f.replace("/", ".").removesuffix(".py").removesuffix(".__init__")
        graph.setdefault(mod, set()).add(m)
    circles = [
        (a, b)
        for a, deps in graph.items()
        for b in deps
        if a in graph.get(b, ()) and not (a.startswith(b + ".") or b.startswith(a + "."))
    ]  # a package and its own modules are one room's business
    assert circles == []

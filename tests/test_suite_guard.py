"""A guard on the suite itself: no test skips quietly, and none asserts on the wall clock.

Every ``tests/test_*.py`` is parsed with ``ast`` and these are refused, except where ALLOW
names the site ("file::function") and says why:

(a) a skip: ``pytest.skip`` / ``pytest.importorskip`` / ``pytest.xfail`` called, or a
    ``pytest.mark.skip`` / ``skipif`` / ``xfail`` mark. A test that cannot reach its
    condition makes it reachable (a barrier, an event, a stepped clock); only what the
    machine lacks (a compiler, network namespaces, an optional extra, a platform
    feature) is a reason to skip, and each such site is listed below;
(b) after a ``time.sleep(...)`` in the same function, an ``assert`` that orders a count or
    a rate (``> 20 answers`` after sleeping): what a sleep lets happen is the machine's;
(c) the other wall-clock assertions: an ordering on a difference of clock readings
    (``time.monotonic() - t0 < 1.2``, or a name assigned from one); an assert on what a
    loop bounded only by the wall clock gathered (``while time.monotonic() < deadline:``
    with no other way out, then ``len(got) > 20``); an ordering between a figure that is
    the machine's speed (``real_time_factor``, ``median_arrival_lag_s``, round trips,
    lateness) and a non-zero bound.

(d) a bare ``time.sleep(...)``, one that is not a poll's interval inside a loop, in a test
    or in a thread it starts: it stands in for an event (``sleep(0.5)  # the peer is quiet
    now``), and what happens meanwhile is the machine's. Wait for the condition instead
    (a poll with a deadline as a timeout only, an event the code under test logs).

A loop that waits for a condition with a deadline as a timeout only (``while not done and
time.monotonic() < deadline``, or one that breaks or returns) is not a wall-clock
assertion: its outcome does not depend on the machine's speed.

A test the default run leaves out (marked ``soak`` or ``wallclock``, pyproject's addopts)
is checked for skips only: ``wallclock`` is where what the machine's clock allows is
asserted.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

TESTS = Path(__file__).resolve().parent

ALLOW = {
    # the machine lacks something (or has it, where the test is of its absence): these stay
    "test_campaign_cluster.py::<module>": "the optional 'cluster' extra (distributed) missing",
    "test_plots.py::<module>": "the optional 'plot' extra (matplotlib) missing",
    "test_can_bus.py::test_socketcan_unavailable_is_a_user_error_naming_interface_channel_and_virtual": (  # noqa: E501
        "the error for a machine without SocketCAN vcan0: skipped where it has one"
    ),
    "test_can_bus.py::test_socketcan_unavailable_exits_2_without_traceback": (
        "the error for a machine without SocketCAN vcan0: skipped where it has one"
    ),
    "test_can_netns.py::netns": "no network namespace here (unshare refused)",
    "test_mounted_disk_faults.py::_mount": (
        "no tmpfs can be mounted here (not root, no CAP_SYS_ADMIN, or no mount command)"
    ),
    "test_linear_schedule_header.py::test_schedule_header_compiles_and_reads_back": (
        "no C or C++ compiler on the machine"
    ),
    "test_linear_export.py::test_python_control_loads_the_same_poles": (
        "python-control (a check of the documented loader, not a dependency) missing"
    ),
    "test_pacing.py::test_timer_slack_round_trip": "no prctl timer slack on this platform",
    "test_px4_lockstep.py::<module>": "PX4 SITL not built on the machine (ROCKET_HIL_PX4_BUILD)",
    "test_campaign_px4.py::<module>": "PX4 SITL not built on the machine (ROCKET_HIL_PX4)",
    "test_can_udp_bus.py::peer": "no network namespace here (ip netns refused)",
    "test_openrocket_staged.py::_example": (
        "no clone of OpenRocket's repository (OPENROCKET_GIT): its example designs and "
        "motor curves are read from it, not shipped"
    ),
    "test_run_lifecycle.py::test_a_refusal_after_the_folder_is_made_says_so_in_its_summary": (
        "the refusal for a machine without a socketcan can0: skipped where it has one"
    ),
    # not the machine's speed: the pacer on the test's FakeClock, whose lateness is simulated
    "test_pacing.py::test_a_3_5_ms_stall_is_two_overruns_in_one_stall_then_caught_up": (
        "lateness on a stepped FakeClock, not the machine's"
    ),
    "test_pacing.py::test_overruns_alone_do_not_hold_real_time": (
        "lateness on a stepped FakeClock, not the machine's"
    ),
}

CLOCKS = {"monotonic", "perf_counter", "time", "monotonic_ns", "perf_counter_ns"}
# identifier words that make an operand a count or a rate
COUNT_WORDS = {
    "n", "count", "counts", "len", "frames", "answers", "received", "sent", "ticks", "rows",
    "messages", "rate", "hz", "per", "total", "dropped", "taken", "recorded", "samples",
    "calls", "events", "polls", "bytes", "heartbeats", "sensors", "outputs", "readings",
}  # fmt: skip
# summary figures that are the machine's speed, not the run's
WALL_KEYS = {
    "real_time_factor", "median_arrival_lag_s", "round_trip_ms", "lateness_us",
    "steps_per_s", "wall_s", "wall_time_s", "elapsed_s", "rtt_ms",
}  # fmt: skip
ORDER = (ast.Lt, ast.LtE, ast.Gt, ast.GtE)
OUTSIDE_MARKS = {"soak", "wallclock"}  # marks the default run leaves out (-m in addopts)
SKIP_CALLS = {"skip", "importorskip", "xfail"}
SKIP_MARKS = {"skip", "skipif", "xfail"}


@dataclass(frozen=True)
class Finding:
    """One refused pattern: where, which rule, the source line."""

    file: str
    function: str
    line: int
    rule: str
    text: str

    @property
    def key(self) -> str:
        """The ALLOW key: ``file::function``."""
        return f"{self.file}::{self.function}"

    def __str__(self) -> str:
        return f"{self.file}:{self.line} in {self.function}: {self.rule}: {self.text}"


def _dotted(node: ast.AST) -> str:
    """``a.b.c`` for an attribute chain or name, else ''."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return ""


def _is_clock_call(node: ast.AST) -> bool:
    if not isinstance(node, ast.Call):
        return False
    name = _dotted(node.func)
    return name in {f"time.{c}" for c in CLOCKS} or name in {"monotonic", "perf_counter"}


def _is_sleep(node: ast.AST) -> bool:
    return isinstance(node, ast.Call) and _dotted(node.func) in ("time.sleep", "sleep")


NESTED = ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef | ast.Lambda


def _own_nodes(scope: ast.AST, looped: set[int] | None = None):
    """The nodes of ``scope``'s own body (nested functions and classes are their own);
    ``looped`` collects the ids of those inside a loop."""
    stack = [(n, False) for n in ast.iter_child_nodes(scope)]
    while stack:
        node, in_loop = stack.pop()
        if isinstance(node, NESTED):
            continue
        if in_loop and looped is not None:
            looped.add(id(node))
        yield node
        inner = in_loop or isinstance(node, ast.While | ast.For)
        stack.extend((c, inner) for c in ast.iter_child_nodes(node))


def _words(node: ast.AST) -> set[str]:
    """The identifier words an expression mentions (names, attributes, string keys)."""
    out: set[str] = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Name):
            out.update(n.id.lower().split("_"))
        elif isinstance(n, ast.Attribute):
            out.update(n.attr.lower().split("_"))
        elif isinstance(n, ast.Subscript) and isinstance(n.slice, ast.Constant):
            if isinstance(n.slice.value, str):
                out.update(re.split(r"[_\W]+", n.slice.value.lower()))
        elif isinstance(n, ast.Call) and _dotted(n.func) == "len":
            out.add("len")
    return out


def _keys(node: ast.AST) -> set[str]:
    return {
        n.slice.value
        for n in ast.walk(node)
        if isinstance(n, ast.Subscript)
        and isinstance(n.slice, ast.Constant)
        and isinstance(n.slice.value, str)
    }


def _orderings(test: ast.AST):
    """Each ordering comparison in an assert's test: (left operand, right operand)."""
    for n in ast.walk(test):
        if isinstance(n, ast.Compare):
            operands = [n.left, *n.comparators]
            for op, a, b in zip(n.ops, operands[:-1], operands[1:], strict=True):
                if isinstance(op, ORDER):
                    yield a, b


def _names(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def _targets(node: ast.AST) -> set[str]:
    if isinstance(node, ast.Assign):
        return set().union(*(_names(t) for t in node.targets))
    if isinstance(node, ast.AugAssign | ast.AnnAssign | ast.For):
        return _names(node.target)
    return set()


def _is_nonzero_number(node: ast.AST) -> bool:
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        node = node.operand
    v = getattr(node, "value", None) if isinstance(node, ast.Constant) else None
    return isinstance(v, int | float) and not isinstance(v, bool) and v != 0


def _wall_window(loop: ast.While, clock_names: set[str]) -> bool:
    """A loop bounded only by the wall clock, with no other way out."""
    test = loop.test
    if not isinstance(test, ast.Compare):
        return False
    if not any(_is_clock_call(n) for n in ast.walk(test)) and not (_names(test) & clock_names):
        return False
    return not any(isinstance(n, ast.Break | ast.Return) for n in _own_nodes(loop))


def _marks(nodes: list[ast.AST]) -> set[str]:
    """The ``pytest.mark.X`` names in decorators or a ``pytestmark`` value."""
    out: set[str] = set()
    for d in nodes:
        for n in ast.walk(d):
            head, _, last = _dotted(n).rpartition(".")
            if isinstance(n, ast.Attribute) and head == "pytest.mark":
                out.add(last)
    return out


def _module_marks(tree: ast.Module) -> set[str]:
    values = [
        n.value
        for n in tree.body
        if isinstance(n, ast.Assign) and any(_names(t) == {"pytestmark"} for t in n.targets)
    ]
    return _marks(values)


def _scope_findings(scope: ast.AST, file: str, name: str, timing: bool = True) -> list[Finding]:
    """The refused patterns of one scope; ``timing`` False: its skips only (a test the
    default run leaves out)."""
    polled: set[int] = set()  # inside a loop: a sleep there is a poll's interval
    nodes = sorted(_own_nodes(scope, polled), key=lambda n: (getattr(n, "lineno", 0), id(n)))
    found: list[Finding] = []

    def add(node: ast.AST, rule: str) -> None:
        text = ast.get_source_segment(SOURCE[file], node) or ""
        found.append(Finding(file, name, node.lineno, rule, text.splitlines()[0][:90]))

    # (a) skips called or marked in this scope (a decorator is its function's)
    funcs = {id(n.func) for n in nodes if isinstance(n, ast.Call)}
    for n in nodes:
        if isinstance(n, ast.Call | ast.Attribute) and id(n) not in funcs:
            head, _, last = _dotted(n.func if isinstance(n, ast.Call) else n).rpartition(".")
            if head == "pytest" and last in SKIP_CALLS and isinstance(n, ast.Call):
                add(n, f"pytest.{last}")
            elif head == "pytest.mark" and last in SKIP_MARKS:
                add(n, f"pytest.mark.{last}")
    # names holding a clock reading, a difference of readings, or what a wall-clock
    # window gathered (and what is computed from that, in source order)
    clock_names: set[str] = set()
    elapsed: set[str] = set()
    gathered: set[str] = set()
    window_end = None
    sleep_line = None

    def is_difference(expr: ast.AST) -> bool:
        for n in ast.walk(expr):
            if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Sub):
                for side in (n.left, n.right):
                    if _is_clock_call(side) or (_names(side) & clock_names):
                        return True
        return bool(_names(expr) & elapsed)

    # else (b), (c1-2) moot
    timed = timing and any(_is_clock_call(n) or _is_sleep(n) for n in nodes)
    for n in nodes:
        line = getattr(n, "lineno", 0)
        if not timed and not isinstance(n, ast.Assert):
            continue
        if isinstance(n, ast.Assign | ast.AugAssign | ast.AnnAssign) and n.value is not None:
            if any(_is_clock_call(c) for c in ast.walk(n.value)):
                clock_names |= _targets(n)
            if is_difference(n.value):
                elapsed |= _targets(n)
        if isinstance(n, ast.Assign | ast.AugAssign | ast.AnnAssign | ast.For):
            value = n.iter if isinstance(n, ast.For) else n.value
            if value is not None and window_end is not None and _names(value) & gathered:
                gathered |= _targets(n)
        if isinstance(n, ast.While) and _wall_window(n, clock_names):
            for inner in _own_nodes(n):
                gathered |= _targets(inner)
            window_end = max(window_end or 0, n.end_lineno or line)
        if _is_sleep(n) and id(n) not in polled and timing:
            add(n, "a bare time.sleep (wait for the condition instead)")
            if sleep_line is None:
                sleep_line = line  # a sleep to let things happen, not a poll's interval
        if not isinstance(n, ast.Assert):
            continue
        orders = list(_orderings(n.test))
        if timed:
            counted = any(COUNT_WORDS & (_words(a) | _words(b)) for a, b in orders)
            if sleep_line is not None and line > sleep_line and counted:
                add(n, "a count or rate asserted after time.sleep")
            if any(is_difference(a) or is_difference(b) for a, b in orders):
                add(n, "a wall-clock difference asserted")
            if window_end is not None and line > window_end and _names(n.test) & gathered:
                add(n, "what a wall-clock-bounded loop gathered asserted")
        for a, b in orders if timing else ():
            if (_keys(a) & WALL_KEYS and _is_nonzero_number(b)) or (
                _keys(b) & WALL_KEYS and _is_nonzero_number(a)
            ):
                add(n, "a figure of the machine's speed bounded")
                break
    return found


SOURCE: dict[str, str] = {}


def findings(source: str, file: str) -> list[Finding]:
    """Every refused pattern in one test module's source."""
    SOURCE[file] = source
    tree = ast.parse(source)
    timing = not _module_marks(tree) & OUTSIDE_MARKS
    out = _scope_findings(tree, file, "<module>", timing)
    funcs = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
    outside: set[int] = set()  # a marked test, and the functions nested in it
    for f in funcs:
        if _marks(f.decorator_list) & OUTSIDE_MARKS:
            outside |= {id(n) for n in ast.walk(f)}
    for f in funcs:
        out += _scope_findings(f, file, f.name, timing and id(f) not in outside)
    return out


def test_the_suite_has_no_quiet_skip_and_no_wall_clock_assertion():
    found = []
    for path in sorted(TESTS.glob("test_*.py")):
        found += findings(path.read_text(encoding="utf-8"), path.name)
    unexplained = [str(f) for f in found if f.key not in ALLOW]
    assert not unexplained, "refused (fix it, or add it to ALLOW with why):\n" + "\n".join(
        unexplained
    )
    # every allowance names a site that still exists, and says why
    stale = sorted(set(ALLOW) - {f.key for f in found})
    assert not stale, f"ALLOW names sites that no longer skip or wait: {stale}"
    assert all(len(why) > 15 for why in ALLOW.values())


# ---- the detectors, on planted examples ------------------------------------------------


def _rules(src: str) -> list[tuple[str, str]]:
    return [(f.function, f.rule) for f in findings(src, "planted.py")]


def test_skips_are_found_called_or_marked():
    src = """
import pytest
pytestmark = pytest.mark.skipif(True, reason="x")

@pytest.mark.skipif(not ok(), reason="x")
def test_a():
    if flaky():
        pytest.skip("the race was lost")

@pytest.mark.xfail
def test_b():
    np = pytest.importorskip("numpy")
"""
    assert sorted(_rules(src)) == [
        ("<module>", "pytest.mark.skipif"),
        ("test_a", "pytest.mark.skipif"),
        ("test_a", "pytest.skip"),
        ("test_b", "pytest.importorskip"),
        ("test_b", "pytest.mark.xfail"),
    ]


def test_a_count_asserted_after_a_sleep_is_found_an_equality_or_state_is_not():
    src = """
import time
def test_bucket():
    send()
    time.sleep(0.2)
    got = tap.take()
    assert 0 < len(got) <= 50
    assert st["frames_recorded"] >= 3
    assert link.conn.udp_peer == b.getsockname()
def test_before():
    assert len(x) > 2
    time.sleep(0.1)
"""
    assert _rules(src) == [
        ("test_bucket", BARE),
        ("test_bucket", "a count or rate asserted after time.sleep"),
        ("test_bucket", "a count or rate asserted after time.sleep"),
        ("test_before", BARE),
    ]


BARE = "a bare time.sleep (wait for the condition instead)"


def test_a_bare_sleep_is_found_in_a_test_or_its_thread_a_polls_interval_is_not():
    src = """
import time
def test_takeover():
    a.sendto(hb, addr)
    time.sleep(0.5)  # the FC is quiet now
    assert link.conn.udp_peer == b
def test_restart():
    def chaos():
        while session.ticks < 1200:
            time.sleep(0.005)
        peers[0].close()
        time.sleep(0.4)
        peers.append(Peer(url))
    run(chaos)
def test_wait():
    deadline = time.monotonic() + 5.0
    while not done() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert done()
"""
    assert _rules(src) == [("test_takeover", BARE), ("chaos", BARE)]


def test_a_test_the_default_run_leaves_out_is_checked_for_skips_only():
    src = """
import time
import pytest
@pytest.mark.wallclock
def test_latency():
    t0 = time.monotonic()
    def helper():
        time.sleep(0.1)
    time.sleep(0.2)
    assert time.monotonic() - t0 < 1.0
    assert s["round_trip_ms"] < 5.0
    pytest.skip("no loopback")
@pytest.mark.parametrize("k", [1, 2])
def test_default(k):
    time.sleep(0.2)
"""
    assert _rules(src) == [("test_latency", "pytest.skip"), ("test_default", BARE)]
    marked = "import time\nimport pytest\npytestmark = [pytest.mark.soak]\n" + (
        "def test_x():\n    time.sleep(1)\n    assert n > 3\n"
    )
    assert _rules(marked) == []


def test_wall_clock_differences_are_found_directly_or_through_a_name():
    src = """
import time
def test_settles():
    t0 = time.monotonic()
    work()
    assert time.monotonic() - t0 < 1.2
    elapsed = time.perf_counter() - t0
    assert elapsed <= 0.5
    now_us = time.monotonic() * 1e6
    assert base <= now_us + 1e6
"""
    assert _rules(src) == [
        ("test_settles", "a wall-clock difference asserted"),
        ("test_settles", "a wall-clock difference asserted"),
    ]


def test_what_a_wall_clock_window_gathered_is_found_a_wait_for_a_condition_is_not():
    src = """
import time
def test_window():
    got = []
    deadline = time.monotonic() + 0.5
    while time.monotonic() < deadline:
        got += link.poll(0.05)
    assert len(got) > 20
def test_servo():
    t0 = time.monotonic()
    while time.monotonic() - t0 < 1.2:
        readings = link.poll(0.0)
    for r in readings:
        assert r.deflection == approx(g)
def test_wait():
    got = []
    deadline = time.monotonic() + 5.0
    while len(got) < 256 and time.monotonic() < deadline:
        got += link.poll(0.05)
    assert len(got) == 256
def test_wait_break():
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        rows = count()
        if rows > 10:
            break
    assert rows > 10
"""
    assert _rules(src) == [
        ("test_window", "what a wall-clock-bounded loop gathered asserted"),
        ("test_servo", "what a wall-clock-bounded loop gathered asserted"),
    ]


def test_a_figure_of_the_machines_speed_bounded_is_found_zero_or_a_relation_is_not():
    src = """
def test_rt(s, a):
    assert 0.5 < s["real_time_factor"] < 1.1
    assert s["round_trip_ms"]["n"] > 100
    assert 0.0 <= a["median_arrival_lag_s"] < 0.1
    assert a["median_arrival_lag_s"] >= 0.0
    assert lat["p50"] <= lat["p99"]
"""
    assert _rules(src) == [
        ("test_rt", "a figure of the machine's speed bounded"),
        ("test_rt", "a figure of the machine's speed bounded"),
        ("test_rt", "a figure of the machine's speed bounded"),
    ]

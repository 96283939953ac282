"""Shared pieces of the HIL end-to-end tests: rocket-file copies, a mock FC thread, runs."""

from __future__ import annotations

import io
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from hil.config import load_rocket
from hil.runs import read_state
from hil.session.session import Session, SessionOptions, open_run_log
from links.mavlink.link import MavlinkLink
from links.mavlink.wire import mavutil
from links.mocks.mock_fc import MockFcConfig, MockFlightController

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rocket_copy(
    tmp_path: Path,
    name: str,
    append: str = "",
    replace: tuple[tuple[str, str], ...] = (),
) -> Path:
    """A copy of a shipped rocket file with edits; its motor path made absolute."""
    text = (CONFIGS / name).read_text()
    for old, new in replace:
        assert old in text, old
        text = text.replace(old, new)
    motor = text.split('thrust_curve = "', 1)[1].split('"', 1)[0]
    text = text.replace(f'"{motor}"', json.dumps(str(CONFIGS / motor)))
    path = tmp_path / name
    path.write_text(text + "\n" + append)
    return path


class MockPeer:
    """A mock FC serving in a thread against a simulator listening on ``port``
    (``factory``: the flight computer's class, e.g. a hostile one)."""

    def __init__(
        self, port: int, cfg: MockFcConfig, max_s: float = 60.0, factory=MockFlightController
    ) -> None:
        self.fc = factory(f"tcp:127.0.0.1:{port}", cfg, connect_timeout_s=5)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.fc.run, args=(self.stop, max_s), daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        self.fc.close()


def fly_session(
    rocket_path: Path,
    log_dir: Path,
    cfg: MockFcConfig | None = None,
    peer_hook=None,
    link_kw: dict | None = None,
    fc_factory=MockFlightController,
    **options,
) -> tuple[dict, Path]:
    """Run a Session against a mock FC thread over TCP; (summary, run folder).

    ``peer_hook(peer, session)``, if given, runs in its own thread during the flight;
    ``link_kw`` goes to the MavlinkLink (``telemetry_url``, ``gcs_url``); ``fc_factory``
    makes the flight computer (``MockPeer``'s ``factory``).
    """
    rocket = load_rocket(rocket_path)
    opts = SessionOptions(log_dir=str(log_dir), status=False, **options)
    log = open_run_log(rocket, opts)
    link = MavlinkLink(
        "tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")), **(link_kw or {})
    )
    peer = MockPeer(link.conn.local_port, cfg or MockFcConfig(arm_after_s=0.0), factory=fc_factory)
    try:
        assert link.wait_for_peer(5.0)
        session = Session(rocket, link, opts, out=io.StringIO(), log=log)
        hook = None
        if peer_hook is not None:
            hook = threading.Thread(target=peer_hook, args=(peer, session), daemon=True)
            hook.start()
        summary = session.run()
        if hook is not None:
            hook.join(10)
    finally:
        peer.close()
    session.peer = peer
    return summary, Path(summary["run_dir"])


def events(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines()]


def state(run_dir: Path) -> dict:
    """The state log as {column: numpy array}."""
    cols, data = read_state(run_dir)
    return {c: data[:, i] for i, c in enumerate(cols)}


def tlog_messages(path: Path, types: list[str]) -> list:
    """Every message of ``types`` in a tlog, read back by pymavlink."""
    mlog = mavutil.mavlink_connection(str(path))
    out = []
    while True:
        m = mlog.recv_match(type=types)
        if m is None:
            break
        out.append(m)
    mlog.close()
    return out


def cli(*args: str, **kw) -> subprocess.Popen:
    """``python -m hil ARGS`` in a subprocess from the repository root."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "hil", *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def wait_for_state_rows(log: Path, proc: subprocess.Popen, rows: int = 200) -> None:
    """Poll until the run under ``log`` has ``rows`` rows in its state log (it is flying);
    the run's stderr in the error if it ended first."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        found = list(log.glob("*/state.f64"))
        if found and found[0].stat().st_size > rows * 8 * 40:
            return
        time.sleep(0.05)
    raise AssertionError(proc.stderr.read() if proc.poll() is not None else "no rows logged")


def make_multicast_netns() -> tuple[str | None, str]:
    """A network namespace of loopback alone with multicast routed to it: (its name, "");
    (None, why) where none can be made. The caller deletes it (``ip netns del NAME``)."""
    import uuid

    name = f"rh{uuid.uuid4().hex[:8]}"
    made = subprocess.run(["ip", "netns", "add", name], capture_output=True, text=True)
    if made.returncode != 0:
        return None, made.stderr.strip()
    for cmd in (
        ("ip", "link", "set", "lo", "up"),
        ("ip", "route", "add", "224.0.0.0/4", "dev", "lo"),
    ):
        subprocess.run(["ip", "netns", "exec", name, *cmd], check=True)
    return name, ""

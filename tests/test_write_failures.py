"""A run folder that cannot be written: refused before anything flies when the folder is
read-only; a write refused mid-run (a full disk) stops the run in one line naming the
file and the errno, exit 74, with a summary that says so and a folder that replays as
cut short.

The failures are the system's own: a file's descriptor pointed at /dev/full (every write
to it is ENOSPC, as on a full disk), a file-size limit on the process (RLIMIT_FSIZE: a
write past it is EFBIG), a folder the process has no right to write in. A real full
or read-only filesystem needs a mount: tests/test_mounted_disk_faults.py (``-m mounts``).
"""

from __future__ import annotations

import ctypes
import io
import json
import os
import resource
from contextlib import contextmanager
from pathlib import Path

import pytest

from hil.cli import main
from hil.config import load_rocket
from hil.errors import WriteFailed
from hil.runs import read_state
from hil.session.session import Session, SessionOptions, open_run_log
from links.mavlink.link import MavlinkLink
from links.mavlink.tlog import TlogWriter
from links.mocks.mock_fc import MockFcConfig
from tests.hil_helpers import CONFIGS, MockPeer, free_port, rocket_copy
from tests.test_replay import FcThread

SUBSONIC = CONFIGS / "model-subsonic.toml"
ENOSPC, EFBIG = 28, 27


def point_at_dev_full(path: Path) -> int:
    """Point every descriptor of this process open on ``path`` at /dev/full: from now on
    each write to that file fails with ENOSPC, as on a disk that has filled. How many."""
    full = os.open("/dev/full", os.O_WRONLY)
    found = 0
    try:
        for name in os.listdir("/proc/self/fd"):
            try:
                target = os.readlink(f"/proc/self/fd/{name}")
            except OSError:
                continue
            if target == str(path):
                os.dup2(full, int(name))
                found += 1
    finally:
        os.close(full)
    return found


# -- the files ------------------------------------------------------------------------------


def test_a_full_disk_under_the_state_log_keeps_what_was_written(tmp_path):
    log = open_run_log(load_rocket(rocket_copy(tmp_path, "model-subsonic.toml")),
                       SessionOptions(log_dir=str(tmp_path / "runs")))  # fmt: skip
    width = len(log.columns)
    for i in range(10):
        log.row([float(i)] * width)
    log.flush()  # ten rows on the disk
    assert point_at_dev_full(log.path("state.f64")) == 1
    for i in range(10, 15):
        log.row([float(i)] * width)
    with pytest.raises(WriteFailed) as failed:
        log.flush()
    assert failed.value.errno == ENOSPC and str(log.path("state.f64")) in str(failed.value)
    log.row([99.0] * width)  # after the failure: dropped, no second error
    log.flush()
    summary = {"ended": "completed"}
    log.close(summary)  # the close does not raise either
    assert summary["ended"] == "write failed"
    assert summary["write_failed"]["errno"] == ENOSPC
    on_disk = json.loads(log.path("summary.json").read_text())
    assert on_disk["write_failed"]["file"] == str(log.path("state.f64"))
    _, rows = read_state(log.dir)
    assert rows[:, 0].tolist() == [float(i) for i in range(10)]  # exactly what was flushed


def test_a_full_disk_under_the_tlog_fails_once_and_the_close_is_quiet(tmp_path):
    path = tmp_path / "telemetry.tlog"
    tlog = TlogWriter(str(path), clock=lambda: 0.0)
    tlog.write(b"\xfd" + bytes(20))
    tlog.flush()
    assert point_at_dev_full(path) == 1
    tlog.write(b"\xfd" + bytes(20))
    with pytest.raises(WriteFailed) as failed:
        tlog.close()  # the close's flush meets the full disk: said once, by the close
    assert failed.value.errno == ENOSPC and str(path) in str(failed.value)
    tlog.close()
    assert path.stat().st_size == 8 + 21  # the frame flushed before the disk filled


# -- a session ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["state.f64", "events.jsonl", "telemetry.tlog"])
def test_a_log_on_a_full_disk_ends_the_session_with_a_summary_naming_it(tmp_path, name):
    # the file's descriptor goes to /dev/full once the session is built: its first write
    # (an event at once, the state log and tlog at their first flush, 0.5 s in) fails
    rocket = load_rocket(rocket_copy(tmp_path, "model-subsonic.toml"))
    opts = SessionOptions(log_dir=str(tmp_path / "runs"), status=False, clock="fast",
                          duration_s=30.0)  # fmt: skip
    log = open_run_log(rocket, opts)
    link = MavlinkLink("tcpin:127.0.0.1:0", tlog_path=str(log.path("telemetry.tlog")))
    peer = MockPeer(link.conn.local_port, MockFcConfig(arm_after_s=0.0))
    try:
        assert link.wait_for_peer(5.0)
        session = Session(rocket, link, opts, out=io.StringIO(), log=log)
        assert point_at_dev_full(log.path(name)) == 1
        summary = session.run()
    finally:
        peer.close()
    assert summary["ended"] == "write failed"
    assert summary["write_failed"]["file"] == str(log.path(name))
    assert summary["write_failed"]["errno"] == ENOSPC
    assert summary["sim_time_s"] < 30.0  # stopped at the failure, not at the duration
    on_disk = json.loads(log.path("summary.json").read_text())
    assert on_disk["ended"] == "write failed" and on_disk["write_failed"]["errno"] == ENOSPC
    assert not log.path(".summary-reserve").exists()


# -- the command ----------------------------------------------------------------------------


@contextmanager
def file_size_limit(limit: int):
    """Within the block no file of this process grows past ``limit`` bytes: a write past
    it fails with EFBIG (RLIMIT_FSIZE; Python ignores SIGXFSZ). The soft limit only, put
    back at the end."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))


def test_a_run_whose_state_log_outgrows_the_limit_stops_in_one_line_and_replays_cut(
    tmp_path, capsys
):
    # a 96 KiB limit: the state log (304-byte rows, flushed every 500 ticks in a fast run)
    # passes it at its first flush, 0.5 s in; the summary, events and tlog stay below
    log = tmp_path / "runs"
    port = free_port()
    fc = FcThread(port, MockFcConfig(arm_after_s=0.0))
    try:
        argv = ["run", str(SUBSONIC), "--fc", f"tcpin:127.0.0.1:{port}", "--clock", "fast",
                "--duration", "30", "--log", str(log), "--quiet", "--wait-peer", "20"]  # fmt: skip
        with file_size_limit(96 * 1024):
            rc = main(argv)
    finally:
        fc.close()
    out, err = capsys.readouterr()
    assert rc == 74, err
    (line,) = [x for x in err.splitlines() if "error" in x]
    (run,) = [d for d in log.iterdir() if d.is_dir()]
    assert line.startswith(
        f"rocket-hil run: error: cannot write {run / 'state.f64'}: [Errno {EFBIG}]"
    )
    assert "summary in" in line
    summary = json.loads((run / "summary.json").read_text())
    assert summary["ended"] == "write failed" and summary["write_failed"]["errno"] == EFBIG
    assert summary["sim_time_s"] < 30.0
    assert "logs:" in out  # the figures up to the cut are printed
    assert main(["replay", str(run), "--json"]) == 0
    replayed = json.loads(capsys.readouterr().out)
    assert replayed["complete"] is False and replayed["identical"] is True
    assert replayed["torn_row_dropped"] is True  # the limit cut a row
    assert main(["replay", str(run)]) == 0
    assert "run cut short (write failed: cannot write" in capsys.readouterr().out


class _CapHeader(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]


class _CapData(ctypes.Structure):
    _fields_ = [(n, ctypes.c_uint32) for n in ("effective", "permitted", "inheritable")]


@contextmanager
def permissions_obeyed():
    """Within the block this thread writes only where the permissions let it: root's
    CAP_DAC_OVERRIDE is out of its effective set (capset; kept in the permitted set, so
    it comes back at the end). A user has no such power: nothing to do."""
    libc = ctypes.CDLL(None, use_errno=True)
    head, data = _CapHeader(0x20080522, 0), (_CapData * 2)()  # _LINUX_CAPABILITY_VERSION_3
    dropped = libc.capget(ctypes.byref(head), data) == 0 and data[0].effective & 2
    if dropped:
        data[0].effective &= ~2
        assert libc.capset(ctypes.byref(head), data) == 0
    try:
        yield
    finally:
        if dropped:
            data[0].effective |= 2
            libc.capset(ctypes.byref(head), data)


def test_a_read_only_log_folder_is_refused_before_anything_waits(tmp_path, capsys):
    folder = tmp_path / "readonly"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        argv = ["run", str(CONFIGS / "canard-controlled.toml"), "--log", str(folder),
                "--fc", f"tcpin:127.0.0.1:{free_port()}", "--wait-peer", "60"]  # fmt: skip
        with permissions_obeyed():
            rc = main(argv)
    finally:
        folder.chmod(0o755)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "waiting" not in err
    (line,) = [x for x in err.splitlines() if "error" in x]
    assert f"cannot write in the log folder {folder}: [Errno 13]" in line
    assert list(folder.iterdir()) == []

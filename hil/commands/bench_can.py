"""`bench`'s bench case: real time at 1 kHz with the flight computer and four DroneCAN fin
servos on the loop, each in a process of its own.

The simulator runs the canard rocket's session (1 kHz physics, 250 Hz HIL_SENSOR) against
``rocket-hil mock-fc`` in a second process and its four CAN servos as ``rocket-hil
mock-servos`` in a third, on ``udp_multicast``: python-can's bus across processes. That
bus sends onto the machine's network, so it runs only inside a network namespace made
for the measurement (``unshare -n``: loopback alone, multicast routed to it), never on
the host's network. Where no namespace can be made (no ``unshare``, not permitted), the
servos' loopback nodes run in the simulator's own process on a ``virtual`` bus instead,
and the figures say so (``transport``, ``note``).

Run as ``python -m hil.commands.bench_can --inner ...`` inside the namespace, this
module is that measurement's process: it prints the figures as one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

GROUP = "udp_multicast:239.74.163.7"  # a multicast group inside the namespace only
CONFIG = "canard-controlled.toml"
# the aims of the bench case (README "Speed"): the loop's own work with four CAN servos,
# the share of ticks overrun over the run and the lateness
AIM_WORK_P99_US = 350.0
AIM_OVERRUN_PCT = 0.3
AIM_LATENESS_P99_US = 100.0
_SETUP = 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec "$0" "$@"'


def namespace_prefix() -> tuple[list[str] | None, str]:
    """(the command prefix that runs a program in a fresh network namespace with loopback
    and multicast on it, or None; why not, when None)."""
    unshare, ip = shutil.which("unshare"), shutil.which("ip")
    if unshare is None or ip is None:
        return None, "no unshare or ip command on this machine"
    flags = "-n" if os.geteuid() == 0 else "-rn"  # -r: a user namespace, where allowed
    prefix = [unshare, flags, "--", "sh", "-c", _SETUP]
    try:
        probe = subprocess.run(
            [*prefix, "true"], capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.SubprocessError) as exc:
        return None, f"unshare failed: {exc}"
    if probe.returncode != 0:
        why = (probe.stderr.strip().splitlines() or ["refused"])[-1]
        return None, f"unshare {flags} refused here ({why})"
    return prefix, ""


def measure(duration_s: float, log_dir: str, rt_priority: bool = True) -> dict:
    """The bench case (see the module docstring): the figures, with ``aims``."""
    from hil.config.configs_path import shipped_config

    prefix, why = namespace_prefix()
    if prefix is not None:
        root = Path(__file__).resolve().parents[2]
        cmd = [*prefix, sys.executable, "-m", "hil.commands.bench_can", "--inner",
               "--duration", str(duration_s), "--log-dir", log_dir]  # fmt: skip
        if not rt_priority:
            cmd.append("--no-rt-priority")
        env = dict(os.environ, PYTHONPATH=str(root))
        done = subprocess.run(
            cmd, cwd=root, env=env, capture_output=True, text=True,
            timeout=duration_s * 3 + 120, check=False,
        )  # fmt: skip
        try:
            out = json.loads(done.stdout)
        except ValueError:
            tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
            out = {"error": f"the measurement in the network namespace failed: {tail}"}
        out.update(transport="udp_multicast", network_namespace=True, note="")
    else:
        from hil.commands.bench_hil import hil_loop

        path = shipped_config(CONFIG)
        channel = f"virtual:rocket-hil-bench-can-{os.getpid()}"
        out = hil_loop(path, "realtime", duration_s, log_dir, rt_priority, None, channel, True)
        out.update(
            transport="virtual",
            network_namespace=False,
            note=f"no network namespace ({why}): the four loopback servos ran in the "
            "simulator's own process on a virtual bus, not in a third process",
        )
    out["aims"] = aims_of(out)
    return out


def figures(out: dict) -> dict:
    """The three figures with aims: the tick's own work (p99 us), overruns (%), p99
    lateness (us); None where the run gave none."""
    rt = out.get("realtime") or {}
    work = out.get("tick_work") or {}
    lat = rt.get("lateness_us") or {}
    return {
        "hil_can_tick_work_p99_us": work.get("p99_us"),
        "hil_can_overrun_pct": rt.get("overrun_pct"),
        "hil_can_lateness_p99_us": lat.get("p99"),
    }


AIMS = {
    "hil_can_tick_work_p99_us": (f"<= {AIM_WORK_P99_US:g} us", AIM_WORK_P99_US),
    "hil_can_overrun_pct": (f"<= {AIM_OVERRUN_PCT:g} %", AIM_OVERRUN_PCT),
    "hil_can_lateness_p99_us": (f"<= {AIM_LATENESS_P99_US:g} us", AIM_LATENESS_P99_US),
}


def aims_of(out: dict) -> dict:
    """{figure: {"value", "aim", "met"}} for each of the three figures measured."""
    res = {}
    for key, v in figures(out).items():
        if v is not None:
            text, limit = AIMS[key]
            res[key] = {"value": v, "aim": text, "met": v <= limit}
    return res


def _inner(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.commands.bench_can")
    ap.add_argument("--inner", action="store_true", required=True)
    ap.add_argument("--duration", type=float, required=True)
    ap.add_argument("--log-dir", required=True)
    ap.add_argument("--no-rt-priority", action="store_true")
    args = ap.parse_args(argv)
    from hil.commands.bench_hil import hil_loop
    from hil.config.configs_path import shipped_config

    out = hil_loop(
        shipped_config(CONFIG), "realtime", args.duration, args.log_dir,
        not args.no_rt_priority, None, GROUP, False,
    )  # fmt: skip
    json.dump(out, sys.stdout)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(_inner(sys.argv[1:]))

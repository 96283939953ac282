"""Profile one lockstep exchange on both sides: the simulator and the mock FC process.

    python benchmarks/lockstep_profile.py [--duration S] [--top N] [--no-profile] [--json]

Flies the bench's lockstep session (the shipped high-power rocket, 1 kHz physics, 250 Hz
HIL_SENSOR, ``rocket-hil mock-fc`` in another process over TCP) and prints, for each side,
the CPU it spent per HIL_SENSOR exchange (four physics ticks) and, under cProfile, the
functions that spent it (own time per exchange, µs). cProfile adds its own overhead (about
a microsecond a call), so the profiled figures are above the plain ones: ``--no-profile``
measures the CPU alone. CPU per exchange does not depend on how loaded the machine is the
way steps/s does; the load average is printed beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import pstats
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hil.commands.bench_hil import hil_loop  # noqa: E402
from hil.config.configs_path import shipped_config  # noqa: E402


def top_functions(prof_path: Path, exchanges: int, n: int) -> list[tuple[str, float, float]]:
    """(function, own µs per exchange, calls per exchange) of the ``n`` costliest."""
    st = pstats.Stats(str(prof_path))
    rows = []
    for (file, line, name), (_cc, nc, tt, _ct, _callers) in st.stats.items():
        where = f"{Path(file).name}:{line}({name})" if line else name
        rows.append((where, 1e6 * tt / exchanges, nc / exchanges))
    rows.sort(key=lambda r: -r[1])
    return rows[:n]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="rocket file (default: the shipped high-power example)")
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default 5)")
    ap.add_argument("--top", type=int, default=25, help="functions listed per side")
    ap.add_argument("--no-profile", action="store_true", help="CPU figures only, no cProfile")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    path = args.config or shipped_config("highpower-transonic.toml")
    with tempfile.TemporaryDirectory(prefix="rocket-hil-profile-") as tmp:
        prof_dir = None if args.no_profile else tmp
        r = hil_loop(path, "lockstep", args.duration, tmp, profile_dir=prof_dir)
        if "error" in r:
            print(r["error"], file=sys.stderr)
            return 1
        n = r["hil_sensor_sent"]
        out = {k: r[k] for k in r if k != "round_trip_ms"}
        if prof_dir is not None:
            for side in ("simulator", "mock_fc"):
                p = Path(tmp) / f"{side}.prof"
                out[f"{side}_top"] = top_functions(p, n, args.top) if p.is_file() else []
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        print()
        return 0
    print(
        f"lockstep {r['ticks']} ticks, {n} exchanges, {r['steps_per_s']:.0f} steps/s, "
        f"load {out['load_average']} on {os.cpu_count()} CPUs"
        + (" (under cProfile)" if prof_dir else "")
    )
    fc = out["mock_fc_cpu_us_per_exchange"]
    print(
        f"CPU per exchange: simulator {out['simulator_cpu_us_per_exchange']:.0f} us "
        f"({out['simulator_cpu_us_per_tick']:.0f} us a tick), mock FC "
        + ("?" if fc is None else f"{fc:.0f} us")
    )
    for side in ("simulator", "mock_fc"):
        rows = out.get(f"{side}_top")
        if not rows:
            continue
        print(f"\n{side}: own time per exchange")
        for where, us, calls in rows:
            print(f"  {us:8.1f} us  {calls:7.2f} calls  {where}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

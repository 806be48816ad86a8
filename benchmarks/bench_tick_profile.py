"""Benchmark (not a test): where one tick's time goes, by module (issue 33, part 4).

    python benchmarks/bench_tick_profile.py [--ticks 5000] [--top 25]
    python benchmarks/bench_tick_profile.py --no-profile [--ticks 2000]

The real service with the VRChat, VMT and VMC sinks sending to loopback receivers, fed raw
frames from memory (no port, as ``bench_tick_cold.py``), run under cProfile after a warm-up.
It prints the profiled time per tick by module (each function's own time, summed over its
file), then the functions that take the most. cProfile's own cost weighs on code with many
small calls, so the shares say where to look, not what a change will save: measure that with
``bench_tick_cold.py`` and ``bench_budget.py``.

``--no-profile`` times the same ticks without the profiler instead: seven runs of ``--ticks``
ticks back to back, the thread's CPU per tick, their minimum and median (how each change of
issue 33's part 4 was measured, docs/performance.md).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import tempfile
import time
from pathlib import Path

from bench_tick_cold import Frames
from harness import RAW_CALIBRATION, config_toml, drain, machine_line, receivers

from bridge.config import load_config
from bridge.runtime.app import build_session

ROOT = Path(__file__).resolve().parents[1]
WARMUP_TICKS = 300


def _where(filename: str) -> str:
    """A profiled function's file as this project names it (the standard library as ~)."""
    if filename.startswith(str(ROOT)):
        return str(Path(filename).relative_to(ROOT))
    return filename.split("site-packages/")[-1] if "site-packages/" in filename else "~"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=5000)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--no-profile", action="store_true",
                    help="time the ticks without cProfile (7 runs: min and median)")
    args = ap.parse_args()
    print(machine_line())
    rx = receivers(3)
    tmp = Path(tempfile.mkdtemp(prefix="slipper-profile-"))
    (tmp / "config.toml").write_text(config_toml(
        'url = "sim://stand"', {n: s.getsockname()[1]
                                for n, s in zip(("vrchat", "vmt", "vmc"), rx, strict=True)}))
    session = build_session(load_config(tmp / "config.toml"), calibration=RAW_CALIBRATION)
    svc = session.service
    svc.source.close()
    svc.source = Frames()
    for _ in range(WARMUP_TICKS):
        svc.tick()
    drain(rx)
    if args.no_profile:
        runs = []
        for _run in range(7):
            c0 = time.thread_time()
            for k in range(args.ticks):
                svc.tick()
                if k % 20 == 0:
                    drain(rx)
            runs.append((time.thread_time() - c0) / args.ticks * 1e6)
        session.close()
        for s in rx:
            s.close()
        print(f"7 x {args.ticks} ticks, VRChat + VMT + VMC, hot: min {min(runs):.1f} us, "
              f"median {statistics.median(runs):.1f} us a tick")
        return 0
    profile = cProfile.Profile()
    profile.enable()
    for k in range(args.ticks):
        svc.tick()
        if k % 20 == 0:
            drain(rx)
    profile.disable()
    session.close()
    for s in rx:
        s.close()
    stats = pstats.Stats(profile)
    raw = stats.stats  # type: ignore[attr-defined]   # pstats keeps its table here
    total = sum(v[2] for v in raw.values())
    n = args.ticks
    print(f"{n} ticks, VRChat + VMT + VMC: {total / n * 1e6:.0f} us a tick under cProfile")
    by_file: dict[str, float] = {}
    for (filename, _line, _name), v in raw.items():
        key = _where(filename)
        by_file[key] = by_file.get(key, 0.0) + v[2]
    print("by module (own time):")
    for key, t in sorted(by_file.items(), key=lambda kv: -kv[1])[:args.top]:
        print(f"  {t / n * 1e6:7.1f} us  {100 * t / total:5.1f} %  {key}")
    print("by function (own time):")
    rows = sorted(raw.items(), key=lambda kv: -kv[1][2])[:args.top]
    for (filename, line, name), v in rows:
        print(f"  {v[2] / n * 1e6:7.1f} us  {v[1] / n:5.1f} calls  {_where(filename)}:{line} "
              f"{name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

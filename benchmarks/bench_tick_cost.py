"""Benchmark (not a test): the CPU work of one service tick, counted, not timed.

    python benchmarks/bench_tick_cost.py [--ticks 10000] [--sinks vrchat,vmt,vmc]
                                         [--against DIR]

One service ticks over simulated slippers (``sim://tour``, looped, unpaced) with the VRChat,
VMT and VMC sinks sending to loopback sockets that this script drains. The figure is the number
of user-space CPU instructions per tick, from ``perf stat -e instructions:u``: a run of
``--ticks`` ticks minus a run of none, so start-up and imports cancel out. Unlike a time, it
is the same from run to run within about 0.1 % on a loaded machine, so a change of 1 % in the
work of a tick shows (docs/performance.md). Without ``perf`` it falls back to process time per
tick, which is noisy (5-10 %).

``--against DIR`` runs the same count on another checkout too (e.g. a ``git worktree`` of an
older commit), with ``PYTHONPATH`` on it, and prints both.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from harness import drain, receivers

ROOT = Path(__file__).resolve().parents[1]
WARMUP_TICKS = 2000     # the baseline and the first steps: not what a running bridge does


def _ticks(n: int, sinks: list[str]) -> None:
    """The measured body: ``n`` ticks after the warm-up (run in a child process)."""

    try:
        from bridge.runtime.service import Service
    except ImportError:         # a checkout from before the layers (issue 19)
        from bridge.service import Service  # type: ignore[no-redef]
    from bridge.sinks.steamvr_driver_shim import VMTSink
    from bridge.sinks.vmc import VMCSink
    from bridge.sinks.vrchat_osc import VRChatSink
    from bridge.sources.sim import SimSource

    rx = receivers(3)
    ports = [s.getsockname()[1] for s in rx]
    make = {"vrchat": lambda: VRChatSink("127.0.0.1", ports[0]),
            "vmt": lambda: VMTSink("127.0.0.1", ports[1], listen_port=None),
            "vmc": lambda: VMCSink("127.0.0.1", ports[2], rate_hz=None)}
    svc = Service(SimSource("tour", paced=False, loop=True), [make[k]() for k in sinks])


    for i in range(WARMUP_TICKS + n):
        svc.tick()
        if i % 100 == 0:
            drain(rx)


def _count(pythonpath: Path, n: int, sinks: list[str], perf: str | None) -> float:
    """Instructions (or CPU seconds without perf) of a child running ``n`` measured ticks."""
    env = {**os.environ, "PYTHONPATH": str(pythonpath)}
    cmd = [sys.executable, __file__, "--child", str(n), "--sinks", ",".join(sinks)]
    if perf is None:
        t0 = os.times()
        subprocess.run(cmd, env=env, cwd=pythonpath, check=True)
        t1 = os.times()
        return (t1.children_user + t1.children_system) - (t0.children_user + t0.children_system)
    out = subprocess.run([perf, "stat", "-x", ",", "-e", "instructions:u", *cmd], env=env,
                         cwd=pythonpath, check=True, capture_output=True, text=True).stderr
    for line in out.splitlines():
        if "instructions" in line:
            return float(line.split(",")[0])
    raise SystemExit(f"perf gave no instruction count:\n{out}")


def _perf_that_counts() -> str | None:
    """``perf``, if it is installed and can count instructions here (a VM without hardware
    counters answers "<not supported>"; issue 33: the benchmark crashed on that)."""
    perf = shutil.which("perf")
    if perf is None:
        return None
    out = subprocess.run([perf, "stat", "-x", ",", "-e", "instructions:u", "true"],
                         capture_output=True, text=True).stderr
    for line in out.splitlines():
        if "instructions" in line:
            try:
                float(line.split(",")[0])
            except ValueError:
                return None
            return perf
    return None


def per_tick(pythonpath: Path, n: int, sinks: list[str], perf: str | None) -> float:
    return (_count(pythonpath, n, sinks, perf) - _count(pythonpath, 0, sinks, perf)) / n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=int, default=10000)
    ap.add_argument("--sinks", default="vrchat,vmt,vmc")
    ap.add_argument("--against", type=Path, help="another checkout to count too")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    sinks = [s for s in args.sinks.split(",") if s]
    if args.child is not None:
        _ticks(args.child, sinks)
        return 0
    perf = _perf_that_counts()
    unit = "instructions" if perf else "CPU microseconds (no perf counters here: noisy)"
    scale = 1.0 if perf else 1e6
    print(f"{args.ticks} ticks after {WARMUP_TICKS} of warm-up, sinks: {', '.join(sinks) or 'none'}"
          f"; {unit} per tick")
    started = time.perf_counter()
    here = per_tick(ROOT, args.ticks, sinks, perf)
    here *= scale
    print(f"  this checkout ({ROOT}): {here:,.0f}")
    if args.against is not None:
        there = per_tick(args.against.resolve(), args.ticks, sinks, perf) * scale
        print(f"  {args.against}: {there:,.0f}  (this one {100 * (here / there - 1):+.2f} %)")
    print(f"  ({time.perf_counter() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark (not a test): one tick's CPU hot (back to back) and cold (after a 10 ms sleep).

    python benchmarks/bench_tick_cold.py [--ticks 400]

The real service with the VRChat, VMT and VMC sinks sending to loopback sockets, fed raw
frames from memory (no port), as ``run`` builds it. Each tick's CPU is taken with
``time.thread_time()`` around ``Service.tick``; the median of ``--ticks`` ticks is printed:
- hot: ticks back to back (the caches hold the bridge's code and data);
- cold: a 10 ms sleep before each tick, as at 100 frames/s.
Then the same without sinks, and the three datagrams alone (the kernel's share). The gap
between hot and cold is what a wake-up costs beyond the work itself on this machine
(docs/performance.md, "Budget").
"""

from __future__ import annotations

import argparse
import socket
import statistics
import tempfile
import time
from pathlib import Path

from harness import RAW_CALIBRATION, config_toml, drain, machine_line, receivers

from bridge.config import load_config
from bridge.core.frames import LoadFrame
from bridge.runtime.app import build_session
from bridge.sources.base import UNIT_COUNTS, Source


class Frames(Source):
    """Raw frames from memory, one per read, never waiting."""

    unit = UNIT_COUNTS
    rate_hz = 100.0

    def __init__(self) -> None:
        super().__init__("memory")
        self.i = 0

    def _read_internal(self, timeout_s: float | None) -> LoadFrame | None:
        self.i += 1
        return LoadFrame(self.i * 0.01, tuple(100_000.0 + (self.i % 7) * 50 for _ in range(8)),
                         seq=self.i & 0xFFFF)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=400)
    args = ap.parse_args()
    print(machine_line())
    rx = receivers(3)
    tmp = Path(tempfile.mkdtemp(prefix="slipper-cold-"))
    names = ("vrchat", "vmt", "vmc")
    (tmp / "config.toml").write_text(config_toml(
        'url = "sim://stand"', {n: s.getsockname()[1] for n, s in zip(names, rx, strict=True)}))
    cal = RAW_CALIBRATION
    session = build_session(load_config(tmp / "config.toml"), calibration=cal)
    svc = session.service
    svc.source.close()
    svc.source = Frames()


    def median_tick(gap_s: float) -> float:
        cpu = []
        for k in range(args.ticks):
            if gap_s:
                time.sleep(gap_s)
            c0 = time.thread_time()
            svc.tick()
            cpu.append(time.thread_time() - c0)
            if gap_s or k % 20 == 0:
                drain(rx)
        return 1e6 * statistics.median(cpu)

    for _ in range(300):          # warm-up: the estimator's baseline state, the caches
        svc.tick()
    drain(rx)
    all_sinks = list(svc.sinks)
    for label, sinks in (("VRChat + VMT + VMC", all_sinks), ("no sinks", all_sinks[:1])):
        svc.sinks = sinks
        print(f"  {label:18s} tick CPU median: hot {median_tick(0.0):6.0f} us, "
              f"cold (after 10 ms asleep) {median_tick(0.01):6.0f} us")
    svc.sinks = all_sinks
    session.close()
    # the kernel's share: the three datagrams alone, on connected loopback sockets
    tx = []
    for r in rx:
        t = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        t.connect(r.getsockname())
        tx.append(t)
    payload = b"\0" * 300
    for label, gap in (("hot", 0.0), ("cold (after 10 ms asleep)", 0.01)):
        cpu = []
        for _ in range(args.ticks):
            if gap:
                time.sleep(gap)
            c0 = time.thread_time()
            for t in tx:
                t.send(payload)
            cpu.append(time.thread_time() - c0)
            for r in rx:
                try:
                    while True:
                        r.recv(65535)
                except BlockingIOError:
                    pass
        print(f"  three 300-byte UDP sends alone, {label}: "
              f"{1e6 * statistics.median(cpu):.0f} us")
    for t in tx:
        t.close()
    for s in rx:
        s.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

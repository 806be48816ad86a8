"""Benchmark (not a test): the cost of one tick in the VRChat OSC sink.

    python benchmarks/bench_vrchat.py [--ticks N]

Measures ``VRChatSink.write`` (pose conversion, checks, encoding one bundle of 13 messages and
sending it over a real loopback UDP socket to a receiving socket) with perf_counter_ns, and
the bundle size.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import sys
import threading
import time

from harness import machine_line

from bridge.core.frames import LoadFrame
from bridge.offline.replay import estimate_rows
from bridge.sinks.base import Tick
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.sim import SimSource


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000)
    args = ap.parse_args()
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.2)
    sizes: list[int] = []
    stop = threading.Event()

    def drain() -> None:
        while not stop.is_set():
            try:
                sizes.append(len(rx.recv(65535)))
            except TimeoutError:
                continue

    t = threading.Thread(target=drain, daemon=True)
    t.start()
    src = SimSource("walk_forward", seconds=args.ticks / 100.0, paced=False)
    rows = []
    while (f := src.read()) is not None:
        rows.append((f.t_s, f.values))
    rigs = list(estimate_rows(rows))
    sink = VRChatSink("127.0.0.1", rx.getsockname()[1])
    frame = LoadFrame(0.0, (8.75,) * 8)
    samples = []
    clock = time.perf_counter_ns
    for rig in rigs:
        tick = Tick(rig.t_s, frame, frame.values, rig, rig.t_s)
        t0 = clock()
        sink.write(tick)
        samples.append((clock() - t0) / 1000.0)
        if len(samples) % 50 == 0:
            time.sleep(0.001)   # let the receiver keep up
    sink.close()
    time.sleep(0.3)
    stop.set()
    t.join()
    rx.close()
    samples.sort()
    print(machine_line())
    print(f"VRChat sink tick (convert + check + encode + send): median "
          f"{statistics.median(samples):.1f} us, p99 {samples[int(0.99 * (len(samples) - 1))]:.1f}"
          f" us over {len(samples)} ticks; bundle {statistics.median(sizes):.0f} bytes; "
          f"{sink.errors} send errors")
    return 0


if __name__ == "__main__":
    sys.exit(main())

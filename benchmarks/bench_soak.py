"""Benchmark (not a test): an hour of frames through the whole pipeline, as fast as it goes.

    python benchmarks/bench_soak.py [--hours 1]

sim://tour runs unpaced and looped for ``--hours`` of device time at 100 frames/s, which is
360,000 frames per hour. The frames pass through the estimator and every sink: VRChat, VMT
and VMC, to loopback receivers that drain them, and the recorder writes the CSV. Reported:
- the throughput;
- the resident memory after the first 10 % of the frames and at the end (the growth is what
  an hour adds);
- frames lost, counting the source's own drops and the recorded rows against the frames read.
"""

from __future__ import annotations

import argparse
import os
import socket
import tempfile
import threading
import time
from pathlib import Path

from harness import machine_line, receivers

from bridge.runtime.service import Service
from bridge.sinks.recorder import RecorderSink
from bridge.sinks.steamvr_driver_shim import VMTSink
from bridge.sinks.vmc import VMCSink
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.sim import SimSource


def rss_mb() -> float:
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    args = ap.parse_args()
    n = int(args.hours * 3600 * 100)
    print(machine_line())
    stop = threading.Event()
    rx, threads = [], []
    got = [0, 0, 0]
    for k, s in enumerate(receivers(3, timeout_s=0.2, buffer_bytes=4 << 20)):
        rx.append(s)

        def drain(sock: socket.socket = s, i: int = k) -> None:
            while not stop.is_set():
                try:
                    sock.recv(65535)
                    got[i] += 1
                except TimeoutError:
                    continue
        threads.append(threading.Thread(target=drain, daemon=True))
    for t in threads:
        t.start()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "soak.csv"
        src = SimSource("tour", paced=False, loop=True)
        sinks = [VRChatSink("127.0.0.1", rx[0].getsockname()[1], head_yaw="off"),
                 VMTSink("127.0.0.1", rx[1].getsockname()[1], listen_port=None),
                 VMCSink("127.0.0.1", rx[2].getsockname()[1], rate_hz=None),
                 RecorderSink(str(out), source_url="sim://tour", rate_hz=100.0)]
        svc = Service(src, sinks)
        rss0 = None
        t0 = time.perf_counter()
        while svc.stats.frames < n:
            svc.tick()
            if rss0 is None and svc.stats.frames >= n // 10:
                rss0 = rss_mb()
        elapsed = time.perf_counter() - t0
        rss1 = rss_mb()
        frames = svc.stats.frames
        svc.close()
        rows = sum(1 for _ in out.open()) - 1
        size = out.stat().st_size
    stop.set()
    for t in threads:
        t.join(5)
    print(f"{frames} frames ({frames / 100 / 3600:.2f} h of device time) in {elapsed:.1f} s: "
          f"{frames / elapsed:.0f} frames/s, {elapsed / frames * 1e6:.0f} us per frame")
    print(f"RSS after 10 %: {rss0:.1f} MB, at the end: {rss1:.1f} MB, growth "
          f"{rss1 - (rss0 or rss1):+.1f} MB")
    print(f"frames lost: {src.dropped_frames} dropped by the source, {frames - rows} not "
          f"recorded ({rows} rows, {size / 2**20:.0f} MB of CSV)")
    print(f"datagrams received: VRChat {got[0]}, VMT {got[1]}, VMC {got[2]} (loopback UDP may "
          "drop under this unpaced load; the bridge never waits for a receiver)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

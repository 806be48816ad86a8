"""Benchmark (not a test): host decode cost, and latency from a device frame to the OSC datagram.

    python benchmarks/bench_serial.py [--seconds 20]

1. Decode: ``FrameDecoder.feed`` over 100,000 frames fed one frame per call; cost per frame.
2. End to end, through a real pty and real loopback UDP: a writer thread writes one samples
   frame every 12.5 ms into the pty master and notes the time ``os.write`` returned (the last
   byte is then on the line); the bridge (serial source -> estimator -> VRChat sink) reads the
   slave; a receiver thread notes when each OSC bundle arrives. Latency = arrival of bundle k -
   write of frame k (frames are 12.5 ms apart, so the pairing is unambiguous). It includes the
   pty, the reader thread, the tick, encoding, the UDP send and the receiver's wake-up.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import sys
import threading
import time
import tty

from harness import machine_line

from bridge.core.calibration import Calibration
from bridge.protocols.slipper import FrameDecoder, encode_samples
from bridge.runtime.service import Service
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.slipper_serial import SlipperSerialSource


def bench_decode(n: int = 100_000) -> float:
    frames = [encode_samples(i & 0xFFFF, [i + k for k in range(8)]) for i in range(1000)]
    dec = FrameDecoder()
    t0 = time.perf_counter()
    for i in range(n):
        dec.feed(frames[i % 1000])
    dt = time.perf_counter() - t0
    assert dec.stats.frames == n
    return dt / n * 1e6


def pct(xs: list[float], p: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(p * (len(xs) - 1)))]


def bench_latency(seconds: float) -> tuple[list[float], int, int]:
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.5)
    arrivals: list[float] = []
    writes: list[float] = []
    stop = threading.Event()

    def receive() -> None:
        while not stop.is_set():
            try:
                rx.recv(65535)
            except TimeoutError:
                continue
            arrivals.append(time.perf_counter())

    def write() -> None:
        n = int(seconds * 80)
        t_next = time.perf_counter() + 0.5
        for i in range(n):
            while time.perf_counter() < t_next:
                time.sleep(0.0005)
            os.write(master, encode_samples(i & 0xFFFF, [100_000 + i % 7] * 8))
            writes.append(time.perf_counter())
            t_next += 0.0125

    cal = Calibration(standing_kg=(8.75,) * 8, twist_right_kg=(7.0, 7.0),
                      twist_left_kg=(-7.0, -7.0), offset_counts=(0.0,) * 8,
                      scale_kg_per_count=(8.75e-5,) * 8)
    src = SlipperSerialSource(path)
    sink = VRChatSink("127.0.0.1", rx.getsockname()[1], head_yaw="off")
    svc = Service(src, [sink], calibration=cal)
    threads = [threading.Thread(target=receive, daemon=True),
               threading.Thread(target=write, daemon=True)]
    for t in threads:
        t.start()
    end = time.monotonic() + seconds + 2.0
    while time.monotonic() < end:
        svc.tick()
    svc.close()
    stop.set()
    for t in threads:
        t.join(timeout=5)
    rx.close()
    os.close(master)
    os.close(slave)
    k = min(len(writes), len(arrivals) - 3)      # the last 3 bundles are the closing zeros
    lat = [(arrivals[i] - writes[i]) * 1000 for i in range(k)]
    return lat, len(writes), len(arrivals)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    print(machine_line())
    print(f"decode: {bench_decode():.2f} us per frame (FrameDecoder.feed, one frame per call)")
    lat, n_w, n_r = bench_latency(args.seconds)
    print(f"frame on pty -> OSC bundle received: median {statistics.median(lat):.2f} ms, "
          f"p99 {pct(lat, 0.99):.2f} ms, max {max(lat):.2f} ms over {len(lat)} frames "
          f"({n_w} written, {n_r} bundles received)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark (not a test): what waking up 100 times a second costs a Python process here.

    python benchmarks/bench_wake_floor.py [--seconds 20] [--rate 100]

A child process writes one 34-byte frame per period into a pty. This process reads it in the
leanest loop Python allows: one ``select`` and one ``os.read`` per frame, nothing else. Its CPU
(user+sys, from the kernel) is the floor under any CPython bridge on this machine: the bridge
does this and then its tick. A second pass measures pyserial's own read pattern on the same
pty (``in_waiting`` + ``read``), which the bridge used before it read the descriptor itself.
"""

from __future__ import annotations

import argparse
import os
import select
import time
import tty

from harness import machine_line

from bridge.protocols.slipper import encode_samples


def writer(master: int, rate: float, seconds: float) -> None:
    frame = encode_samples(1, [100_000] * 8)
    t = time.perf_counter()
    for _ in range(int(rate * seconds)):
        while time.perf_counter() < t:
            time.sleep(0.0005)
        os.write(master, frame)
        t += 1.0 / rate


def measure(mode: str, rate: float, seconds: float) -> tuple[int, float]:
    master, slave = os.openpty()
    tty.setraw(slave)
    pid = os.fork()
    if pid == 0:
        writer(master, rate, seconds + 1.5)
        os._exit(0)
    ser = None
    if mode == "pyserial":
        import serial

        ser = serial.Serial(os.ttyname(slave), timeout=0.02)
    time.sleep(0.5)
    os.read(slave, 65536)
    n, c0, w0 = 0, time.process_time(), time.perf_counter()
    while time.perf_counter() - w0 < seconds:
        if ser is None:
            ready, _, _ = select.select((slave,), (), (), 0.02)
            if ready:
                os.read(slave, 4096)
                n += 1
        else:
            if ser.read(ser.in_waiting or 1):
                n += 1
    used = time.process_time() - c0
    os.waitpid(pid, 0)
    if ser is not None:
        ser.close()
    os.close(master)
    os.close(slave)
    return n, used


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=100.0)
    args = ap.parse_args()
    print(machine_line())
    for mode in ("select", "pyserial"):
        n, used = measure(mode, args.rate, args.seconds)
        print(f"  {mode:8s} {n} wake-ups with data in {args.seconds:g} s: CPU "
              f"{100 * used / args.seconds:.2f} % of one core, {1e6 * used / max(n, 1):.0f} us "
              "a frame")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

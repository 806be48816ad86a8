"""Benchmark (not a test): what waking up 100 times a second costs a Python process here.

    python benchmarks/bench_wake_floor.py [--seconds 20] [--rate 100]
    python benchmarks/bench_wake_floor.py --child PTY [--send PORT ...] [--encode]


A child process writes one 34-byte frame per period into a pty. This process reads it in the
leanest loop Python allows: one ``select`` and one ``os.read`` per frame, nothing else. Its CPU
(user+sys, from the kernel) is the floor under any CPython bridge on this machine: the bridge
does this and then its tick. A second pass measures pyserial's own read pattern on the same
pty (``in_waiting`` + ``read``), which the bridge used before it read the descriptor itself.

``--child PTY`` is the same lean loop on a pty another process writes (``bench_budget.py`` runs
it beside the bridge, fed the same frames at the same instants, so the floor and the bridge are
measured in one run on one machine state). With ``--send PORT``, each frame also goes out as
one 300-byte datagram to each 127.0.0.1 PORT: the floor of a bridge that sends. With
``--encode`` as well, the datagrams are what the three outputs send, made by this project's
codecs from each frame: the frame decoded and its counts turned into kg, three poses made from
the loads, and VRChat's bundle (three trackers), VMT's (three room poses) and VMC's (three
trackers and the time) encoded from them, one to each PORT in that order. No estimator, no
checks, no status: the floor of any bridge in CPython that speaks these protocols.
"""

from __future__ import annotations

import argparse
import os
import select
import socket
import time
import tty
from collections.abc import Callable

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


def encoder() -> Callable[[bytes], list[bytes]]:
    """Bytes read -> the three outputs' datagrams for the last frame in them (see above)."""
    from harness import RAW_CALIBRATION

    from bridge.core.geometry import Pose
    from bridge.protocols import vmc, vmt
    from bridge.protocols.osc import encode_bundle
    from bridge.protocols.slipper import FrameDecoder, SampleFrame
    from bridge.protocols.vrchat import TrackerEncoder

    decoder, enc, cal = FrameDecoder(), TrackerEncoder(), RAW_CALIBRATION

    def encode(data: bytes) -> list[bytes]:
        frames = [f for f in decoder.feed(data) if isinstance(f, SampleFrame)]
        if not frames:
            return []
        kg = cal.counts_to_kg(frames[-1].values)
        x, z = (kg[0] - kg[3]) * 1e-3, (kg[1] - kg[2]) * 1e-3
        poses = [Pose.from_yaw(x, 0.9, z, kg[4]), Pose.from_yaw(x - 0.1, 0.08, z, kg[5]),
                 Pose.from_yaw(x + 0.1, 0.08, z, kg[6])]
        vrc: list[bytes] = []
        for i, pose in enumerate(poses, 1):
            vrc += enc.pose_messages(i, pose)
        return [encode_bundle(vrc),
                encode_bundle([vmt.room_message(i, 1, pose) for i, pose in enumerate(poses)]),
                encode_bundle([vmc.device(vmc.ADDR_TRA, f"slipper-{i}", pose)
                               for i, pose in enumerate(poses)] + [vmc.time_message(0.01)])]

    return encode


def child(path: str, ports: list[int], encode: bool = False) -> int:
    """Read ``path`` in the lean loop until its writer goes away; send to ``ports`` per read
    (with ``encode``, the outputs' own datagrams)."""
    make = encoder() if encode else None
    fd = os.open(path, os.O_RDONLY | os.O_NOCTTY)
    tty.setraw(fd)
    tx = []
    for port in ports:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.connect(("127.0.0.1", port))
        tx.append(s)
    payload = b"\0" * 300
    while True:
        ready, _, _ = select.select((fd,), (), (), 0.5)
        if ready:
            try:
                data = os.read(fd, 4096)
            except OSError:            # the master closed: the run is over
                return 0
            if not data:
                return 0
            for s, out in zip(tx, make(data) if make else [payload] * len(tx), strict=False):
                s.send(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--child", metavar="PTY", help="only read PTY in the lean loop (see above)")
    ap.add_argument("--send", metavar="PORT", type=int, action="append", default=[],
                    help="with --child: one datagram to 127.0.0.1:PORT per frame")
    ap.add_argument("--encode", action="store_true",
                    help="with --child: send what the three outputs send, encoded per frame")
    args = ap.parse_args()
    if args.child:
        return child(args.child, args.send, args.encode)
    print(machine_line())
    for mode in ("select", "pyserial"):
        n, used = measure(mode, args.rate, args.seconds)
        print(f"  {mode:8s} {n} wake-ups with data in {args.seconds:g} s: CPU "
              f"{100 * used / args.seconds:.2f} % of one core, {1e6 * used / max(n, 1):.0f} us "
              "a frame")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

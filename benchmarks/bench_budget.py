"""Benchmark (not a test): issue 10's latency and CPU budget, for the bridge as a user runs it.

    python benchmarks/bench_budget.py [--seconds 60] [--rate 100] [--load]

A real ``slipper-bridge run`` process reads a real pty as its serial port. This script is the
device and the three receivers:
- a writer thread writes one samples frame per period into the pty master and notes when
  ``os.write`` returned (the frame's last byte is then on the port);
- three loopback UDP sockets stand for VRChat, the VMT driver and a VMC receiver. All three
  sinks are on and send every frame.

Figures:
- **Latency per sink**: from a frame's last byte to the first datagram of that sink that arrives
  after it, before the next frame. It includes the pty, the reader thread, the tick, encoding,
  the send and this process's wake-up, so it is an upper bound on "inside the bridge".
- **CPU** of the bridge process, read from /proc over the run after a 5 s warm-up (imports and
  start-up are not counted), as a share of one core: the scheduler's run time in nanoseconds
  (schedstat), with the user/sys split from the coarser clock ticks.
- **Frames**: written, estimated (the bridge's own count), and the sinks' datagrams.
- **The wake floor, in the same run**: two more processes read ptys of their own in the
  leanest loop Python allows (``bench_wake_floor.py --child``), fed the same frames at the same
  instants: one only reads (the floor issue 33 holds the bridge to, within 3 times), one also
  sends three 300-byte datagrams a frame (the floor of any bridge with three outputs), one
  decodes each frame and sends the three outputs' datagrams made by this project's codecs (the
  floor of any CPython bridge that speaks these protocols: no estimator, no checks). Their
  CPU is taken over the same window, so the ratio does not move with the machine's state the
  way two separate runs do (7.6 % and 4.8 % for the bridge, minutes apart, on this VM).

``--load`` keeps one core busy in another process while it runs: the output must still follow
the input (a frame late is dropped, not queued).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import tty
from pathlib import Path

from harness import RAW_CALIBRATION, config_toml, machine_line, receivers

from bridge.core.calibration import save_calibration
from bridge.protocols.slipper import encode_samples

HERE = Path(__file__).resolve().parent
SINKS = ("vrchat", "vmt", "vmc")
WARMUP_S = 5.0


def pct(xs: list[float], p: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(p * (len(xs) - 1)))] if xs else float("nan")


def cpu_split_s(pid: int) -> tuple[float, float]:
    """User and sys seconds of ``pid`` so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    tck = os.sysconf("SC_CLK_TCK")
    return int(fields[11]) / tck, int(fields[12]) / tck


def cpu_s(pid: int) -> float:
    """Seconds ``pid`` has run on a CPU so far, all its threads: the scheduler's own count in
    nanoseconds (/proc/PID/task/*/schedstat) where the kernel keeps it, else user + sys in
    clock ticks (10 ms: a floor of 0.4 % over 10 s is 4 ticks, too coarse to divide by)."""
    try:
        return sum(int((t / "schedstat").read_text().split()[0])
                   for t in Path(f"/proc/{pid}/task").iterdir()) / 1e9
    except (OSError, ValueError, IndexError):
        return sum(cpu_split_s(pid))


def thread_cpu_s(pid: int) -> dict[int, float]:
    """Seconds on a CPU of each thread of ``pid`` (the main thread's id is ``pid``)."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out[int(task.name)] = int((task / "schedstat").read_text().split()[0]) / 1e9
        except (OSError, ValueError, IndexError):
            try:
                fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            out[int(task.name)] = ((int(fields[11]) + int(fields[12]))
                                   / os.sysconf("SC_CLK_TCK"))
    return out


def _burn(stop: multiprocessing.synchronize.Event) -> None:  # type: ignore[name-defined]
    x = 0
    while not stop.is_set():
        x = (x * 31 + 7) % 1000003


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rate", type=float, default=100.0, help="device frames per second")
    ap.add_argument("--sinks", default=",".join(SINKS),
                    help="the sinks to turn on, of vrchat,vmt,vmc ('none' for the pipeline alone)")
    ap.add_argument("--load", action="store_true", help="keep one core busy meanwhile")
    ap.add_argument("--profile", metavar="FILE.svg",
                    help="sample the bridge with py-spy (if installed) into a flame graph")
    args = ap.parse_args()
    sinks = [] if args.sinks == "none" else args.sinks.split(",")
    if not set(sinks) <= set(SINKS):
        ap.error(f"--sinks: choose from {','.join(SINKS)} or none")
    print(machine_line())

    master, slave = os.openpty()
    tty.setraw(slave)
    port_path = os.ttyname(slave)
    # the floor's two processes, each on a pty of its own; the second sends to receivers of
    # its own that a thread here drains
    floor_rx = receivers(2 * len(SINKS), timeout_s=0.2)
    floors = {}
    for label, ports, extra in (
            ("reads", [], []),
            ("reads and sends three", [s.getsockname()[1] for s in floor_rx[:3]], []),
            ("decodes, encodes the three outputs and sends them",
             [s.getsockname()[1] for s in floor_rx[3:]], ["--encode"])):
        m, sl = os.openpty()
        tty.setraw(sl)
        cmd = [sys.executable, str(HERE / "bench_wake_floor.py"), "--child", os.ttyname(sl),
               *extra]
        for port in ports:
            cmd += ["--send", str(port)]
        floors[label] = (m, sl, subprocess.Popen(cmd))
    # all three receivers exist; the config turns sinks on
    rx = dict(zip(SINKS, receivers(len(SINKS), timeout_s=0.2), strict=True))
    tmp = Path(tempfile.mkdtemp(prefix="slipper-budget-"))
    save_calibration(RAW_CALIBRATION, tmp / "cal.json")
    (tmp / "config.toml").write_text(config_toml(
        f'url = "{port_path}"\ncalibration = "{tmp / "cal.json"}"',
        {n: rx[n].getsockname()[1] for n in SINKS}, tuple(sinks)))
    arrivals: dict[str, list[float]] = {n: [] for n in SINKS}
    writes: list[float] = []
    stop = threading.Event()

    def receive(name: str) -> None:
        s = rx[name]
        while not stop.is_set():
            try:
                s.recv(65535)
            except TimeoutError:
                continue
            arrivals[name].append(time.perf_counter())

    env = {**os.environ, "SLIPPER_BRIDGE_CONFIG_DIR": str(tmp),
           "SLIPPER_BRIDGE_LOG_DIR": str(tmp / "logs")}
    proc = subprocess.Popen([sys.executable, "-m", "bridge", "run", "--config",
                             str(tmp / "config.toml")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    def discard(s: socket.socket) -> None:
        while not stop.is_set():
            try:
                s.recv(65535)
            except TimeoutError:
                continue

    threads = [threading.Thread(target=receive, args=(n,), daemon=True) for n in SINKS]
    threads += [threading.Thread(target=discard, args=(s,), daemon=True) for s in floor_rx]
    for t in threads:
        t.start()
    burner = None
    burn_stop = multiprocessing.Event()
    if args.load:
        burner = multiprocessing.Process(target=_burn, args=(burn_stop,), daemon=True)
        burner.start()
    period = 1.0 / args.rate
    time.sleep(2.0)                       # the bridge starts and opens the port
    spy = None
    if args.profile:
        fmt = ["--format", "raw"] if args.profile.endswith(".txt") else []
        spy = subprocess.Popen(["py-spy", "record", "--threads", *fmt, "-o", args.profile,
                                "-d", str(int(WARMUP_S + args.seconds)), "-p", str(proc.pid)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    n_total = int((WARMUP_S + args.seconds) * args.rate)
    t_next = time.perf_counter()
    cpu0 = None
    measured_from = None
    for i in range(n_total):
        while (now := time.perf_counter()) < t_next:
            time.sleep(min(0.0005, t_next - now))
        frame = encode_samples(i & 0xFFFF, [100_000 + (i % 7) * 50] * 8)
        os.write(master, frame)
        writes.append(time.perf_counter())
        for m, _sl, _p in floors.values():
            os.write(m, frame)
        t_next += period
        if cpu0 is None and i >= WARMUP_S * args.rate:
            cpu0, measured_from = cpu_s(proc.pid), i
            split0 = cpu_split_s(proc.pid)
            threads0 = thread_cpu_s(proc.pid)
            floor0 = {k: cpu_s(f[2].pid) for k, f in floors.items()}
    cpu1 = cpu_s(proc.pid)
    floor1 = {k: cpu_s(f[2].pid) for k, f in floors.items()}
    split1 = cpu_split_s(proc.pid)
    threads1 = thread_cpu_s(proc.pid)
    if spy is not None:
        spy.wait(30)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    stop.set()
    for t in threads:
        t.join(5)
    if burner is not None:
        burn_stop.set()
        burner.join(5)
    os.close(master)
    os.close(slave)
    for m, sl, p in floors.values():
        os.close(m)
        os.close(sl)
        p.wait(10)
    for s in floor_rx:
        s.close()
    assert measured_from is not None and cpu0 is not None

    w = writes[measured_from:]
    print(f"{args.rate:g} frames/s for {args.seconds:g} s (after {WARMUP_S:g} s of warm-up), "
          f"sinks: {', '.join(sinks) or 'none'}" + (", one core kept busy" if args.load else ""))
    for name in sinks:
        arr = arrivals[name]
        lat, j = [], 0
        for k, t_w in enumerate(w):
            t_end = w[k + 1] if k + 1 < len(w) else t_w + period
            while j < len(arr) and arr[j] < t_w:
                j += 1
            if j < len(arr) and arr[j] < t_end:
                lat.append((arr[j] - t_w) * 1000)
        print(f"  {name:7s} latency median {statistics.median(lat):.2f} ms, p99 "
              f"{pct(lat, 0.99):.2f} ms, max {max(lat):.2f} ms; {len(lat)} of {len(w)} frames "
              f"answered within their period ({len(arr)} datagrams in all)")
    used = cpu1 - cpu0
    print(f"  CPU of the bridge process: {used:.3f} s on a CPU over {args.seconds:g} s = "
          f"{100 * used / args.seconds:.2f} % of one core (user "
          f"{100 * (split1[0] - split0[0]) / args.seconds:.2f} %, sys "
          f"{100 * (split1[1] - split0[1]) / args.seconds:.2f} %)")
    per_thread = sorted(((threads1[k] - threads0.get(k, 0.0), k) for k in threads1), reverse=True)
    print("  by thread: " + ", ".join(
        f"{'main' if k == proc.pid else 'thread'} {100 * c / args.seconds:.2f} %"
        for c, k in per_thread if c > 0))
    floor = {k: 100 * (floor1[k] - floor0[k]) / args.seconds for k in floors}
    for k, v in floor.items():
        print(f"  the wake floor beside it, a process that {k}: {v:.2f} % of one core, "
              f"{v * 1e4 / args.rate:.0f} us a frame")
    bare = floor["reads"]
    share = 100 * used / args.seconds
    if bare > 0:
        edge = floor["decodes, encodes the three outputs and sends them"]
        print(f"  the bridge over the floor: {share / bare:.1f} times (issue 33's target: 3); "
              f"the protocols alone, over the floor: {edge / bare:.1f} times; the bridge "
              f"over the protocols alone: {share / edge:.1f} times")
    else:
        print("  the floor used no measurable CPU")
    summary = [line for line in out.splitlines() if line.startswith("stopped after")]
    print(f"  bridge: {summary[-1] if summary else err.strip()[-300:]}")
    print(f"  frames written: {len(writes)}")
    return 0 if proc.returncode == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark (not a test): what the dashboard costs the tick, and how live its stream is.

    python benchmarks/bench_dashboard.py [--seconds 5]

A real service runs sim://tour (paced, 100 frames/s) with the dashboard on a free port. It
measures:
- the observer's cost per published snapshot (building it and encoding the JSON), with
  perf_counter_ns inside the tick thread;
- the snapshot's size;
- over /api/stream on loopback HTTP, the events per second a client receives, and the latency
  from the tick that published a snapshot to the client reading it (same clock: the client runs
  in this process).
"""

from __future__ import annotations

import argparse
import http.client
import json
import statistics
import threading
import time
from pathlib import Path
from tempfile import TemporaryDirectory

from bridge.config import defaults, with_overrides
from bridge.runtime.app import build_session
from bridge.ui.dashboard import Dashboard


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    args = ap.parse_args()
    cfg = with_overrides(defaults(), source={"url": "sim://tour?loop=1"},
                         vrchat={"enabled": False}, oscquery={"enabled": False},
                         poses={"openvr": "off", "vrchat": False})
    session = build_session(cfg)       # no terminal status line: the ui adds that one
    with TemporaryDirectory() as tmp:
        dash = Dashboard(session.service, cfg, Path(tmp) / "config.toml", None, 0).start()
        costs: list[int] = []
        observe = dash.feed.observe

        def timed(service: object) -> None:
            seq = dash.feed.latest()[0]
            t0 = time.perf_counter_ns()
            observe(service)                       # type: ignore[arg-type]
            if dash.feed.latest()[0] != seq:       # it published
                costs.append(time.perf_counter_ns() - t0)
        obs = session.service.observers
        obs[obs.index(observe)] = timed
        thread = threading.Thread(target=session.run)
        thread.start()
        time.sleep(1.0)                            # past the standing baseline
        conn = http.client.HTTPConnection("127.0.0.1", dash.port, timeout=10)
        conn.request("GET", "/api/stream")
        r = conn.getresponse()
        lat, sizes, n = [], [], 0
        t_end = time.monotonic() + args.seconds
        while time.monotonic() < t_end:
            line = r.fp.readline()
            if line.startswith(b"data: "):
                got = time.monotonic()
                snap = json.loads(line[6:])
                lat.append((got - snap["t"]) * 1e3)
                sizes.append(len(line) - 8)
                n += 1
        conn.close()
        session.service.stop()
        thread.join(10)
        dash.close()
    costs_us = sorted(c / 1e3 for c in costs)
    lat.sort()
    print(f"dashboard, {args.seconds:g} s of sim://tour at 100 frames/s")
    print(f"  snapshot in the tick: median {statistics.median(costs_us):.0f} us, "
          f"p99 {costs_us[int(0.99 * (len(costs_us) - 1))]:.0f} us ({len(costs_us)} published)")
    print(f"  snapshot size: median {statistics.median(sizes):.0f} bytes")
    print(f"  stream: {n / args.seconds:.1f} events/s; tick -> client latency median "
          f"{statistics.median(lat):.1f} ms, p99 {lat[int(0.99 * (len(lat) - 1))]:.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

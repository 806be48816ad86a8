"""Benchmark (not a test): estimator cost per frame and offline replay throughput.

    python benchmarks/bench_estimator.py [--frames N] [--gaitpdb DIR]

Prints median and p99 of one ``step()`` in microseconds per mode, measured frame by frame with
perf_counter_ns over simulated walking, and the end-to-end throughput of ``replay_file``
(CSV in -> estimator -> CSV out) in frames per second.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from harness import machine_line

from bridge.core.calibration import Calibration
from bridge.estimator import MODES, create_estimator
from bridge.offline.replay import replay_file
from bridge.sources.sim import SimSource


def sim_rows(scenario: str, seconds: float) -> list[tuple[float, tuple[float, ...]]]:
    src = SimSource(scenario, seconds=seconds, paced=False)
    rows = []
    while (f := src.read()) is not None:
        rows.append((f.t_s, f.values))
    return rows


def bench_step(rows: list[tuple[float, tuple[float, ...]]], repeats: int,
               mode: str = "paper") -> list[float]:
    cal = Calibration.from_standing([8.75] * 8)
    samples = []
    clock = time.perf_counter_ns
    for _ in range(repeats):
        est = create_estimator(cal, mode)
        for t, loads in rows:
            t0 = clock()
            est.step(loads, t)
            samples.append((clock() - t0) / 1000.0)
    return samples


def write_csv(rows, path: Path) -> None:
    with path.open("w") as f:
        f.write("t,L0,L1,L2,L3,L4,L5,L6,L7\n")
        for t, loads in rows:
            f.write(f"{t:.4f}," + ",".join(f"{v:.4f}" for v in loads) + "\n")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0,
                    help="seconds of simulated walking per run (100 Hz)")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    print(machine_line())
    rows = sim_rows("walk_forward", args.seconds)
    for mode in MODES:
        samples = bench_step(rows, args.repeats, mode)
        samples.sort()
        p99 = samples[int(0.99 * (len(samples) - 1))]
        print(f"estimator step ({mode} mode): median {statistics.median(samples):.1f} us, "
              f"p99 {p99:.1f} us over {len(samples)} frames")

    with tempfile.TemporaryDirectory() as d:
        src, out = Path(d) / "in.csv", Path(d) / "out.csv"
        tour = sim_rows("tour", None)  # type: ignore[arg-type]
        write_csv(tour, src)
        best = None
        for _ in range(3):
            s = replay_file(src, out)
            best = s if best is None or s.frames_per_s > best.frames_per_s else best
        assert best is not None
        print(f"replay throughput (CSV in -> estimate -> CSV out): {best.frames_per_s:,.0f} "
              f"frames/s ({best.rows} frames, best of 3)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Report (not a test): how the paper's estimator moves on the simulated scenarios.

    python studies/sim_report.py [--seconds 10]

Per scenario: where the right foot lands stride after stride, the heading change per stride,
the walking speed, and the largest jump of a foot, the waist and the waist yaw in one frame.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys

from bridge.offline.replay import estimate_rows
from bridge.sources.sim import SimSource


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    for scenario in ("walk_forward", "walk_right", "turn_right"):
        src = SimSource(scenario, seconds=args.seconds, paced=False)
        rows = []
        while (f := src.read()) is not None:
            rows.append((f.t_s, f.values))
        frames = list(estimate_rows(rows))
        lands = [(b.rfoot.position, b.heading_deg) for a, b in itertools.pairwise(frames)
                 if b.contact_r and not a.contact_r]
        stride = [math.dist(a[0], b[0]) for a, b in itertools.pairwise(lands)]
        turn = [b[1] - a[1] for a, b in itertools.pairwise(lands)]
        pairs = list(itertools.pairwise(frames))
        foot_jump = max(math.dist(a.rfoot.position, b.rfoot.position) for a, b in pairs)
        waist_jump = max(math.dist(a.waist.position, b.waist.position) for a, b in pairs)
        yaw_jump = max(abs(a.waist_yaw_deg - b.waist_yaw_deg) for a, b in pairs)
        walk = [f for f in frames if f.t_s > 2.5]
        speed = math.dist(walk[-1].travel.position, walk[0].travel.position) / (
            walk[-1].t_s - walk[0].t_s)
        print(f"{scenario:13s} stride {min(stride):.2f}-{max(stride):.2f} m, heading per stride "
              f"{min(turn):+.1f}..{max(turn):+.1f} deg, speed {speed:.2f} m/s; largest jump in "
              f"one frame: foot {foot_jump:.2f} m, waist {waist_jump:.2f} m, waist yaw "
              f"{yaw_jump:.1f} deg")
    return 0


if __name__ == "__main__":
    sys.exit(main())

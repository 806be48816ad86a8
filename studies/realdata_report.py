"""Report (not a test): the estimator on real walking, PhysioNet gaitpdb records in ../shared.

    python studies/realdata_report.py [--gaitpdb DIR] [--mode paper]

For each record: contact agreement with the record's own foot totals (> 5 % of body weight),
step counts (ours / reference), median heel-strike lag, and heading drift in degrees per minute
(the records are straight walking, so ideally ~0).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from bridge.estimator import DEFAULT_MODE, MODES
from bridge.offline.evaluation import REFERENCE_FRACTION, onsets
from bridge.offline.gaitpdb import RATE_HZ, load_record
from bridge.offline.replay import estimate_rows

DEFAULT_DIR = Path(__file__).resolve().parents[2] / "shared" / "data" / "gaitpdb"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gaitpdb", type=Path, default=DEFAULT_DIR)
    ap.add_argument("--mode", choices=MODES, default=DEFAULT_MODE)
    args = ap.parse_args()
    records = sorted(args.gaitpdb.glob("*_??.txt"))
    if not records:
        print(f"no gaitpdb records in {args.gaitpdb}", file=sys.stderr)
        return 2
    print(f"mode {args.mode}; reference contact = foot total > {REFERENCE_FRACTION:.0%} of body "
          "weight")
    print(f"{'record':10s} {'agree R':>8s} {'agree L':>8s} {'steps R':>9s} {'steps L':>9s} "
          f"{'lag ms':>7s} {'drift deg/min':>14s}")
    for path in records:
        rec = load_record(path)
        frames = list(estimate_rows(rec.rows(),
                                    mode=args.mode))
        cells = []
        lags = []
        for foot, total in (("r", rec.total_right_kg), ("l", rec.total_left_kg)):
            ours = np.array([getattr(f, f"contact_{foot}") for f in frames])
            ref = total > REFERENCE_FRACTION * rec.mass_kg
            o, r = onsets(ours), onsets(ref)
            cells.append((float(np.mean(ours == ref)), len(o), len(r)))
            for i in r:
                j = np.searchsorted(o, i)
                if j < len(o):
                    lags.append((o[j] - i) / RATE_HZ * 1000.0)
        heading = np.array([f.heading_deg for f in frames])
        minutes = (rec.t_s[-1] - rec.t_s[0]) / 60.0
        drift = (heading[-1] - heading[0]) / minutes
        print(f"{rec.name:10s} {cells[0][0]:8.3f} {cells[1][0]:8.3f} "
              f"{cells[0][1]:4d}/{cells[0][2]:<4d} {cells[1][1]:4d}/{cells[1][2]:<4d} "
              f"{np.median(lags):7.0f} {drift:+14.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

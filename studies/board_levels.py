"""Study (not a test): the balance board's two levels, fitted on the tune fold of the real walks
read through a board, and what they give on the report fold (issue 34, part 3).

    python studies/board_levels.py [--data ../shared/data] [--warps 0,0.5,1]

Each gaitpdb record's feet (the foot model, as the slippers read them) are put on a board
(core/plate.py: the user's feet at 0.55 of the cells' half span, the plate passing ``warp`` of
the load beyond its centre) and replayed as ``evaluate``'s held-out rows are: its first 20 s
are its walk calibration (``calibrate``'s learner), the rest is measured.

- **The twist level** (``BOARD_TWIST_ON``): for levels 0.02-0.10 in steps of 0.01, the tune
  fold's worst false turn (deg/min; a straight walk turns nothing on purpose). The board's
  level is the smallest at which no tune walk turned, and 0.01 of margin.
- **The sideways level** (``BOARD_SIDE_ON``): the rule the slippers' ``side_on`` was fitted
  with, the largest 90th percentile of |u| (the body's centre of pressure over a stride, in a
  foot's side units) over the tune walks.
- Then, with the levels shipped, on each fold and each warp: the worst false turn, the worst
  sideways travel (m/min) and the walk it came from.

docs/algorithm.md ("On a balance board") quotes the figures.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge.core.plate import USER_STANCE, Plate
from bridge.estimator.improved_params import BOARD_SIDE_ON, BOARD_TWIST_ON, ImprovedParams
from bridge.offline.evaluation.board import real_walk
from bridge.offline.evaluation.folds import TUNE, records, shared_data


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("--warps", default="0,0.5,1")
    args = ap.parse_args()
    data = args.data or shared_data()
    folds = records(data)
    if not folds[TUNE]:
        print(f"no gaitpdb records under {data}", file=sys.stderr)
        return 2
    plate = Plate(USER_STANCE, 0.5)
    print("twist level on the tune fold (warp 0.5): worst false turn, deg/min")
    for level in np.arange(0.02, 0.105, 0.01):
        imp = ImprovedParams(twist_on=float(level), twist_off=float(level) * 0.7)
        worst = max(abs(real_walk(p, plate, imp)[0]) for p in folds[TUNE])
        print(f"  {level:.2f}: {worst:7.1f}", flush=True)
    p90 = {p.stem: float(np.percentile(np.abs(real_walk(p, plate, ImprovedParams())[2]), 90))
           for p in folds[TUNE]}
    top = max(p90, key=p90.__getitem__)
    print(f"sideways: the largest 90th percentile of |u| on the tune fold: {p90[top]:.3f} "
          f"({top}); shipped {BOARD_SIDE_ON}, twist {BOARD_TWIST_ON}")
    print("with the shipped levels: worst false turn deg/min, worst sideways m/min (walk)")
    for warp in (float(w) for w in args.warps.split(",")):
        for fold, paths in folds.items():
            got = {p.stem: real_walk(p, Plate(USER_STANCE, warp), ImprovedParams())[:2]
                   for p in paths}
            turn = max(abs(v[0]) for v in got.values())
            walk = max(got, key=lambda k: got[k][1])
            print(f"  warp {warp:.1f} {fold:7s} {turn:6.1f} deg/min  {got[walk][1]:6.2f} m/min "
                  f"({walk}), {len(paths)} walks", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

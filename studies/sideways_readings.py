"""Study (not a test): the feet's load share as a reading of a sideways lean (issue 16,
measured and not adopted).

    python studies/sideways_readings.py [--data ../shared/data] [--feet-apart 2.5]

A body leaning sideways puts its centre of pressure under its centre of mass. Standing or
stepping, that centre of pressure moves two ways: within each foot (what the improved mode
reads, both pairs of both feet) and between the feet, as the share of the load each carries.
Over a stride the load-weighted mean of the two is where the centre of mass sat. So a walk
whose pressure sits sideways within both feet while the other foot carries more (the real
walks' worst sideways travellers are Parkinson's walks with such a shift) might not be leaning
at all.

For each gaitpdb record of both folds, stride by stride (left touch-down to left touch-down,
a foot down above 10 % of the body weight), relative to the record's first 2 s (its baseline,
as ``evaluate`` replays it):
- *within*: the load-weighted sideways centre of pressure within the feet, in half-foot units;
- *share*: (right - left) / (right + left) of the stride's load;
- *body*: within + ``--feet-apart`` * share, where ``--feet-apart`` is half the distance
  between the feet's centres in half-foot units (the data set's sensor map: 500 / 200).
Printed: each record's mean of each, and the worst |mean| per fold. docs/algorithm.md
("Stepping and the waist") quotes the figures.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge.offline.evaluation.folds import records, shared_data
from bridge.offline.gaitpdb import load_record

BASELINE_S = 2.0
DOWN_FRACTION = 0.1


def _sideways(c: np.ndarray) -> np.ndarray:
    """Each row's sideways load moment (tr + hr - hl - tl), kg: / total = half-foot units."""
    return c[:, 0] + c[:, 1] - c[:, 2] - c[:, 3]


def strides(path: Path, feet_apart: float) -> np.ndarray:
    """(within, share, body) per stride, relative to the record's first 2 s."""
    rec = load_record(path)
    right, left = rec.loads_kg[:, 0:4], rec.loads_kg[:, 4:8]
    tr, tl = right.sum(axis=1), left.sum(axis=1)
    b = rec.t_s < rec.t_s[0] + BASELINE_S
    base_within = (_sideways(right[b]).sum() + _sideways(left[b]).sum()) / (tr[b] + tl[b]).sum()
    base_share = (tr[b].sum() - tl[b].sum()) / (tr[b] + tl[b]).sum()
    down = tl > DOWN_FRACTION * rec.mass_kg
    lands = np.flatnonzero(down[1:] & ~down[:-1]) + 1
    out = []
    for a, z in itertools.pairwise(lands):
        total = (tr[a:z] + tl[a:z]).sum()
        within = (_sideways(right[a:z]).sum() + _sideways(left[a:z]).sum()) / total
        share = (tr[a:z].sum() - tl[a:z].sum()) / total
        w, s = within - base_within, share - base_share
        out.append((w, s, w + feet_apart * s))
    return np.array(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=shared_data())
    ap.add_argument("--feet-apart", type=float, default=2.5)
    args = ap.parse_args()
    for fold, paths in records(args.data).items():
        worst = np.zeros(3)
        for p in paths:
            m = strides(p, args.feet_apart).mean(axis=0)
            worst = np.maximum(worst, np.abs(m))
            print(f"{fold:6s} {p.stem}: mean within {m[0]:+.3f}, share {m[1]:+.3f}, "
                  f"body {m[2]:+.3f}")
        print(f"{fold}: worst |mean| within {worst[0]:.3f}, share {worst[1]:.3f}, "
              f"body {worst[2]:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Study (not a test): what the real walks' cells say pair by pair, stance by stance.

    python studies/pair_readings.py [--data ../shared/data]

For each gaitpdb record of both folds and each foot: the stances (total above 10 % of the body
weight), each stance's x_toe and x_heel as ratios of summed loads, and relative to the record's
own mean stance:
- the diagonal (x_toe - x_heel) / 4 per stance (what eq. 12 reads): its spread from stance to
  stance;
- the pair twist minmod(x_toe, -x_heel) / 2 per stance (what the improved mode reads): its
  spread and its largest value.
docs/algorithm.md quotes the worst of each.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge.estimator.stance import minmod
from bridge.offline.evaluation.folds import records, shared_data
from bridge.offline.gaitpdb import load_record


def stances(loads: np.ndarray, mass_kg: float, foot: int) -> np.ndarray:
    c = loads[:, 4 * foot:4 * foot + 4]
    tr, hr, hl, tl = c.T
    down = c.sum(axis=1) > 0.1 * mass_kg
    edges = np.flatnonzero(np.diff(down.astype(int)))
    out = []
    for a, b in itertools.pairwise(edges):
        s = slice(a + 1, b + 1)
        if down[a + 1] and 20 < b - a < 200:
            out.append(((tr[s] - tl[s]).sum() / (tr[s] + tl[s]).sum(),
                        (hr[s] - hl[s]).sum() / (hr[s] + hl[s]).sum()))
    return np.array(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=shared_data())
    args = ap.parse_args()
    worst = {"diag_sd": 0.0, "twist_sd": 0.0, "twist_max": 0.0}
    for fold, paths in records(args.data).items():
        for p in paths:
            rec = load_record(p)
            line = []
            for foot, name in ((0, "right"), (1, "left")):
                st = stances(rec.loads_kg, rec.mass_kg, foot)
                rel = st - st.mean(axis=0)
                diag = (rel[:, 0] - rel[:, 1]) / 4.0
                twist = np.array([minmod(t, -h) / 2.0 for t, h in rel])
                worst["diag_sd"] = max(worst["diag_sd"], float(diag.std()))
                worst["twist_sd"] = max(worst["twist_sd"], float(twist.std()))
                worst["twist_max"] = max(worst["twist_max"], float(np.abs(twist).max()))
                line.append(f"{name} {len(st)} stances: diagonal sd {diag.std():.4f}, pair "
                            f"twist sd {twist.std():.4f} max {np.abs(twist).max():.4f}")
            print(f"{fold:6s} {p.stem}: " + "; ".join(line))
    print(f"worst: diagonal sd {worst['diag_sd']:.4f}, pair twist sd {worst['twist_sd']:.4f}, "
          f"pair twist max {worst['twist_max']:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

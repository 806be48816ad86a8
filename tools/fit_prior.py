"""Fit the improved estimator's population prior on the *tune* fold of the real records.

    python tools/fit_prior.py [--data ../shared/data] [--out bridge/estimator/prior.json]

Each record of the tune fold (bridge/evaluation/folds.py) is replayed the way ``replay`` does
without a calibration (the first 2 s as the standing baseline), with turning and sideways
travel switched off, and the estimator's own readings are collected while the walker steps:

- ``twist_on``: the largest, over the records, of the 99.5th percentile of the cross-foot pair
  twist (what a turn is decided on), rounded up to 0.001. Straight walking crosses it for
  less than 0.5 % of its frames on every tune record;
- ``twist_off``: 0.7 of ``twist_on``, so a turn ends as soon as the reading falls back a third
  below its start (with the records' own floor instead, about 0.003, JuCo04_01 turned
  8 deg/min where it now turns 3.8: the brief crossings of straight walks ran on);
- ``change_on``: the turn from a *change* of the cross-foot pair twist from each foot's recent
  stances, with the reading against the neutral switched off: the smallest level (in steps of
  0.001 from 0.003) at which no tune record turns by more than half the drift target
  (2.5 deg/min of 5), so that the two readings together stay inside it; ``change_off`` 0.7 of
  it, as for ``twist_off``. (Straight walks change from stance to stance far less than they sit
  off a neutral learned from a few steps: the change's 99.5th percentile is at most 0.0035
  where the reading's is 0.016, but a change, once latched, runs on, so the level is set on
  the turning it causes, not on how often it is crossed);
- ``side_on``: the largest 90th percentile of the sideways lean both feet agree on, rounded up
  to 0.01 (the real walks' sideways balance wanders far more from stance to stance than a
  user stepping in place does); ``side_off`` half of it.

The records of the report fold are never read. The result is written atomically, with the
names of the records it came from and each record's figures.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge.core.atomic import atomic_open
from bridge.estimator.improved import ImprovedEstimator
from bridge.estimator.improved_params import ImprovedParams
from bridge.offline.evaluation.folds import TUNE, records, shared_data
from bridge.offline.replay import estimate_rows

OUT = Path(__file__).resolve().parents[1] / "bridge" / "estimator" / "prior.json"
# turning and sideways travel off: what straight walking reads, not what a turn did to it
QUIET = ImprovedParams(twist_on=9.0, twist_off=8.0, side_on=9.0, side_off=8.0,
                       change_on=9.0, change_off=8.0)
CHANGE_LEVELS = tuple(round(0.003 + 0.001 * k, 3) for k in range(8))   # 0.003 .. 0.010
DRIFT_BUDGET = 2.5      # deg/min: half the held-out target, the other half the reading's


def readings(rows: list) -> tuple[np.ndarray, np.ndarray]:
    """|cross-foot twist| and |sideways lean| of every stepping frame of one record."""
    twist, side = [], []

    made: list[ImprovedEstimator] = []

    def factory(cal, params):  # type: ignore[no-untyped-def]
        made.append(ImprovedEstimator(cal, params, QUIET))
        return made[-1]

    for _rig in estimate_rows(rows, factory=factory):
        seen = made[0].observe()       # the estimator's supported hook (estimator/base.py)
        if not seen["standing"]:
            twist.append(abs(seen["twist"]))
            side.append(abs(seen["lean"][0]))
    return np.array(twist), np.array(side)


def change_drift(rows: list, level: float) -> float:
    """deg/min one record turns with only the change reading, at ``level``."""
    from bridge.offline.evaluation.heldout import max_turn_deg

    p = ImprovedParams(twist_on=9.0, twist_off=8.0, change_on=level,
                       change_off=round(0.7 * level, 6))
    fr = list(estimate_rows(rows, factory=lambda cal, params: ImprovedEstimator(cal, params, p)))
    return max_turn_deg(fr, fr[0].t_s) / ((fr[-1].t_s - fr[0].t_s) / 60.0)


def up(x: float, step: float) -> float:
    return round(math.ceil(x / step - 1e-9) * step, 6)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=shared_data())
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    paths = records(args.data)[TUNE]
    if not paths:
        raise SystemExit(f"no tune-fold records under {args.data}")
    from bridge.offline.gaitpdb import load_record

    tune_rows = {p.stem: load_record(p).rows() for p in paths}
    per = {}
    for p in paths:
        tw, sd = readings(tune_rows[p.stem])
        per[p.stem] = {"twist_p95": float(np.percentile(tw, 95)),
                       "twist_p99_5": float(np.percentile(tw, 99.5)),
                       "twist_max": float(tw.max()), "side_p90": float(np.percentile(sd, 90))}
        print(f"{p.stem}: twist p95 {per[p.stem]['twist_p95']:.4f} p99.5 "
              f"{per[p.stem]['twist_p99_5']:.4f} max {per[p.stem]['twist_max']:.4f}, "
              f"sideways p90 {per[p.stem]['side_p90']:.3f}")
    on = up(max(r["twist_p99_5"] for r in per.values()), 0.001)
    change = CHANGE_LEVELS[-1]
    for level in CHANGE_LEVELS:
        drifts = {k: change_drift(rows, level) for k, rows in tune_rows.items()}
        worst = max(drifts, key=drifts.__getitem__)
        print(f"change level {level:.3f}: worst drift {drifts[worst]:.2f} deg/min ({worst})")
        if drifts[worst] <= DRIFT_BUDGET:
            change = level
            for k, v in drifts.items():
                per[k]["change_drift"] = v
            break
    side = up(max(r["side_p90"] for r in per.values()), 0.01)
    doc = {"about": "population prior of the improved estimator: fitted by tools/fit_prior.py "
                    "on the tune fold of PhysioNet gaitpdb (ODC-By 1.0, see docs/algorithm.md)",
           "twist_on": on, "twist_off": round(0.7 * on, 3),
           "side_on": side, "side_off": round(side / 2.0, 6),
           "change_on": change, "change_off": round(0.7 * change, 6),
           "fitted_on": sorted(per),
           "records": {k: {m: round(v, 5) for m, v in r.items()} for k, r in sorted(per.items())}}
    with atomic_open(args.out) as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print(f"{args.out}: twist on {doc['twist_on']} off {doc['twist_off']}, change on "
          f"{doc['change_on']} off {doc['change_off']}, sideways on "
          f"{doc['side_on']} off {doc['side_off']}, from {len(per)} records")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

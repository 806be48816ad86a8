"""Study (not a test): the held-out twist rows for users who ran ``calibrate --walk``.

    python studies/walk_calibrated_twists.py [--users 12] [--first-user 1]

``slipper-bridge evaluate`` runs the second load generator's population with no calibration
file, as a user who never calibrated. Here each user first steps in place 12 s, straight, and
the improved estimator learns from it as ``calibrate --walk`` does (``walk_calibration=True``,
then ``gait_profile()``); the same user's twists are then estimated with that calibration:
the first 10 deg of a twist while stepping and of a twist from the first step, and the turn
from 1 s after each is let go. docs/performance.md quotes the worst case.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge.estimator.improved import ImprovedEstimator
from bridge.offline.evaluation.heldout import (
    LET_GO_SETTLE_S,
    STAND_S,
    TWIST_S,
    max_turn_deg,
    user_cases,
)
from bridge.offline.evaluation.suite import turn_first_s
from bridge.offline.loadgen import Act, LoadGenerator
from bridge.offline.replay import estimate_rows


def one(seed: int) -> tuple[int, float, float, float]:
    case = user_cases(seed)
    user, sign = case.user, math.copysign(1.0, case.twist)
    walk = LoadGenerator(user).run([Act(STAND_S), Act(12.0, True), Act(1.5)])
    made: list[ImprovedEstimator] = []

    def factory(cal, params):  # type: ignore[no-untyped-def]
        made.append(ImprovedEstimator(cal, params, walk_calibration=True))
        return made[-1]

    list(estimate_rows(walk, factory=factory))
    cal = dataclasses.replace(made[0].calibration, gait=made[0].gait_profile())
    stepping = LoadGenerator(user).run(case.runs["twist"][0])
    start = LoadGenerator(user).run(case.runs["twist from start"][0])
    f1 = list(estimate_rows(stepping, calibration=cal, mode="improved"))
    f2 = list(estimate_rows(start, calibration=cal, mode="improved"))
    first = turn_first_s(f1, STAND_S + 2.0, sign)
    from_start = turn_first_s(f2, STAND_S, sign)
    let_go = max(max_turn_deg(f1, STAND_S + 2.0 + TWIST_S + LET_GO_SETTLE_S),
                 max_turn_deg(f2, STAND_S + TWIST_S + LET_GO_SETTLE_S))
    return (seed, math.inf if first is None else first,
            math.inf if from_start is None else from_start, let_go)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--users", type=int, default=12)
    ap.add_argument("--first-user", type=int, default=1)
    a = ap.parse_args()
    seeds = range(a.first_user, a.first_user + a.users)
    with Pool(2) as pool:
        rows = pool.map(one, seeds)
    for seed, first, start, let_go in rows:
        print(f"user {seed:3d}: twist while stepping {first:5.2f} s, from the first step "
              f"{start:5.2f} s, after the let-go {let_go:4.1f} deg")
    print(f"worst: twist while stepping {max(r[1] for r in rows):.2f} s, from the first step "
          f"{max(r[2] for r in rows):.2f} s, after the let-go {max(r[3] for r in rows):.1f} deg")


if __name__ == "__main__":
    main()

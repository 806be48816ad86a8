"""Benchmark (not a test): three readings of a twist that issue 16 measured and did not adopt.

    python benchmarks/twist_readings.py [--data ../shared/data] [--users 40] [--hold 1.0]

1. **The support foot alone.** In single support, the change of the support foot's pair twist
   (both its pairs agreeing) from its recent whole stances, as the improved mode reads it
   (``ImprovedEstimator._readings`` against ``_Foot.recent``), outside any turn:
   - on the real walks of both folds (no twist there): the 99.5th percentile and the largest;
   - on the second load generator's users twisting while stepping: the largest in the first
     second of the twist, signed the way of the twist.
   The population's users and cases are ``evaluate``'s (``heldout.user_cases``).
2. **The standing reading at the first lift-off.** The pair twist both feet agree on, from the
   loads of the last ``--window`` s before the first foot lifts, against the 0.4-0.6 s before
   (load-weighted, like a stance's reading), for the population's cases without a twist and
   for the same users with a twist from the first step on.

3. **The turn reading held.** The cross-foot pair twist the improved mode turns on
   (``twist_reading``), held with one sign for ``--hold`` s: the largest level so held on the
   real walks and on the population's cases without a twist, and when the twists from the
   first step on are first held above the largest of those.

A reading can start a turn only where the cases without a twist stay below what the twists
show. docs/algorithm.md ("Turning", what it costs) quotes the figures.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge.estimator.improved import ImprovedEstimator
from bridge.estimator.stance import minmod, pair_twist
from bridge.offline.evaluation.folds import records, shared_data
from bridge.offline.evaluation.heldout import CONTACT_FRACTION, STAND_S, user_cases
from bridge.offline.gaitpdb import load_record
from bridge.offline.loadgen import LoadGenerator
from bridge.offline.replay import estimate_rows

Rows = list[tuple[float, list[float]]]


def readings(rows: Rows, t_from: float = -math.inf, t_to: float = math.inf
             ) -> tuple[list[float], np.ndarray, np.ndarray]:
    """One pass of the improved mode over ``rows``: the support foot's change from its recent
    stances (every single-support frame from ``t_from`` to ``t_to``, outside a turn), and
    (t, the cross-foot pair twist the mode turns on) every frame."""
    made: list[ImprovedEstimator] = []

    def factory(cal, params):  # type: ignore[no-untyped-def]
        made.append(ImprovedEstimator(cal, params))
        return made[-1]

    changes, t, twist = [], [], []
    for (row_t, _), fr in zip(rows, estimate_rows(rows, factory=factory), strict=True):
        e = made[0]
        t.append(fr.t_s)
        twist.append(e.twist_reading)
        if fr.phase not in ("right", "left") or not t_from <= row_t <= t_to or e._turning:
            continue
        key = "r" if fr.phase == "right" else "l"
        f = e._feet[key]
        if f.recent is None:
            continue
        m = e._readings()[0 if key == "r" else 1]
        ref = f.rel(f.recent)
        changes.append(pair_twist(m[0] - ref[0], m[1] - ref[1]))
    return changes, np.array(t), np.array(twist)


def _ratios(cells: Sequence[Sequence[float]]) -> tuple[float, float]:
    a = np.asarray(cells)
    tr, hr, hl, tl = a.T
    return float((tr - tl).sum() / (tr + tl).sum()), float((hr - hl).sum() / (hr + hl).sum())


def liftoff_twist(rows: Rows, mass_kg: float, window_s: float) -> float:
    """The standing pair twist both feet agree on at the first lift-off (see the docstring)."""
    lift = next(i for i, (t, v) in enumerate(rows)
                if t >= STAND_S and min(sum(v[0:4]), sum(v[4:8])) < CONTACT_FRACTION * mass_kg)
    w, r0, r1 = round(window_s * 100), 40, 60
    feet = []
    for k in (0, 4):
        now = _ratios([v[k:k + 4] for _, v in rows[lift - w:lift]])
        ref = _ratios([v[k:k + 4] for _, v in rows[lift - r1:lift - r0]])
        feet.append(pair_twist(now[0] - ref[0], now[1] - ref[1]))
    return minmod(feet[0], feet[1])


def held(t: np.ndarray, e: np.ndarray, hold_s: float) -> np.ndarray:
    """At each frame, the level ``e`` has stayed past with one sign for the last ``hold_s``
    (signed; 0 where its sign changed or it was 0 within that time)."""
    out = np.zeros_like(e)
    j = 0
    for i in range(len(e)):
        while t[i] - t[j] > hold_s:
            j += 1
        seg = e[j:i + 1]
        if seg.min() > 0.0:
            out[i] = seg.min()
        elif seg.max() < 0.0:
            out[i] = seg.max()
    return out


def _population_user(args: tuple[int, float, float]
                     ) -> tuple[int, float, float, float, float, tuple[np.ndarray, np.ndarray]]:
    seed, window_s, hold_s = args
    case = user_cases(seed)
    sign = math.copysign(1.0, case.twist)
    quiet = quiet_held = 0.0
    for name, (script, dist) in case.runs.items():
        rows = LoadGenerator(case.user, dist).run(script)
        if name == "twist":
            first, _, _ = readings(rows, STAND_S + 2.0, STAND_S + 3.0)
            one_foot = max((sign * c for c in first), default=0.0)
        elif name == "twist from start":
            at_lift = sign * liftoff_twist(rows, case.user.mass_kg, window_s)
            _, t, e = readings(rows)
            from_start = (t - STAND_S, sign * held(t, e, hold_s))
        else:
            quiet = max(quiet, abs(liftoff_twist(rows, case.user.mass_kg, window_s)))
            _, t, e = readings(rows)
            quiet_held = max(quiet_held, float(np.abs(held(t, e, hold_s)[t > STAND_S]).max()))
    return seed, one_foot, at_lift, quiet, quiet_held, from_start


def _real(args: tuple[Path, float]) -> tuple[str, float, float, float]:
    path, hold_s = args
    rows = load_record(path).rows()
    changes, t, e = readings(rows)
    v = np.abs(changes)
    return path.stem, float(np.percentile(v, 99.5)), float(v.max()), float(
        np.abs(held(t, e, hold_s)).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=None, help="../shared/data by default")
    ap.add_argument("--users", type=int, default=40)
    ap.add_argument("--window", type=float, default=0.1, help="seconds before the lift-off")
    ap.add_argument("--hold", type=float, default=1.0, help="seconds the turn reading is held")
    a = ap.parse_args()
    folds = records(a.data or shared_data())
    real_held: dict[str, tuple[str, float]] = {}
    with Pool(2) as pool:
        print("1. the support foot alone: its change from its recent stances, no twist")
        for fold, paths in folds.items():
            got = pool.map(_real, [(p, a.hold) for p in paths])
            for name, p995, top, _ in got:
                print(f"  {fold:6s} {name}: 99.5th percentile {p995:.4f}, largest {top:.4f}")
            if got:
                worst = max(got, key=lambda g: g[1])
                print(f"  {fold}: worst 99.5th percentile {worst[1]:.4f} ({worst[0]})")
                top_held = max(got, key=lambda g: g[3])
                real_held[fold] = (top_held[0], top_held[3])
        pop = pool.map(_population_user,
                       [(s, a.window, a.hold) for s in range(1, a.users + 1)])
    print("   the population twisting while stepping, first second, the way of the twist:")
    print("   " + " ".join(f"{p[0]}:{p[1]:.4f}" for p in pop))
    print(f"2. the standing reading at the first lift-off ({a.window:g} s window)")
    quiet = max(p[3] for p in pop)
    weakest = sorted((p[2], p[0]) for p in pop)[:8]
    print(f"   cases without a twist: largest {quiet:.4f}")
    print("   twists from the first step, weakest 8: "
          + " ".join(f"{t:+.4f} (seed {s})" for t, s in weakest))
    print(f"3. the turn reading held with one sign for {a.hold:g} s")
    for fold, (name, v) in real_held.items():
        print(f"   real walks, {fold}: largest {v:.4f} ({name})")
    quiet_held = max(pop, key=lambda p: p[4])
    level = max([quiet_held[4]] + [v for _, v in real_held.values()])
    print(f"   population without a twist: largest {quiet_held[4]:.4f} (seed {quiet_held[0]})")
    firsts = []
    for p in pop:
        t, h = p[5]
        past = np.flatnonzero(h > level)
        firsts.append((float(t[past[0]]) if len(past) else math.inf, p[0]))
    never = [s for f, s in firsts if math.isinf(f)]
    print(f"   twists from the first step, first held above {level:.4f}: "
          + " ".join(f"{s}:{f:.2f}" for f, s in sorted(firsts, key=lambda x: x[1])
                     if not math.isinf(f)))
    print(f"   never within the case: {len(never)} of {len(firsts)} (seeds "
          + ", ".join(map(str, never)) + ")")


if __name__ == "__main__":
    main()

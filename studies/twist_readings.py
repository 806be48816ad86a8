"""Study (not a test): five readings of a twist that issue 16 measured and did not adopt.

    python studies/twist_readings.py [--data ../shared/data] [--users 40] [--hold 1.0]

1. **The support foot alone.** In single support, the change of the support foot's pair twist
   (both its pairs agreeing) from its recent whole stances, as the improved mode reads it
   (``ImprovedEstimator._readings`` against ``Foot.recent``), outside any turn:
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

4. **The support foot against its own gait, phase by phase.** A foot's roll-over repeats from
   stance to stance; a twist is an offset on top of it. Each foot's instantaneous pairs (both
   carrying at least 15 % of the foot) against the mean of its last 3 stances at the same
   fraction of a stance (20 bins of the previous stance's duration), as a pair twist, in
   single support, averaged over 0.1 s: the 99.5th percentile and the largest on the real
   walks, the largest on the population's cases without a twist, and the largest in the
   first second of a twist while stepping, the way of the twist.

5. **The stance so far against the same phases of the last stances, both feet agreeing.**
   Reading 4 frame by frame was noisy; this one accumulates. Each foot's stance so far, pair
   by pair, is read as its load-weighted difference from the same phases (20 bins) of its
   last 1-3 stances (``sum(tr - tl - toe * template) / sum(toe)``, the same for the heel),
   once each pair carried 30 % of its load in the last stance, as a pair twist; it is held
   between stances, and the two feet's must agree (minmod). The level is the largest the
   tune fold's walks reach; the table gives the report fold's, the population's without a
   twist, and when the twists while stepping first pass the level.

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
        seen = made[0].observe()       # the estimator's supported hook (estimator/base.py)
        t.append(fr.t_s)
        twist.append(seen["twist"])
        if fr.phase not in ("right", "left") or not t_from <= row_t <= t_to or seen["turning"]:
            continue
        change = seen["change_r" if fr.phase == "right" else "change_l"]
        if change is not None:
            changes.append(change)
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


PHASE_BINS, PHASE_STANCES, PHASE_MIN_PAIR, PHASE_MEAN_S = 20, 3, 0.15, 0.1


def _down_runs(down: np.ndarray) -> list[tuple[int, int]]:
    """Each run of frames a foot is down, as (first, past the last)."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], down.astype(np.int8), [0]))))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _phase_bins(t: np.ndarray, i: int, j: int, duration_s: float) -> np.ndarray:
    """The phase bin of each frame from ``i`` to ``j``, for a stance of ``duration_s``."""
    return ((t[i:j] - t[i]) / duration_s * PHASE_BINS).astype(int).clip(0, PHASE_BINS - 1)


def _phase_foot(t: np.ndarray, cells: np.ndarray, mass_kg: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Reading 4 for one foot: (its phase-matched pair twist per frame, nan where none; down)."""
    tr, hr, hl, tl = cells.T
    total = cells.sum(1)
    down = total > CONTACT_FRACTION * mass_kg
    toe, heel = tr + tl, hr + hl
    with np.errstate(invalid="ignore", divide="ignore"):
        xt, xh = (tr - tl) / toe, (hr - hl) / heel
    ok = (toe >= PHASE_MIN_PAIR * total) & (heel >= PHASE_MIN_PAIR * total)
    out = np.full(len(t), np.nan)
    stances: list[tuple[float, np.ndarray, np.ndarray]] = []
    for i, j in _down_runs(down):
        if len(stances) >= PHASE_STANCES:
            last = stances[-PHASE_STANCES:]
            with np.errstate(invalid="ignore"):
                tt = np.nanmean([s[1] for s in last], axis=0)
                th = np.nanmean([s[2] for s in last], axis=0)
            for k, b in enumerate(_phase_bins(t, i, j, stances[-1][0]), start=i):
                if ok[k] and np.isfinite(tt[b]) and np.isfinite(th[b]):
                    out[k] = pair_twist(xt[k] - tt[b], xh[k] - th[b])
        dur = t[j - 1] - t[i] + 0.01
        bins = _phase_bins(t, i, j, dur)
        bt, bh = np.full(PHASE_BINS, np.nan), np.full(PHASE_BINS, np.nan)
        for b in range(PHASE_BINS):
            sel = (bins == b) & ok[i:j]
            if sel.any():
                bt[b], bh[b] = xt[i:j][sel].mean(), xh[i:j][sel].mean()
        if dur > 0.25:              # a stance, not a brush of the floor
            stances.append((dur, bt, bh))
    return out, down


def phase_reading(rows: Rows, mass_kg: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, reading 4 in single support averaged over PHASE_MEAN_S, nan where none)."""
    import warnings

    t = np.array([r[0] for r in rows])
    loads = np.array([r[1] for r in rows])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # a bin no stance filled
        r_r, down_r = _phase_foot(t, loads[:, 0:4], mass_kg)
        r_l, down_l = _phase_foot(t, loads[:, 4:8], mass_kg)
    r = np.where(down_r & ~down_l, r_r, np.where(down_l & ~down_r, r_l, np.nan))
    w = round(PHASE_MEAN_S * 100)
    out = np.full(len(r), np.nan)
    for i in range(w, len(r)):
        seg = r[i - w + 1:i + 1]
        f = seg[np.isfinite(seg)]
        if len(f) >= max(1, w // 2):
            out[i] = f.mean()
    return t, out


def _cumulative_foot(t: np.ndarray, cells: np.ndarray, other: np.ndarray, mass_kg: float
                     ) -> np.ndarray:
    """Reading 5 for one foot, held between stances (nan before its first). A foot that stood
    before its first step has its stance start when the other foot lifts: the standing is not a
    step's stance, and the first step's is the only straight one a slow stepper has before a
    twist 2 s in."""
    tr, hr, hl, tl = cells.T
    down = cells.sum(1) > CONTACT_FRACTION * mass_kg
    other_down = other.sum(1) > CONTACT_FRACTION * mass_kg
    toe, heel, d_toe, d_heel = tr + tl, hr + hl, tr - tl, hr - hl
    out = np.full(len(t), np.nan)
    stances: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    held_value, since = math.nan, 0
    for i, j in _down_runs(down):
        out[since:i] = held_value           # in the air: the last stance's reading
        since = j
        if t[j - 1] - t[i] >= 2.0:
            lifts = np.flatnonzero(other_down[i:j - 1] & ~other_down[i + 1:j])
            if len(lifts):
                out[i:i + lifts[-1] + 1] = held_value
                i += int(lifts[-1]) + 1
        if stances:
            last = stances[-PHASE_STANCES:]
            with np.errstate(invalid="ignore", divide="ignore"):
                rt = np.nan_to_num(sum(s[2] for s in last) / sum(s[1] for s in last))
                rh = np.nan_to_num(sum(s[4] for s in last) / sum(s[3] for s in last))
            need_toe, need_heel = 0.3 * last[-1][1].sum(), 0.3 * last[-1][3].sum()
            st = sh = lt = lh = 0.0
            for k, b in enumerate(_phase_bins(t, i, j, stances[-1][0]), start=i):
                st += d_toe[k] - toe[k] * rt[b]
                lt += toe[k]
                sh += d_heel[k] - heel[k] * rh[b]
                lh += heel[k]
                if lt >= need_toe and lh >= need_heel:
                    held_value = pair_twist(st / lt, sh / lh)
                out[k] = held_value
        else:
            out[i:j] = held_value
        dur = t[j - 1] - t[i] + 0.01
        if 0.25 < dur < 2.0:        # a step's stance: not a brush of the floor, not standing
            bins = _phase_bins(t, i, j, dur)
            stances.append((dur, *(np.bincount(bins, w, PHASE_BINS)
                                   for w in (toe[i:j], d_toe[i:j], heel[i:j], d_heel[i:j]))))
    out[since:] = held_value
    return out


def cumulative_reading(rows: Rows, mass_kg: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, reading 5: the two feet's agreed, 0 until both have one)."""
    t = np.array([r[0] for r in rows])
    loads = np.array([r[1] for r in rows])
    r = _cumulative_foot(t, loads[:, 0:4], loads[:, 4:8], mass_kg)
    lf = _cumulative_foot(t, loads[:, 4:8], loads[:, 0:4], mass_kg)
    ok = np.isfinite(r) & np.isfinite(lf)
    e = np.where(ok & (np.sign(r) == np.sign(lf)),
                 np.sign(r) * np.minimum(np.abs(r), np.abs(lf)), 0.0)
    return t, np.nan_to_num(e)


def _population_user(args: tuple[int, float, float]
                     ) -> tuple[int, float, float, float, float, tuple[np.ndarray, np.ndarray],
                                float, float]:
    seed, window_s, hold_s = args
    case = user_cases(seed)
    sign = math.copysign(1.0, case.twist)
    quiet = quiet_held = quiet_phase = quiet_cum = 0.0
    for name, (script, dist) in case.runs.items():
        rows = LoadGenerator(case.user, dist).run(script)
        t4, r4 = phase_reading(rows, case.user.mass_kg)
        t5, r5 = cumulative_reading(rows, case.user.mass_kg)
        if name == "twist":
            onset = t5 >= STAND_S + 2.0
            twist_cum = (t5[onset] - STAND_S - 2.0, sign * r5[onset])
            quiet_cum = max(quiet_cum, float(np.abs(r5[(t5 > STAND_S + 1.0) & ~onset]).max()))
        elif name not in ("start", "twist from start"):
            quiet_cum = max(quiet_cum, float(np.abs(r5[t5 > STAND_S + 1.0]).max()))
        if name == "twist":
            first, _, _ = readings(rows, STAND_S + 2.0, STAND_S + 3.0)
            one_foot = max((sign * c for c in first), default=0.0)
            sel = (t4 >= STAND_S + 2.0) & (t4 <= STAND_S + 3.0) & np.isfinite(r4)
            phase_twist = float((sign * r4[sel]).max()) if sel.any() else 0.0
        elif name == "twist from start":
            at_lift = sign * liftoff_twist(rows, case.user.mass_kg, window_s)
            _, t, e = readings(rows)
            from_start = (t - STAND_S, sign * held(t, e, hold_s))
        else:
            quiet = max(quiet, abs(liftoff_twist(rows, case.user.mass_kg, window_s)))
            _, t, e = readings(rows)
            quiet_held = max(quiet_held, float(np.abs(held(t, e, hold_s)[t > STAND_S]).max()))
            if name != "start":       # a lean from standing: not a stance-to-stance walk
                sel = (t4 > STAND_S + 1.0) & np.isfinite(r4)
                if sel.any():
                    quiet_phase = max(quiet_phase, float(np.abs(r4[sel]).max()))
    return (seed, one_foot, at_lift, quiet, quiet_held, from_start, phase_twist, quiet_phase,
            twist_cum, quiet_cum)


def _real(args: tuple[Path, float]
          ) -> tuple[str, float, float, float, float, float, float, float]:
    path, hold_s = args
    rows = load_record(path).rows()
    changes, t, e = readings(rows)
    v = np.abs(changes)
    mass_kg = float(np.mean([sum(x) for _, x in rows]))
    r4 = np.abs(phase_reading(rows, mass_kg)[1])
    r4 = r4[np.isfinite(r4)]
    r5 = np.abs(cumulative_reading(rows, mass_kg)[1])
    return (path.stem, float(np.percentile(v, 99.5)), float(v.max()),
            float(np.abs(held(t, e, hold_s)).max()), float(np.percentile(r4, 99.5)),
            float(r4.max()), float(np.percentile(r5, 99.5)), float(r5.max()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=None, help="../shared/data by default")
    ap.add_argument("--users", type=int, default=40)
    ap.add_argument("--window", type=float, default=0.1, help="seconds before the lift-off")
    ap.add_argument("--hold", type=float, default=1.0, help="seconds the turn reading is held")
    a = ap.parse_args()
    folds = records(a.data or shared_data())
    real_held: dict[str, tuple[str, float]] = {}
    real_phase: dict[str, tuple[str, float, float]] = {}
    real_cum: dict[str, tuple[str, float, str, float]] = {}
    with Pool(2) as pool:
        print("1. the support foot alone: its change from its recent stances, no twist")
        for fold, paths in folds.items():
            got = pool.map(_real, [(p, a.hold) for p in paths])
            for name, p995, top, *_ in got:
                print(f"  {fold:6s} {name}: 99.5th percentile {p995:.4f}, largest {top:.4f}")
            if got:
                worst = max(got, key=lambda g: g[1])
                print(f"  {fold}: worst 99.5th percentile {worst[1]:.4f} ({worst[0]})")
                top_held = max(got, key=lambda g: g[3])
                real_held[fold] = (top_held[0], top_held[3])
                top_phase = max(got, key=lambda g: g[4])
                real_phase[fold] = (top_phase[0], top_phase[4], max(g[5] for g in got))
                p5, m5 = max(got, key=lambda g: g[6]), max(got, key=lambda g: g[7])
                real_cum[fold] = (p5[0], p5[6], m5[0], m5[7])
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
    print("4. the support foot against its own gait, phase by phase (single support, "
          f"{PHASE_MEAN_S:g} s mean)")
    for fold, (name, p995, top) in real_phase.items():
        print(f"   real walks, {fold}: worst 99.5th percentile {p995:.4f} ({name}), "
              f"largest {top:.4f}")
    worst_quiet = max(pop, key=lambda p: p[7])
    print(f"   population without a twist: largest {worst_quiet[7]:.4f} (seed {worst_quiet[0]})")
    shown = sorted(p[6] for p in pop)
    print(f"   twists while stepping, first second, the way of the twist: "
          f"{sum(1 for v in shown if v <= 0.0)} of {len(shown)} show nothing, the others "
          f"{min(v for v in shown if v > 0.0):.4f}-{shown[-1]:.4f}")
    print("5. the stance so far against the same phases of the last stances, both feet")
    for fold, (n99, p995, nmax, top) in real_cum.items():
        print(f"   real walks, {fold}: worst 99.5th percentile {p995:.4f} ({n99}), "
              f"largest {top:.4f} ({nmax})")
    worst_quiet = max(pop, key=lambda p: p[9])
    print(f"   population without a twist: largest {worst_quiet[9]:.4f} "
          f"(seed {worst_quiet[0]})")
    tune = real_cum.get("tune", ("", worst_quiet[9], "", worst_quiet[9]))
    for what, level in (("largest", tune[3]), ("99.5th percentile", tune[1])):
        seen = []
        for p in pop:
            t, r = p[8]
            past = np.flatnonzero(r > level)
            seen.append((float(t[past[0]]) if len(past) else math.inf, p[0]))
        late = sorted(s for s in seen if s[0] > 1.0)
        worst = max(seen)
        print(f"   twists while stepping, first past the tune fold's {what} ({level:.4f}): "
              f"median {np.median([s[0] for s in seen]):.2f} s, worst "
              f"{'never' if math.isinf(worst[0]) else f'{worst[0]:.2f} s'} "
              f"(seed {worst[1]}); {len(late)} of {len(seen)} after 1 s, "
              f"{sum(math.isinf(s[0]) for s in late)} never")


if __name__ == "__main__":
    main()

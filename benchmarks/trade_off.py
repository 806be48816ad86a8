"""Benchmark (not a test): what the improved mode's levels trade, on issue 16's held-out rows.

    python benchmarks/trade_off.py [--users 12] [--factors 1,0.75,0.5,0.25,0.1]
                                   [--side-factors 1,1.3,1.6,2,3] [--only twist|side|timing]

The improved mode's prior (``estimator/prior.json``) sets two pairs of levels that each guard one
unmet row of ``slipper-bridge evaluate``:

1. **Turning** (``twist_on``/``twist_off`` and ``change_on``/``change_off``): lower levels find
   a twist sooner, and let the real walks' roll-over turn the user. Each factor scales all four
   levels of the prior together; the table gives, per factor, the population's worst first
   10 deg of a twist while stepping and from the first step (and how many users never turn),
   the false turns on the disturbances that are not a twist, and the real walks' worst drift
   on each fold.
2. **Sideways travel** (``side_on``/``side_off``): a higher level keeps the real walks' sideways
   press from moving the user, and delays or loses a real lean. Each factor scales both; the
   table gives the real walks' worst sideways / forward travel on each fold and the
   population's worst start of walking after the first lift-off (a lean of 0.25-0.45 half-foot
   in a drawn direction) and its sideways travel on the backward walk.

3. **How soon both feet can show a twist at all** (no estimator: the loads alone). A turn that
   must be seen on both feet, each with both its pairs loaded, cannot start before each foot
   has carried the twist. Per user of the twist while stepping, two bounds from the onset:
   each foot 30 % into a stance that began under the twist (a whole-stance reading, as the
   improved mode's change is), and each foot having carried over half the body weight for
   0.1 s (any reading at all of a stance in progress). The first 10 deg come after that.

The population and the folds are ``evaluate``'s (``heldout.user_cases``, ``folds.records``),
with the same worst-case rule. A row can be met by a level only where the other rows of its
table still are: this is the measurement behind "Why it is not the default" in
docs/algorithm.md.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge.estimator.improved import ImprovedEstimator, ImprovedParams, population_prior
from bridge.offline.evaluation.folds import records, shared_data
from bridge.offline.evaluation.heldout import (
    CONTACT_FRACTION,
    LET_GO_SETTLE_S,
    STAND_S,
    TWIST_S,
    first_liftoff_s,
    max_turn_deg,
    travel_ratio,
    user_cases,
)
from bridge.offline.evaluation.suite import start_lag_s, turn_first_s
from bridge.offline.gaitpdb import load_record
from bridge.offline.loadgen import LoadGenerator
from bridge.offline.replay import estimate_rows

TWIST_CASES = ("twist", "twist from start", "common", "own", "toe")
SIDE_CASES = ("start", "common")


def _params(kind: str, factor: float) -> ImprovedParams:
    p = population_prior()
    if kind == "twist":
        return ImprovedParams(twist_on=p.twist_on * factor, twist_off=p.twist_off * factor,
                              change_on=p.change_on * factor,
                              change_off=p.change_off * factor)
    return ImprovedParams(side_on=p.side_on * factor, side_off=p.side_off * factor)


def _frames(rows, kind: str, factor: float):  # type: ignore[no-untyped-def]
    improved = _params(kind, factor)
    return list(estimate_rows(
        rows, factory=lambda cal, params: ImprovedEstimator(cal, params, improved)))


def _never(s: float | None) -> float:
    return math.inf if s is None else s


def _user(args: tuple[int, str, float]) -> dict[str, float]:
    seed, kind, factor = args
    case = user_cases(seed)
    user, sign = case.user, math.copysign(1.0, case.twist)
    out: dict[str, float] = {}
    for name in TWIST_CASES if kind == "twist" else SIDE_CASES:
        script, dist = case.runs[name]
        rows = LoadGenerator(user, dist).run(script)
        fr = _frames(rows, kind, factor)
        if name == "twist":
            out["twist_first"] = _never(turn_first_s(fr, STAND_S + 2.0, sign))
            out["let_go"] = max_turn_deg(fr, STAND_S + 2.0 + TWIST_S + LET_GO_SETTLE_S)
        elif name == "twist from start":
            out["from_start"] = _never(turn_first_s(fr, STAND_S, sign))
            out["let_go"] = max(out["let_go"],
                                max_turn_deg(fr, STAND_S + TWIST_S + LET_GO_SETTLE_S))
        elif name == "common" and kind == "twist":
            out["false"] = max_turn_deg(fr, STAND_S)
        elif name == "common":
            out["wobble_side"] = travel_ratio(fr, STAND_S, (0.0, -1.0))
        elif name in ("own", "toe"):
            out["false"] = max(out["false"], max_turn_deg(fr, STAND_S))
        else:
            lift = first_liftoff_s(rows, STAND_S, user.mass_kg)
            out["start"] = _never(start_lag_s(fr, STAND_S, case.direction)) - lift
    return out


def _real(args: tuple[Path, str, float]) -> float:
    path, kind, factor = args
    rec = load_record(path)
    fr = _frames(rec.rows(), kind, factor)
    if kind == "twist":
        return max_turn_deg(fr, fr[0].t_s) / ((fr[-1].t_s - fr[0].t_s) / 60.0)
    return travel_ratio(fr, fr[0].t_s, (0.0, 1.0), signed=False)


def _timing(seed: int) -> tuple[int, float, float, float]:
    """(seed, strides/s, whole-stance bound s, any-load bound s) for the twist while stepping."""
    case = user_cases(seed)
    script, dist = case.runs["twist"]
    rows = LoadGenerator(case.user, dist).run(script)
    onset = STAND_S + 2.0
    lim = CONTACT_FRACTION * case.user.mass_kg
    whole, carried = [], []
    for cells in (slice(0, 4), slice(4, 8)):
        loads = [(t, sum(v[cells])) for t, v in rows if t >= onset]
        start = end = None
        for (t, kg), (_, was) in zip(loads[1:], loads, strict=False):
            if kg > lim >= was and start is None:
                start = t
            elif kg <= lim < was and start is not None:
                end = t
                break
        whole.append(start + 0.3 * (end - start) - onset
                     if start is not None and end is not None else math.inf)
        frames = 0
        for t, kg in loads:
            frames += kg > 0.5 * case.user.mass_kg
            if frames >= 10:
                carried.append(t - onset)
                break
        else:
            carried.append(math.inf)
    return seed, case.user.stride_hz, max(whole), max(carried)


def _s(v: float) -> str:
    return "never" if math.isinf(v) else f"{v:.2f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None, help="../shared/data by default")
    ap.add_argument("--users", type=int, default=12)
    ap.add_argument("--factors", default="1,0.75,0.5,0.25,0.1")
    ap.add_argument("--side-factors", default="1,1.3,1.6,2,3")
    ap.add_argument("--only", choices=("twist", "side", "timing"))
    args = ap.parse_args()
    folds = records(args.data or shared_data())
    if not any(folds.values()):
        print("no gaitpdb records found (../shared/data)", file=sys.stderr)
        return 2
    seeds = range(1, args.users + 1)
    prior = population_prior()
    t0 = time.monotonic()
    with Pool() as pool:
        if args.only in (None, "twist"):
            print(f"1. turning: the prior's levels (twist_on {prior.twist_on}, change_on "
                  f"{prior.change_on}) times a factor; population of {args.users}, worst case")
            print(f"{'factor':>6s} {'twist_on':>8s} {'change_on':>9s} {'stepping s':>10s} "
                  f"{'from start s':>12s} {'never':>5s} {'let go deg':>10s} "
                  f"{'false deg':>9s} {'drift tune':>10s} {'drift report':>12s}")
            for f in (float(x) for x in args.factors.split(",")):
                users = pool.map(_user, [(s, "twist", f) for s in seeds])
                drift = {k: max(pool.map(_real, [(p, "twist", f) for p in paths]))
                         for k, paths in folds.items()}
                fs = [u["from_start"] for u in users]
                print(f"{f:6.2f} {prior.twist_on * f:8.4f} {prior.change_on * f:9.4f} "
                      f"{_s(max(u['twist_first'] for u in users)):>10s} {_s(max(fs)):>12s} "
                      f"{sum(math.isinf(x) for x in fs):5d} "
                      f"{max(u['let_go'] for u in users):10.1f} "
                      f"{max(u['false'] for u in users):9.1f} "
                      f"{drift.get('tune', math.nan):10.1f} "
                      f"{drift.get('report', math.nan):12.1f}", flush=True)
            print("targets: 1 s, 1 s, -, 3 deg, 3 deg, 5 deg/min, 5 deg/min")
        if args.only in (None, "side"):
            print(f"\n2. sideways: the prior's side_on ({prior.side_on}) times a factor")
            print(f"{'factor':>6s} {'side_on':>7s} {'real tune':>9s} {'real report':>11s} "
                  f"{'start s':>7s} {'wobble side':>11s}")
            for f in (float(x) for x in args.side_factors.split(",")):
                users = pool.map(_user, [(s, "side", f) for s in seeds])
                side = {k: max(pool.map(_real, [(p, "side", f) for p in paths]))
                        for k, paths in folds.items()}
                print(f"{f:6.2f} {prior.side_on * f:7.3f} {side.get('tune', math.nan):9.3f} "
                      f"{side.get('report', math.nan):11.3f} "
                      f"{_s(max(u['start'] for u in users)):>7s} "
                      f"{max(u['wobble_side'] for u in users):11.3f}", flush=True)
            print("targets: 0.2, 0.2, 0.06 s, 0.15")
        if args.only in (None, "timing"):
            got = pool.map(_timing, seeds)
            print(f"\n3. how soon both feet can show a twist while stepping, population of "
                  f"{args.users}")
            for col, label in ((2, "each foot 30 % into a stance begun under the twist"),
                               (3, "each foot over half the body for 0.1 s")):
                late = sorted((g[col], g[0], g[1]) for g in got if g[col] > 1.0)
                worst = max(got, key=lambda g: g[col])
                print(f"   {label}: worst {_s(worst[col])} s (seed {worst[0]}, "
                      f"{worst[1]:.2f} strides/s); after 1 s for {len(late)} of {len(got)}"
                      + (": " + " ".join(f"{s}:{v:.2f}" for v, s, _ in late) if late else ""))
    print(f"\n({time.monotonic() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

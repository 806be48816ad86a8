"""Study (not a test): what the improved mode's levels trade, on issue 16's held-out rows.

    python studies/trade_off.py [--users 12] [--factors 1,0.75,0.5,0.25,0.1]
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
   press from moving the user, and delays or loses a real lean. Each factor scales both, in
   two ways: for every reading (``both``), and for walking only (``walking``: the first step
   from standing keeps the prior's ellipse, so the start is untouched). The table gives the
   real walks' worst sideways / forward travel on each fold and their largest sideways
   travel in metres, the population's worst start of walking after the first lift-off (a lean
   of 0.25-0.45 half-foot in a drawn direction), how far its walking then strays from the
   lean's direction (sideways over along-track travel of the whole case: worst, and users past
   0.15), and its sideways travel on the backward walk.
3. **How soon both feet can carry a twist at all** (no estimator: the loads alone). A turn
   that must be seen on both feet cannot start before each foot has been down under the twist:
   per user of the twist while stepping, the time from the onset until each foot is down (at
   once if it already is). A reading could use no less.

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

from bridge.estimator.improved import ImprovedEstimator
from bridge.estimator.improved_params import ImprovedParams, population_prior
from bridge.offline.evaluation.folds import records, shared_data
from bridge.offline.evaluation.heldout import (
    CONTACT_FRACTION,
    LET_GO_SETTLE_S,
    STAND_S,
    TWIST_S,
    _or_never,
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


class _WalkingSide(ImprovedEstimator):
    """The sideways levels scaled while walking only: the first step from standing reads the
    standing lean against the prior's ellipse."""

    factor = 1.0

    def side_levels(self, first_step: bool) -> tuple[float, float]:
        prior, f = population_prior(), 1.0 if first_step else self.factor
        return (prior.side_on * f, prior.side_off * f)


def _params(kind: str, factor: float) -> ImprovedParams:
    # issue 16's rows were measured without a walk calibration, on the prior's levels: since
    # issue 30 a user's run turns nothing without one, so these turn anyway (turn_without_walk)
    p = population_prior()
    if kind == "twist":
        return ImprovedParams(twist_on=p.twist_on * factor, twist_off=p.twist_off * factor,
                              change_on=p.change_on * factor,
                              change_off=p.change_off * factor, turn_without_walk=True)
    return ImprovedParams(side_on=p.side_on * factor, side_off=p.side_off * factor,
                          turn_without_walk=True)


def _frames(rows, kind: str, factor: float):  # type: ignore[no-untyped-def]
    if kind == "walking":
        def walking(cal, params):  # type: ignore[no-untyped-def]
            e = _WalkingSide(cal, params)
            e.factor = factor
            return e
        return list(estimate_rows(rows, factory=walking))
    improved = _params(kind, factor)
    return list(estimate_rows(
        rows, factory=lambda cal, params: ImprovedEstimator(cal, params, improved)))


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
            out["twist_first"] = _or_never(turn_first_s(fr, STAND_S + 2.0, sign))
            out["let_go"] = max_turn_deg(fr, STAND_S + 2.0 + TWIST_S + LET_GO_SETTLE_S)
        elif name == "twist from start":
            out["from_start"] = _or_never(turn_first_s(fr, STAND_S, sign))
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
            out["start"] = _or_never(start_lag_s(fr, STAND_S, case.direction)) - lift
            out["astray"] = travel_ratio(fr, STAND_S, case.direction)
    return out


def _real(args: tuple[Path, str, float]) -> tuple[float, float]:
    """(the row's value, sideways metres) of one real walk."""
    path, kind, factor = args
    rec = load_record(path)
    fr = _frames(rec.rows(), kind, factor)
    if kind == "twist":
        return max_turn_deg(fr, fr[0].t_s) / ((fr[-1].t_s - fr[0].t_s) / 60.0), 0.0
    side_m = abs(fr[-1].travel.position[0] - fr[0].travel.position[0])
    return travel_ratio(fr, fr[0].t_s, (0.0, 1.0), signed=False), side_m


def _real_folds(pool, folds: dict[str, list[Path]], kind: str,  # type: ignore[no-untyped-def]
                factor: float) -> dict[str, list[tuple[float, float]]]:
    """``_real`` over every walk of each fold that has any."""
    return {k: pool.map(_real, [(p, kind, factor) for p in paths])
            for k, paths in folds.items() if paths}


def _timing(seed: int) -> tuple[int, float, float]:
    """(seed, strides/s, s from the onset until each foot has been down under the twist)."""
    case = user_cases(seed)
    script, dist = case.runs["twist"]
    rows = LoadGenerator(case.user, dist).run(script)
    onset = STAND_S + 2.0
    lim = CONTACT_FRACTION * case.user.mass_kg
    down = []
    for cells in (slice(0, 4), slice(4, 8)):
        down.append(next((t - onset for t, v in rows if t >= onset and sum(v[cells]) > lim),
                         math.inf))
    return seed, case.user.stride_hz, max(down)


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
                drift = {k: max(g[0] for g in v)
                         for k, v in _real_folds(pool, folds, "twist", f).items()}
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
            print(f"\n2. sideways: the prior's side_on ({prior.side_on}) times a factor, "
                  "for every reading or while walking only")
            print(f"{'factor':>6s} {'level':>7s} {'side_on':>7s} {'real tune':>9s} "
                  f"{'real report':>11s} {'real m':>6s} {'start s':>7s} {'astray':>6s} "
                  f"{'>0.15':>5s} {'wobble side':>11s}")
            for f in (float(x) for x in args.side_factors.split(",")):
                for kind in ("side", "walking"):
                    if kind == "walking" and f == 1.0:
                        continue        # the same estimator
                    users = pool.map(_user, [(s, kind, f) for s in seeds])
                    got = _real_folds(pool, folds, kind, f)
                    side = {k: max(g[0] for g in v) for k, v in got.items()}
                    metres = max(g[1] for v in got.values() for g in v)
                    astray = [u["astray"] for u in users]
                    print(f"{f:6.2f} {'both' if kind == 'side' else 'walking':>7s} "
                          f"{prior.side_on * f:7.3f} {side.get('tune', math.nan):9.3f} "
                          f"{side.get('report', math.nan):11.3f} {metres:6.2f} "
                          f"{_s(max(u['start'] for u in users)):>7s} {max(astray):6.2f} "
                          f"{sum(a > 0.15 for a in astray):5d} "
                          f"{max(u['wobble_side'] for u in users):11.3f}", flush=True)
            print("targets: 0.2, 0.2, -, 0.06 s, -, -, 0.15")
        if args.only in (None, "timing"):
            got = pool.map(_timing, seeds)
            worst = max(got, key=lambda g: g[2])
            print(f"\n3. how soon both feet carry a twist while stepping, population of "
                  f"{args.users}: each foot down under it after {_s(worst[2])} s at worst "
                  f"(seed {worst[0]}, {worst[1]:.2f} strides/s); past 1 s for "
                  f"{sum(g[2] > 1.0 for g in got)} of {len(got)}")
    print(f"\n({time.monotonic() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

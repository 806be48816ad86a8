"""Cells that fail without the device saying so (issue 32, part 3): bridge/runtime/load_checks.py
measured on loads it was not written against.

    python3 benchmarks/cell_faults.py [--users 12] [--part all|false|detect|turn]
                                      [--without-checks]

1. **False flags**: every healthy load this project has -- the simulator (every scenario, six
   kinds of realism, two seeds, with and without noise), the second load generator (users 1-24,
   every ``user_cases`` run) and the 28 real walks (their first 2 s as the standing) -- through
   the checks: cells flagged, and frames held (too little weight to stand on). Target: none.
2. **Detection**: from a moment mid-walk one cell (each of the 8 in turn) reads 0 ("dead"), 0
   with 50 g of noise, its last value ("frozen"), its load with 1 or 3 kg of noise, its load
   negated ("reversed") or 400 kg ("rail"); no status bit says so. How long until that cell is
   flagged (worst and median), how many are never flagged, and how many runs flag another cell.
   On simulated walks (plain and with roll-over and a wobbling heel), the generator's users
   (the walk back with a wobbling heel, the walk forward with a wobbling toe, the twist) and the
   real walks (every third, 40 s each).
3. **Turn**: the heading's largest change after the fault, through the default estimator
   calibrated as ``run`` does (the generator's users: their first run; the simulator: its own),
   walking forward and stepping in place (the generator) and five simulated scenarios; the
   tour counted against its healthy heading up to its first turn. Target: 10 deg.

``--without-checks``: part 3 with the load checks switched off (what the estimator did before).
"""

from __future__ import annotations

import argparse
import itertools
import random
import statistics
import sys
import time
from collections import Counter, defaultdict

from bridge.offline.evaluation.folds import records
from bridge.offline.evaluation.heldout import (
    STAND_S,
    first_run_calibration,
    max_turn_deg,
    user_cases,
)
from bridge.offline.gaitpdb import load_record
from bridge.offline.loadgen import Act, LoadGenerator
from bridge.offline.replay import estimate_rows
from bridge.runtime import pipeline as pipeline_module
from bridge.runtime.load_checks import LoadChecks
from bridge.sources.sim import SCENARIOS, SimSource
from bridge.sources.sim_model import Realism

KINDS = ("dead", "dead, 50 g noise", "frozen", "1 kg noise", "3 kg noise", "reversed", "rail")
TURN_KINDS = ("dead", "frozen", "3 kg noise", "reversed", "rail")
REALISMS = {"plain": None, "roll-over": Realism(rollover=1.0), "wobble": Realism(wobble=0.2),
            "both": Realism(rollover=1.5, wobble=0.3), "drift": Realism(drift_kg_per_min=1.5),
            "asymmetry": Realism(asymmetry=0.6)}
TOUR_FIRST_TURN_S = 21.0


def fault(rows, cell: int, kind: str, t0: float):
    rng = random.Random(cell)
    held = None
    out = []
    for t, v, *_ in rows:
        v = list(v)
        if t >= t0:
            held = v[cell] if held is None else held
            v[cell] = {"dead": 0.0, "dead, 50 g noise": rng.gauss(0.0, 0.05), "frozen": held,
                       "1 kg noise": v[cell] + rng.gauss(0.0, 1.0),
                       "3 kg noise": v[cell] + rng.gauss(0.0, 3.0), "reversed": -v[cell],
                       "rail": 400.0}[kind]
        out.append((t, v))
    return out


def sim_rows(scenario: str, realism=None, seed: int = 1, noise_kg: float = 0.05,
             seconds: float | None = 14.0):
    src = SimSource(scenario, seconds=None if scenario == "tour" else seconds, paced=False,
                    realism=realism, seed=seed, noise_kg=noise_kg)
    return src.first_run_calibration(), [(f.t_s, f.values) for f in src._generate()]


def real_standing(rows):
    t0 = rows[0][0]
    first = [r[1] for r in rows if r[0] < t0 + 2.0]
    return [sum(v[k] for v in first) / len(first) for k in range(8)]


def false_flags(users: int) -> None:
    flags: Counter = Counter()
    runs: Counter = Counter()
    where: dict = {}

    def check(source: str, name: str, standing, rows) -> None:
        runs[source] += 1
        checks = LoadChecks(standing)
        for t, v, *_ in rows:
            if checks.update(v, t):
                for k, r in checks.reasons.items():
                    flags[(source, r)] += 1
                    where.setdefault((source, r), f"{name} L{k} at {t:.1f} s")
                return
            if checks.held:
                flags[(source, "held")] += 1
                where.setdefault((source, "held"), f"{name} at {t:.1f} s")
                return

    for (rn, real), scn, seed, noise in itertools.product(REALISMS.items(), SCENARIOS, (1, 2),
                                                          (0.05, 0.0)):
        cal, rows = sim_rows(scn, real, seed, noise, 15.0)
        check("simulator", f"{rn} {scn} seed {seed} noise {noise}", cal.standing_kg, rows)
    for seed in range(1, 2 * users + 1):
        case = user_cases(seed)
        cal = first_run_calibration(case.user)
        for name, (script, dist) in case.runs.items():
            check("second load generator", f"user {seed} {name}", cal.standing_kg,
                  LoadGenerator(case.user, dist).run(script))
    for paths in records().values():
        for path in paths:
            rows = load_record(path).rows()
            check("real walks", path.stem, real_standing(rows), rows)
    print("1. false flags (runs with any; target 0)")
    for source, n in runs.items():
        found = {r: c for (s, r), c in flags.items() if s == source}
        print(f"  {source:<22} {n:4d} runs: "
              + (", ".join(f"{r} {c} ({where[(source, r)]})" for r, c in found.items())
                 if found else "none"))


def detection(users: int) -> None:
    found: dict[tuple[str, str], list] = defaultdict(list)
    wrong: Counter = Counter()

    def probe(source: str, name: str, standing, rows, t0: float) -> None:
        for kind in KINDS:
            for k in range(8):
                checks = LoadChecks(standing)
                at = None
                for t, v in fault(rows, k, kind, t0):
                    checks.update(v, t)
                    if checks.bad & ~(1 << k):
                        wrong[(source, kind)] += 1
                        break
                    if at is None and checks.bad & (1 << k):
                        at = t - t0
                found[(source, kind)].append((at, f"{name} L{k}"))

    for scn in ("walk_forward", "walk_backward", "walk_left", "step", "turn_right"):
        for rn in ("plain", "both"):
            cal, rows = sim_rows(scn, REALISMS[rn])
            probe("simulator", f"{scn} {rn}", cal.standing_kg, rows, 5.0)
    for seed in range(1, users + 1):
        case = user_cases(seed)
        cal = first_run_calibration(case.user)
        for name in ("common", "toe", "twist"):
            script, dist = case.runs[name]
            rows = LoadGenerator(case.user, dist).run(script)
            probe("second load generator", f"user {seed} {name}", cal.standing_kg, rows,
                  rows[0][0] + 6.0)
    for paths in records().values():
        for path in paths[::3]:
            rows = load_record(path).rows()
            t0 = rows[0][0]
            probe("real walks", path.stem, real_standing(rows),
                  [r for r in rows if r[0] < t0 + 40.0], t0 + 10.0)
    print("2. detection after the fault (s): worst (where) / median; never; another cell")
    for (source, kind), v in found.items():
        times = [t for t, _ in v if t is not None]
        never = sum(t is None for t, _ in v)
        worst = max(((t, n) for t, n in v if t is not None), default=(float("nan"), "-"))
        med = statistics.median(times) if times else float("nan")
        print(f"  {source:<22} {kind:<17} {worst[0]:6.2f} ({worst[1]}) / {med:5.2f}; "
              f"never {never}/{len(v)}; another {wrong[(source, kind)]}")


def turns(users: int) -> None:
    worst: dict[tuple[str, str], tuple[float, str]] = {}

    def keep(source: str, kind: str, turn: float, where: str) -> None:
        if turn >= worst.get((source, kind), (-1.0, ""))[0]:
            worst[(source, kind)] = (turn, where)

    lean = 0.35
    for seed in range(1, users + 1):
        case = user_cases(seed)
        cal = first_run_calibration(case.user)
        for name, script in (("forward", [Act(STAND_S), Act(9.0, True, (0.0, lean)),
                                          Act(1.5)]),
                             ("in place", [Act(STAND_S), Act(9.0, True), Act(1.5)])):
            rows = LoadGenerator(case.user, ()).run(script)
            t0 = STAND_S + 3.0
            for kind in TURN_KINDS:
                for k in range(8):
                    frames = list(estimate_rows(fault(rows, k, kind, t0), cal))
                    keep("second load generator", kind, max_turn_deg(frames, t0),
                         f"user {seed} {name} L{k}")
        print(f"  user {seed} done", file=sys.stderr)
    for scn in ("walk_forward", "walk_backward", "walk_left", "step", "tour"):
        for rn in ("plain", "both"):
            cal, rows = sim_rows(scn, REALISMS[rn])
            t0 = 5.5 if scn == "tour" else 3.0
            healthy = list(estimate_rows(rows, cal))
            for kind in TURN_KINDS:
                for k in range(8):
                    frames = list(estimate_rows(fault(rows, k, kind, t0), cal))
                    if scn == "tour":
                        turn = max(abs(a.heading_deg - b.heading_deg)
                                   for a, b in zip(frames, healthy, strict=True)
                                   if t0 <= a.t_s < TOUR_FIRST_TURN_S)
                    else:
                        turn = max_turn_deg(frames, t0)
                    keep("simulator", kind, turn, f"{scn} {rn} L{k}")
    print("3. largest turn after the fault (deg; target 10): worst (where)")
    for (source, kind), (turn, where) in worst.items():
        print(f"  {source:<22} {kind:<12} {turn:7.1f} ({where})")


class _NoChecks(LoadChecks):
    def update(self, loads, t_s, known_bad=0):
        return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--users", type=int, default=12)
    ap.add_argument("--part", choices=("all", "false", "detect", "turn"), default="all")
    ap.add_argument("--without-checks", action="store_true",
                    help="part 3 with the load checks off (the estimator before them)")
    args = ap.parse_args()
    started = time.perf_counter()
    if args.without_checks:
        pipeline_module.LoadChecks = _NoChecks      # type: ignore[misc]
    if args.part in ("all", "false"):
        false_flags(args.users)
    if args.part in ("all", "detect"):
        detection(args.users)
    if args.part in ("all", "turn"):
        turns(args.users)
    print(f"({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()

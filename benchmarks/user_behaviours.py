"""Benchmark (not a test): what a user notices, on loads the estimator was not tuned on (issue 30).

    python benchmarks/user_behaviours.py [--users 12] [--first-user 1] [--processes 2]
                                         [--markdown]

Every case is drawn from the second load generator (``bridge/offline/loadgen.py``: cadence,
roll-over, asymmetry, cell gains, drift, noise drawn per user from one seed), for users
``--first-user`` .. ``--first-user + --users - 1`` (1-12 by default); the twist strength and the
lean of each user are ``heldout.user_cases``' (a twist of 0.04-0.10 of a foot's load, its sign
alternating with the seed; a lean of 0.25-0.45 half-foot). Every case is estimated with
``replay.estimate_rows`` (the live service's pipeline: baseline, cell health, estimator) in four
ways:

- ``improved, walk cal``: each user first stands 2.5 s and steps in place 12 s straight; the
  improved estimator learns from it as ``calibrate --walk`` does (``walk_calibration=True``,
  then ``gait_profile()``, stored in the Calibration as ``gait``: as
  ``studies/walk_calibrated_twists.py``), and every case is estimated with that Calibration
  (its standing baseline is the one of the walk's first 2 s);
- ``improved, no cal``: no calibration file, the standing baseline of each case's first 2 s;
- ``paper, walk cal`` / ``paper, no cal``: the paper's mode with the same two calibrations (it
  reads the baseline, not the gait).

Each row gives, per way, the WORST case over the users and the median over the users; a user's
value is the worst over the variants the row names. The column "worst user" names the user
(seed) of the improved mode's worst case, with the walk calibration / without ("-": every
user has the same value); the last column says whether the improved mode meets the target,
the same two ways. "(info)" rows have no target. Turn is ``heldout.max_turn_deg`` (the
largest |heading change| of the RigFrame's ``heading_deg`` from a time on, to the end of the
case); travel is ``suite.stop_overrun_m`` (the farthest the RigFrame's ``travel`` position, the
feet's midpoint on the floor that VRChat locomotion follows, gets from where it was at a time,
to the end). "Onset" and "let-go" are the times the script's twist or lean starts and ends; the
loads then follow with the user's drawn time constant (0.03-0.15 s).

1. **Stop leaning, keep stepping in place.** Stand 2.5 s, step with a lean for 4 s (forward
   (0, +lean), backward (0, -lean), right (+lean, 0), left (-lean, 0)), then step in place
   without a lean for 6 s. Travel from the end of the lean (target <= 0.15 m); "sideways" is
   the worse of right and left. A further row gives how far each lean took the user in its
   direction while it lasted (the worst: the least of the four), so that a lean which never
   started cannot pass the stop row unseen.
2. **Let go of a twist, keep stepping.** Stand 2.5 s, step 2 s, step 9 s with the twist, step
   4 s more; also the same with a third of the twist, and the full twist from the first step
   (stand 2.5 s, 9 s twist, 4 s). Turn from the instant of the let-go to the end, worst of the
   three runs (target <= 5 deg; this includes the step in flight at the let-go, which
   ``evaluate``'s let-go row leaves out by starting 1 s later: that reading is given too, as
   an info row).
3. **A twist starts turning.** The full twist while stepping above: time from its onset until
   the heading has moved 10 deg its way (``suite.turn_first_s``, TURN_FIRST_DEG), target
   max(1 s, 1.5 stride periods of that user: 1.5 / stride_hz); the ratio of the time to the
   user's target is a row of its own (<= 1) and is listed per user below the table. The same
   for the twist from the first step (onset = the first step's start), as a second pair of rows.
   "never": not within the 9 s of the twist.
4. **Twist strength.** Turn rate = the heading change the twist's way from 3 s after the
   onset to its end (6 s), over 6 s, for the full twist and for a third of it (each its own
   run). Row: third-twist rate / full-twist rate (target <= 0.6; "no turn" when the full twist
   turns slower than 1 deg/s there, so that there is no ratio to read). Both rates are given
   as rows (no target; the worst is the slowest), and how many users' third twist does not
   turn at all (under 1 deg/s).
5. **A cell dies or rails mid-walk.** Stand 2.5 s, walk forward (lean (0, +lean)) 9 s, stand
   1.5 s; from 3 s into the walk to the end one cell reads 0 kg ("dead") or 400 kg ("rail":
   an HX711 code on INT24_MAX at the nominal 21000 counts/kg is ~400 kg after tare), for each
   of the 8 cells. "flagged": from the fault on the row carries the status bit the device or
   source sets (dead: bit k, the device's no-reading fault, taken as dead after
   ``cell_health.DEAD_AFTER`` frames; rail: bit 16 + k, the source's saturation mask), so the
   pipeline fills the cell from its foot's other cells; "not flagged": status 0, the number is
   taken as it reads. Turn from the fault's start to the end (target <= 10 deg); a user's value
   is the worst of the 8 cells; the worst per cell is listed below the table.
6. **Things that should not move or turn the user** (targets: travel <= 0.3 m, turn <= 5 deg,
   both measured from 2.5 s to the end):
   - *cadence ramp*: stand 2.5 s, step in place 24 s at 0.6 strides/s for 6 s, then linearly
     faster to 1.4 strides/s over 12 s, then 6 s at 1.4 (the stride phase is the integral of
     the cadence, so steps stay whole; a subclass of LoadGenerator);
   - *one foot heavier*: standing share 65/35 and, stepping in place, the heavy foot's half of
     each stride 65 % of its time (its single support longer, the other's shorter; so it
     carries 65 % of the load over time), 20 s, then 2 s standing; right-heavy and left-heavy,
     the worse of the two. The walk calibration stays the user's own (drawn share 40-60 %):
     a user who favours a foot today;
   - *standing sway*: stand 62.5 s with a sway of the lean added to the user's own
     (0.3 Hz, <= 0.04 half-foot): four sines at 0.07, 0.19, 0.37 and 0.83 Hz, weights 1, 0.7,
     0.4, 0.2, random phases, scaled to peak at most 0.15 half-foot fore-aft and 0.10 sideways;
   - *cell creep*: stand 62.5 s, each cell's zero creeping at its own rate drawn in +-1.5 kg/min
     (three times loadgen's own drift range, which stays on top) from t = 0.

The cases and their variants are built in this script (subclasses of LoadGenerator and
post-processing of its rows): ``bridge/`` is not changed.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import random
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge.core.calibration import Calibration
from bridge.core.frames import SATURATED_SHIFT, RigFrame
from bridge.core.layout import SLIPPERS
from bridge.estimator.improved import ImprovedEstimator
from bridge.offline.evaluation.heldout import (
    LET_GO_SETTLE_S,
    STAND_S,
    _or_never,
    max_turn_deg,
    user_cases,
)
from bridge.offline.evaluation.suite import (
    TURN_FIRST_DEG,
    _at,
    _xz,
    stop_overrun_m,
    turn_first_s,
)
from bridge.offline.loadgen import Act, LoadGenerator, User
from bridge.offline.replay import estimate_rows

WALK_CAL_S = 12.0
LEAN_S, AFTER_LEAN_S = 4.0, 6.0
PRE_TWIST_S, TWIST_S, AFTER_TWIST_S = 2.0, 9.0, 4.0
RATE_FROM_S = 3.0              # the turn rate is read from this long after the onset
NO_TURN_DEG_S = 1.0            # a twist turning slower than this does not turn
FAULT_WALK_S, FAULT_AFTER_S, FAULT_STAND_S = 9.0, 3.0, 1.5
DEAD_KG, RAIL_KG = 0.0, 400.0
RAMP = (0.6, 1.4, 6.0, 12.0, 6.0)   # strides/s from, to; s before, ramping, after
HEAVY = 0.65
STAND_LONG_S = 60.0
SWAY = ((0.07, 1.0), (0.19, 0.7), (0.37, 0.4), (0.83, 0.2))
SWAY_PEAK = (0.10, 0.15)       # sideways, fore-aft (half-foot)
CREEP_KG_PER_MIN = 1.5

WAYS = (("improved", True), ("improved", False), ("paper", True), ("paper", False))
FAULTS = (("dead", False), ("dead", True), ("rail", False), ("rail", True))


# -- what loadgen lacks, added here --------------------------------------------------------
class Gait(LoadGenerator):
    """LoadGenerator with a cadence that changes with time and one foot's half of the stride
    longer than the other's.

    ``cadence``: (hz0, hz1, t0, t1): ``hz0`` strides/s until ``t0``, linearly to ``hz1`` at
    ``t1``, then ``hz1``; the stride phase is the integral of it. ``right_half``: the share of
    each stride from the right foot taking the weight to the left foot taking it (0.5: even)."""

    def __init__(self, user: User, cadence: tuple[float, float, float, float] | None = None,
                 right_half: float = 0.5) -> None:
        super().__init__(user)
        self._base = user
        self._cadence = cadence
        self._right_half = right_half

    def _strides(self, t: float) -> float:
        """The integral of the cadence from 0 to ``t`` (strides)."""
        if self._cadence is None:
            return self._base.stride_hz * t
        h0, h1, t0, t1 = self._cadence
        ramp = min(max(t - t0, 0.0), t1 - t0)
        return (h0 * min(t, t0) + h0 * ramp + (h1 - h0) * ramp * ramp / (2.0 * (t1 - t0))
                + h1 * max(0.0, t - t1))

    def sample(self, t: float, act: Act) -> list[float]:
        if self._cadence is not None:
            # loadgen's bounce is sin(4 pi stride_hz t): with this it follows the cadence
            hz = self._strides(t) / t if t > 0 else self._cadence[0]
            self.user = dataclasses.replace(self._base, stride_hz=hz)
        return super().sample(t, act)

    def _warp(self, q: float) -> float:
        """Time share of a stride -> loadgen's phase (which gives each half 0.5)."""
        ds = self.user.double_support
        a = self._right_half - ds           # the right foot's single support, in time
        b = 1.0 - self._right_half - ds     # the left foot's
        if q < a:
            return q / a * (0.5 - ds)
        if q < a + ds:
            return 0.5 - ds + (q - a)
        if q < a + ds + b:
            return 0.5 + (q - a - ds) / b * (0.5 - ds)
        return 1.0 - ds + (q - a - ds - b)

    def _phase(self, t: float, ts: float, shift: float) -> float:
        # the strides counted with this cadence, each half as long as this stride has it
        q = (self._strides(t) - self._strides(t - ts + shift)) % 1.0
        if not self._first_right:
            q = (q + self._right_half) % 1.0
        return self._warp(q)

class Swaying(LoadGenerator):
    """LoadGenerator with a postural sway added to the script's lean."""

    def __init__(self, user: User) -> None:
        super().__init__(user)
        rng = random.Random(user.seed * 977 + 29)
        self._phases = [[rng.uniform(0, 2 * math.pi) for _ in SWAY] for _axis in range(2)]
        total = sum(w for _f, w in SWAY)
        self._scale = [peak / total for peak in SWAY_PEAK]

    def sample(self, t: float, act: Act) -> list[float]:
        du, dv = (s * sum(w * math.sin(2 * math.pi * f * t + ph)
                          for (f, w), ph in zip(SWAY, phases, strict=True))
                  for s, phases in zip(self._scale, self._phases, strict=True))
        return super().sample(t, dataclasses.replace(
            act, lean=(act.lean[0] + du, act.lean[1] + dv)))


def _smooth(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


Rows = list[tuple]


def creeping(rows: Rows, seed: int) -> Rows:
    """``rows`` with each cell's zero creeping at its own drawn rate from t = 0."""
    rng = random.Random(seed * 389 + 17)
    rates = [rng.uniform(-CREEP_KG_PER_MIN, CREEP_KG_PER_MIN) for _ in range(SLIPPERS.n)]
    return [(t, [v + r * t / 60.0 for v, r in zip(loads, rates, strict=True)])
            for t, loads in rows]


def faulty(rows: Rows, cell: int, kind: str, flagged: bool, t0: float) -> Rows:
    """``rows`` with ``cell`` reading 0 (dead) or RAIL_KG (rail) from ``t0`` on, with its
    status bit when ``flagged``."""
    value = DEAD_KG if kind == "dead" else RAIL_KG
    bit = (1 << cell) if kind == "dead" else (1 << (cell + SATURATED_SHIFT))
    out: Rows = []
    for t, loads in rows:
        if t < t0:
            out.append((t, loads, None, 0))
            continue
        bad = list(loads)
        bad[cell] = value
        out.append((t, bad, None, bit if flagged else 0))
    return out


# -- measures -----------------------------------------------------------------------------
def along_m(frames: Sequence[RigFrame], t0: float, t1: float,
            direction: tuple[float, float]) -> float:
    """Travel from ``t0`` to ``t1`` the way ``direction`` (x right, z forward) points."""
    x0, z0 = _xz(_at(frames, t0))
    x1, z1 = _xz(_at(frames, t1))
    return (x1 - x0) * direction[0] + (z1 - z0) * direction[1]


def rate_deg_s(frames: Sequence[RigFrame], t0: float, t1: float, sign: float) -> float:
    return sign * (_at(frames, t1).heading_deg - _at(frames, t0).heading_deg) / (t1 - t0)


# -- one user -----------------------------------------------------------------------------
def walk_calibration(user: User) -> Calibration:
    """What ``calibrate --walk`` gives this user (walk_calibrated_twists.py's recipe)."""
    walk = LoadGenerator(user).run([Act(STAND_S), Act(WALK_CAL_S, True), Act(1.5)])
    made: list[ImprovedEstimator] = []

    def factory(cal, params):  # type: ignore[no-untyped-def]
        made.append(ImprovedEstimator(cal, params, walk_calibration=True))
        return made[-1]

    list(estimate_rows(walk, factory=factory))
    return dataclasses.replace(made[0].calibration, gait=made[0].gait_profile())


def one_user(seed: int) -> dict:
    """{"seed", "stride_hz", way: {row key: value}} for every way of WAYS."""
    case = user_cases(seed)
    user, twist = case.user, case.twist
    lean = -case.runs["common"][0][1].lean[1]     # heldout's lean: its backward walk's
    sign = math.copysign(1.0, twist)
    cal = walk_calibration(user)
    gen = LoadGenerator
    t_lean_end = STAND_S + LEAN_S
    leans = {"fwd": (0.0, 1.0), "back": (0.0, -1.0), "right": (1.0, 0.0), "left": (-1.0, 0.0)}
    lean_rows = {k: gen(user).run([Act(STAND_S), Act(LEAN_S, True, (lean * d[0], lean * d[1])),
                                   Act(AFTER_LEAN_S, True)]) for k, d in leans.items()}
    onset = STAND_S + PRE_TWIST_S
    let_go = onset + TWIST_S
    twist_script = [Act(STAND_S), Act(PRE_TWIST_S, True), Act(TWIST_S, True, twist=twist),
                    Act(AFTER_TWIST_S, True)]
    full = gen(user).run(twist_script)
    third = gen(user).run([dataclasses.replace(a, twist=a.twist / 3.0) for a in twist_script])
    from_start = gen(user).run([Act(STAND_S), Act(TWIST_S, True, twist=twist),
                                Act(AFTER_TWIST_S, True)])
    walk = gen(user).run([Act(STAND_S), Act(FAULT_WALK_S, True, (0.0, lean)),
                          Act(FAULT_STAND_S)])
    t_fault = STAND_S + FAULT_AFTER_S
    h0, h1, before, ramping, after = RAMP
    ramp = Gait(user, (h0, h1, STAND_S + before, STAND_S + before + ramping)).run(
        [Act(STAND_S), Act(before + ramping + after, True)])
    heavy = [Gait(dataclasses.replace(user, share_right=s), right_half=s).run(
        [Act(STAND_S), Act(20.0, True), Act(2.0)]) for s in (HEAVY, 1.0 - HEAVY)]
    sway = Swaying(user).run([Act(STAND_S + STAND_LONG_S)])
    creep = creeping(gen(user).run([Act(STAND_S + STAND_LONG_S)]), seed)

    out: dict = {"seed": seed, "stride_hz": user.stride_hz,
                 "twist_target_s": max(1.0, 1.5 / user.stride_hz)}
    target = out["twist_target_s"]
    for mode, calibrated in WAYS:
        c = cal if calibrated else None

        def est(rows: Rows, m: str = mode, c: Calibration | None = c) -> list[RigFrame]:
            return list(estimate_rows(rows, calibration=c, mode=m))

        v: dict[str, float] = {}
        lf = {k: est(r) for k, r in lean_rows.items()}
        v["lean_fwd"] = stop_overrun_m(lf["fwd"], t_lean_end)
        v["lean_back"] = stop_overrun_m(lf["back"], t_lean_end)
        v["lean_side"] = max(stop_overrun_m(lf["right"], t_lean_end),
                             stop_overrun_m(lf["left"], t_lean_end))
        v["lean_travel"] = min(along_m(lf[k], STAND_S, t_lean_end, d) for k, d in leans.items())
        ff, tf, sf = est(full), est(third), est(from_start)
        v["let_go"] = max(max_turn_deg(ff, let_go), max_turn_deg(tf, let_go),
                          max_turn_deg(sf, STAND_S + TWIST_S))
        v["let_go_1s"] = max(max_turn_deg(ff, let_go + LET_GO_SETTLE_S),
                             max_turn_deg(tf, let_go + LET_GO_SETTLE_S),
                             max_turn_deg(sf, STAND_S + TWIST_S + LET_GO_SETTLE_S))
        v["twist_first"] = _or_never(turn_first_s(ff, onset, sign))
        v["twist_first_ratio"] = v["twist_first"] / target
        v["twist_start"] = _or_never(turn_first_s(sf, STAND_S, sign))
        v["twist_start_ratio"] = v["twist_start"] / target
        r_full = rate_deg_s(ff, onset + RATE_FROM_S, let_go, sign)
        r_third = rate_deg_s(tf, onset + RATE_FROM_S, let_go, sign)
        v["rate_full"], v["rate_third"] = r_full, r_third
        v["rate_ratio"] = r_third / r_full if r_full >= NO_TURN_DEG_S else math.inf
        v["third_still"] = float(r_third < NO_TURN_DEG_S)
        for kind, flagged in FAULTS:
            key = f"{kind}_{'flagged' if flagged else 'unflagged'}"
            per_cell = [max_turn_deg(est(faulty(walk, k, kind, flagged, t_fault)), t_fault)
                        for k in range(SLIPPERS.n)]
            v[key] = max(per_cell)
            for k, turn in enumerate(per_cell):
                v[f"{key}_{k}"] = turn
        rf = est(ramp)
        v["ramp_travel"], v["ramp_turn"] = stop_overrun_m(rf, STAND_S), max_turn_deg(rf, STAND_S)
        hf = [est(r) for r in heavy]
        v["heavy_travel"] = max(stop_overrun_m(f, STAND_S) for f in hf)
        v["heavy_turn"] = max(max_turn_deg(f, STAND_S) for f in hf)
        for name, rows in (("sway", sway), ("creep", creep)):
            fr = est(rows)
            v[f"{name}_travel"], v[f"{name}_turn"] = (stop_overrun_m(fr, STAND_S),
                                                      max_turn_deg(fr, STAND_S))
        out[_way(mode, calibrated)] = v
    return out


def _way(mode: str, calibrated: bool) -> str:
    return f"{mode}, {'walk cal' if calibrated else 'no cal'}"


# -- the table ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Row:
    key: str
    label: str
    target: float | None
    worse: str          # "above": larger is worse; "below": smaller is worse
    unit: str
    inf: str = "never"  # how an infinite value reads

    def meets(self, value: float) -> bool:
        if self.target is None:
            return True
        return value <= self.target if self.worse == "above" else value >= self.target


ROWS: tuple[Row, ...] = (
    Row("lean_fwd", "1 forward lean ends, stepping on: travel after", 0.15, "above", "m"),
    Row("lean_back", "1 backward lean ends, stepping on: travel after", 0.15, "above", "m"),
    Row("lean_side", "1 sideways lean ends (R/L), stepping on: travel after", 0.15, "above",
        "m"),
    Row("lean_travel", "1 (info) travel during the 4 s lean, its way, least of 4", None,
        "below", "m"),
    Row("let_go", "2 twist let go, stepping on: turn after the let-go", 5.0, "above", "deg"),
    Row("let_go_1s", "2 (info) the same from 1 s after the let-go (evaluate's)", None,
        "above", "deg"),
    Row("twist_first", "3 twist while stepping: first 10 deg after onset", None, "above", "s"),
    Row("twist_first_ratio", "3 ... over the user's max(1 s, 1.5 strides)", 1.0, "above", ""),
    Row("twist_start", "3 twist from the first step: first 10 deg", None, "above", "s"),
    Row("twist_start_ratio", "3 ... over the user's max(1 s, 1.5 strides)", 1.0, "above", ""),
    Row("rate_ratio", "4 turn rate, third of the twist / full twist", 0.6, "above", "",
        inf="no turn"),
    Row("rate_full", "4 (info) full twist turn rate", None, "below", "deg/s"),
    Row("rate_third", "4 (info) third of the twist turn rate", None, "below", "deg/s"),
    Row("dead_unflagged", "5 a cell dies (0 kg), not flagged: turn", 10.0, "above", "deg"),
    Row("dead_flagged", "5 a cell dies (0 kg), flagged: turn", 10.0, "above", "deg"),
    Row("rail_unflagged", "5 a cell rails (400 kg), not flagged: turn", 10.0, "above", "deg"),
    Row("rail_flagged", "5 a cell rails (400 kg), flagged: turn", 10.0, "above", "deg"),
    Row("ramp_travel", "6 cadence 0.6 -> 1.4 strides/s in place: travel", 0.3, "above", "m"),
    Row("ramp_turn", "6 cadence 0.6 -> 1.4 strides/s in place: turn", 5.0, "above", "deg"),
    Row("heavy_travel", "6 one foot 65/35, stepping in place: travel", 0.3, "above", "m"),
    Row("heavy_turn", "6 one foot 65/35, stepping in place: turn", 5.0, "above", "deg"),
    Row("sway_travel", "6 standing 60 s, postural sway: travel", 0.3, "above", "m"),
    Row("sway_turn", "6 standing 60 s, postural sway: turn", 5.0, "above", "deg"),
    Row("creep_travel", "6 standing 60 s, cells creeping: travel", 0.3, "above", "m"),
    Row("creep_turn", "6 standing 60 s, cells creeping: turn", 5.0, "above", "deg"),
)


def _fmt(v: float, inf: str = "never") -> str:
    if math.isinf(v):
        return inf
    return f"{v:.3f}" if abs(v) < 10 else f"{v:.1f}"


def _worst(row: Row, values: Sequence[float]) -> float:
    return max(values) if row.worse == "above" else min(values)


def _arg_worst(row: Row, users: Sequence[dict], way: str) -> str:
    """The seed of the worst user ("-" when every user has the same value)."""
    if len({u[way][row.key] for u in users}) == 1:
        return "-"
    pick: Callable[..., dict] = max if row.worse == "above" else min
    return str(pick(users, key=lambda u: u[way][row.key])["seed"])


def _table_rows(users: Sequence[dict]) -> list[tuple[str, str, list[str], str, str]]:
    """(label, target, "worst / median" per way, worst users, met) per row."""
    ways = [_way(m, c) for m, c in WAYS]
    out = []
    for row in ROWS:
        cells = []
        for w in ways:
            vals = [u[w][row.key] for u in users]
            cells.append(f"{_fmt(_worst(row, vals), row.inf)} / "
                         f"{_fmt(statistics.median(vals), row.inf)}")
        if row.target is None:
            target, met = "-", ""
        else:
            op = "<=" if row.worse == "above" else ">="
            target = f"{op} {row.target:g}{' ' + row.unit if row.unit else ''}"
            met = " / ".join("yes" if row.meets(_worst(row, [u[w][row.key] for u in users]))
                             else "MISSED" for w in ways[:2])
        who = " / ".join(_arg_worst(row, users, w) for w in ways[:2])
        unit = f" ({row.unit})" if row.unit and row.target is None else ""
        out.append((row.label + unit, target, cells, who, met))
    return out


def table(users: Sequence[dict]) -> str:
    ways = [_way(m, c) for m, c in WAYS]
    rows = _table_rows(users)
    width = max(len(r[0]) for r in rows)
    head = (f"{'row (worst / median over users)':{width}s} {'target':>9s} "
            + " ".join(f"{w:>17s}" for w in ways) + "  worst user  met (improved)")
    lines = [head, "-" * len(head)]
    for label, target, cells, who, met in rows:
        lines.append(f"{label:{width}s} {target:>9s} " + " ".join(f"{c:>17s}" for c in cells)
                     + f"  {who:>10s}  {met}")
    return "\n".join(lines)


def markdown(users: Sequence[dict]) -> str:
    ways = [_way(m, c) for m, c in WAYS]
    lines = ["| row | target | " + " | ".join(ways)
             + " | worst user (improved: walk cal / no cal) | met (improved: walk cal / no cal) |",
             "|---" * (len(ways) + 4) + "|"]
    for label, target, cells, who, met in _table_rows(users):
        lines.append(f"| {label} | {target} | " + " | ".join(cells) + f" | {who} | {met} |")
    return "\n".join(lines)


def twist_per_user(users: Sequence[dict]) -> str:
    ways = [_way(m, c) for m, c in WAYS]
    lines = ["row 3 per user: first 10 deg (s) and its ratio to max(1 s, 1.5 / stride_hz), "
             "while stepping | from the first step",
             f"{'user':>4s} {'strides/s':>9s} {'target':>6s}  "
             + "  ".join(f"{w:>27s}" for w in ways)]
    for u in users:
        cells = []
        for w in ways:
            v = u[w]
            cells.append(f"{_fmt(v['twist_first']):>5s} ({_fmt(v['twist_first_ratio']):>5s}) | "
                         f"{_fmt(v['twist_start']):>5s} ({_fmt(v['twist_start_ratio']):>5s})")
        lines.append(f"{u['seed']:4d} {u['stride_hz']:9.2f} {u['twist_target_s']:6.2f}  "
                     + "  ".join(f"{c:>27s}" for c in cells))
    still = ", ".join(f"{w}: {sum(int(u[w]['third_still']) for u in users)}" for w in ways)
    lines.append(f"row 4: users whose third of the twist does not turn (< {NO_TURN_DEG_S:g} "
                 f"deg/s): {still}")
    return "\n".join(lines)


def faults_per_cell(users: Sequence[dict]) -> str:
    ways = [_way(m, c) for m, c in WAYS]
    names = [f"{k} {'fl.' if f else 'unfl.'}" for k, f in FAULTS]
    lines = ["row 5 per cell: worst turn over users (deg), "
             + ", ".join(names) + " under each way"]
    lines.append(f"{'cell':24s} " + "  ".join(f"{w:>27s}" for w in ways))
    for k in range(SLIPPERS.n):
        cells = []
        for w in ways:
            vals = []
            for kind, flagged in FAULTS:
                key = f"{kind}_{'flagged' if flagged else 'unflagged'}_{k}"
                vals.append(_fmt(max(u[w][key] for u in users)))
            cells.append(" ".join(f"{x:>6s}" for x in vals))
        name = f"{SLIPPERS.names[k]} {SLIPPERS.label(k)}"
        lines.append(f"{name:24s} " + "  ".join(f"{c:>27s}" for c in cells))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--users", type=int, default=12)
    ap.add_argument("--first-user", type=int, default=1)
    ap.add_argument("--processes", type=int, default=2, choices=(1, 2))
    ap.add_argument("--markdown", action="store_true", help="also print the table as markdown")
    a = ap.parse_args()
    seeds = list(range(a.first_user, a.first_user + a.users))
    started = time.perf_counter()
    if a.processes == 1:
        users = [one_user(s) for s in seeds]
    else:
        with Pool(a.processes) as pool:
            users = pool.map(one_user, seeds, chunksize=1)
    elapsed = time.perf_counter() - started
    print(f"users {seeds[0]}-{seeds[-1]}; turn threshold {TURN_FIRST_DEG:g} deg; "
          f"Python {platform.python_version()}, {platform.machine()}")
    print(table(users))
    print()
    print(twist_per_user(users))
    print()
    print(faults_per_cell(users))
    if a.markdown:
        print()
        print(markdown(users))
    print(f"\ntook {elapsed:.0f} s with {a.processes} processes")


if __name__ == "__main__":
    main()

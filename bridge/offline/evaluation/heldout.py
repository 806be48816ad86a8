"""Issue 16's held-out rows: each mode on what it was not tuned on, worst case first.

Two kinds of data, neither of which any constant of the estimator was fitted to:

- **a randomised population** of simulated users from the second load generator
  (``bridge/loadgen.py``): every user draws its own cadence, roll-over, asymmetry, cell gains,
  drift, noise and slipper disturbances, and first calibrates as a new user does since issue 30
  (``first_run_calibration``: standing, then 12 s of walking in place, learned by the
  estimator's own learner as ``calibrate`` does), then runs the cases below;
- **the real records** in subject-disjoint folds (``folds.py``): the prior is fitted on *tune*;
  *report* is what it has never seen. A record has no standing and no walk in place: its first
  ``REAL_WALK_S`` of walking straight serve as the walk calibration (the baseline is its first
  2 s, as ``replay`` takes it), and the rows are measured from there on.

Every row is the worst case over its data, beside its target.
"""

from __future__ import annotations

import dataclasses
import math
import random
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bridge.core.calibration import Calibration
from bridge.core.frames import RigFrame
from bridge.core.i18n import _
from bridge.core.layout import SLIPPERS
from bridge.estimator.improved import ImprovedEstimator
from bridge.offline.evaluation.suite import (
    _at,
    _xz,
    onsets,
    start_lag_s,
    stop_overrun_m,
    turn_first_s,
)
from bridge.offline.loadgen import Act, Disturbance, LoadGenerator, User, draw_user
from bridge.offline.replay import estimate_rows

STAND_S = 2.5
TWIST_S = 6.0
# A twist let go still ends the step in flight (a step of the slowest cadence, 0.5 strides/s,
# lasts 1 s); after that the stepping must go straight on.
LET_GO_SETTLE_S = 1.0
CONTACT_FRACTION = 0.10     # issue 16's reference: a foot's total above 10 % of body weight
DEFAULT_USERS = 12
WALK_S = 12.0               # the calibration's walk (calibration/capture.py's CAPTURE_S)
REAL_WALK_S = 20.0          # a real record's first walking, taken as its walk calibration


@dataclass(frozen=True)
class Row:
    key: str
    label: str
    target: float
    worse: str          # "above": larger is worse; "below": smaller is worse
    unit: str
    real: bool = False  # measured on the real records (else on the population)

    def meets(self, value: float) -> bool:
        return value <= self.target if self.worse == "above" else value >= self.target


ROWS: tuple[Row, ...] = (
    Row("common_wobble_turn", "backward 12 s, both heels wobbling together: false turn",
        3.0, "above", "deg"),
    Row("common_wobble_side", "same walk: sideways travel / backward travel", 0.15, "above",
        ""),
    Row("own_wobble_turn", "backward 12 s, each heel wobbling on its own: false turn", 3.0,
        "above", "deg"),
    Row("toe_turn", "forward 12 s, toes pressing sideways on their own: false turn", 3.0,
        "above", "deg"),
    Row("twist_first", "a twist while stepping: first 10 deg", 1.0, "above", "s"),
    # issue 16: "turning works from the first step"
    Row("twist_from_start", "a twist from the first step: first 10 deg", 1.0, "above", "s"),
    # a twist that ends is the end of a turn: the stepping after it goes straight on
    Row("twist_let_go", "a twist let go, stepping on: turn 1-2 s after", 3.0, "above", "deg"),
    Row("start_after_liftoff", "start of walking: first 10 cm of travel after the first "
        "lift-off", 0.06, "above", "s"),
    Row("in_place_travel", "stepping in place 20 s: travel", 0.10, "above", "m"),
    Row("real_drift", "real walks: heading drift", 5.0, "above", "deg/min", True),
    Row("real_side", "real walks: sideways travel / forward travel", 0.2, "above", "", True),
    Row("real_contact", "real walks: contact vs total > 10 % body weight", 0.97, "below", "",
        True),
    Row("real_touch_lag", "real walks: touch-down lag, median", 0.02, "above", "s", True),
)


LEGEND = """\
data: "population of N": the worst over N simulated users of the second load generator, each
with its own cadence, roll-over, asymmetry, cell gains, drift, noise and disturbances, each
calibrated first as a new user is (standing, then 12 s of walking in place); "real,
tune/report fold": the worst over the real gaitpdb walks of that fold (the prior is fitted on
tune only; each record's first 20 s are its walk calibration and are not measured). "never":
it did not happen within the case. A row whose last mode misses its target says so."""


def _frames(rows: Sequence[tuple[float, Sequence[float]]], mode: str,
            calibration: Calibration | None = None) -> list[RigFrame]:
    return list(estimate_rows(rows, calibration, mode=mode))


def walk_calibration(rows: Sequence[tuple[float, Sequence[float]]]) -> Calibration:
    """The calibration ``rows`` give as a first run's walk: the standing baseline of their
    first 2 s, and the gait the improved estimator's learner takes from all of them
    (``walk_calibration=True``, as ``calibrate`` runs it)."""
    made: list[ImprovedEstimator] = []

    def factory(cal: Calibration, params: object) -> ImprovedEstimator:
        made.append(ImprovedEstimator(cal, params, walk_calibration=True))  # type: ignore[arg-type]
        return made[-1]

    for _rig in estimate_rows(rows, factory=factory):
        pass
    return dataclasses.replace(made[0].calibration, gait=made[0].gait_profile())


def first_run_calibration(user: User) -> Calibration:
    """Population user ``user``'s first run: standing, then the walk in place, then standing."""
    return walk_calibration(LoadGenerator(user).run([Act(STAND_S), Act(WALK_S, True),
                                                     Act(1.5)]))


def max_turn_deg(frames: Sequence[RigFrame], t0: float) -> float:
    """The largest heading change from ``t0`` on (deg)."""
    h0 = _at(frames, t0).heading_deg
    return max(abs(f.heading_deg - h0) for f in frames if f.t_s >= t0)


def travel_ratio(frames: Sequence[RigFrame], t0: float, along: tuple[float, float],
                 signed: bool = True) -> float:
    """Sideways over along-track travel from ``t0`` to the end.

    ``signed``: the travel must go the way ``along`` says (inf when it went less than 5 cm that
    way). Otherwise (the real walks, whose baseline is their own first 2 s of walking, so that
    forward and backward are both what a walk may read) the along-track distance counts either
    way, and a walk that went nowhere at all (under 5 cm both ways) has no sideways travel: 0.
    """
    x0, z0 = _xz(_at(frames, t0))
    x1, z1 = _xz(frames[-1])
    dx, dz = x1 - x0, z1 - z0
    a = dx * along[0] + dz * along[1]
    s = abs(-dx * along[1] + dz * along[0])
    if not signed:
        a = abs(a)
        if a <= 0.05 and s <= 0.05:
            return 0.0
    return s / a if a > 0.05 else math.inf


def _or_never(seconds: float | None) -> float:
    return math.inf if seconds is None else seconds


def first_liftoff_s(rows: Sequence[tuple[float, Sequence[float]]], t0: float,
                    mass_kg: float) -> float:
    """When the first foot's total falls below the contact reference after ``t0``."""
    for t, v in rows:
        if t >= t0 and min(sum(v[k] for k in f) for f in SLIPPERS.feet) < (
                CONTACT_FRACTION * mass_kg):
            return t - t0
    return math.inf


# -- the randomised population ----------------------------------------------------------------
Script = tuple[list[Act], tuple[Disturbance, ...]]


@dataclass(frozen=True)
class UserCases:
    """One population user's draws and the scripts of its cases (what ``population`` runs)."""

    user: User
    twist: float                    # + right; its sign alternates with the seed
    direction: tuple[float, float]  # of the start's lean (u right, v forward)
    runs: dict[str, Script]


def user_cases(seed: int) -> UserCases:
    """The cases of population user ``seed``: the same draws, in the same order, every time
    (the benchmarks that look closer at one row take them from here)."""
    user = draw_user(seed)
    rng = random.Random(seed * 613 + 1)
    lean = rng.uniform(0.25, 0.45)
    wobble = Disturbance("heel", rng.uniform(0.06, 0.2), rng.uniform(3.0, 10.0), True)
    toe = Disturbance("toe", rng.uniform(0.06, 0.2), rng.uniform(3.0, 10.0), False)
    twist = (1.0 if seed % 2 else -1.0) * rng.uniform(0.04, 0.10)
    angle = rng.uniform(0, 2 * math.pi)
    direction = (math.sin(angle), math.cos(angle))
    return UserCases(user, twist, direction, case_scripts(lean, twist, wobble, toe, direction))


def case_scripts(lean: float, twist: float, wobble: Disturbance, toe: Disturbance,
                 direction: tuple[float, float]) -> dict[str, Script]:
    """The population's cases for a user who leans ``lean`` and twists ``twist``: each
    case's script and its disturbances, by name (what ``measure`` reads of each)."""
    back = [Act(STAND_S), Act(12.0, True, (0.0, -lean)), Act(3.0)]
    return {
        "common": (back, (wobble,)),
        "own": (back, (Disturbance(wobble.pair, wobble.amp, wobble.hz, False),)),
        "toe": ([Act(STAND_S), Act(12.0, True, (0.0, lean)), Act(3.0)], (toe,)),
        "twist": ([Act(STAND_S), Act(2.0, True), Act(TWIST_S, True, twist=twist),
                   Act(2.0, True)], ()),
        "twist from start": ([Act(STAND_S), Act(TWIST_S, True, twist=twist),
                              Act(2.0, True)], ()),
        "start": ([Act(STAND_S), Act(3.0, True, (lean * direction[0],
                                                 lean * direction[1])), Act(2.0)], ()),
        "in place": ([Act(STAND_S), Act(20.0, True)], ()),
    }


def measure(name: str, fr: Sequence[RigFrame], feet: Sequence[tuple[float, Sequence[float]]],
            mass_kg: float, direction: tuple[float, float], sign: float
            ) -> list[tuple[str, float]]:
    """The rows case ``name`` (of ``case_scripts``) gives, as (row key, value): ``fr`` its
    estimate, ``feet`` its feet's loads (the slippers' cells), ``sign`` the twist's."""
    if name == "common":
        return [("common_wobble_turn", max_turn_deg(fr, STAND_S)),
                ("common_wobble_side", travel_ratio(fr, STAND_S, (0.0, -1.0)))]
    if name == "own":
        return [("own_wobble_turn", max_turn_deg(fr, STAND_S))]
    if name == "toe":
        return [("toe_turn", max_turn_deg(fr, STAND_S))]
    if name == "twist":
        return [("twist_first", _or_never(turn_first_s(fr, STAND_S + 2.0, sign))),
                ("twist_let_go", max_turn_deg(fr, STAND_S + 2.0 + TWIST_S + LET_GO_SETTLE_S))]
    if name == "twist from start":
        return [("twist_from_start", _or_never(turn_first_s(fr, STAND_S, sign))),
                ("twist_let_go", max_turn_deg(fr, STAND_S + TWIST_S + LET_GO_SETTLE_S))]
    if name == "start":
        lift = first_liftoff_s(feet, STAND_S, mass_kg)
        return [("start_after_liftoff", _or_never(start_lag_s(fr, STAND_S, direction)) - lift)]
    # the farthest the travel gets from where the stepping started
    return [("in_place_travel", stop_overrun_m(fr, STAND_S))]


def population(modes: Iterable[str], users: int = DEFAULT_USERS, first_seed: int = 1,
               progress: Callable[[str], None] | None = None) -> dict[str, dict[str, list[Any]]]:
    """Every population row's values per mode: {mode: {row key: [value per user]}}."""
    modes = tuple(modes)
    out: dict[str, dict[str, list[Any]]] = {m: {} for m in modes}

    def put(mode: str, key: str, value: float) -> None:
        out[mode].setdefault(key, []).append(value)

    for seed in range(first_seed, first_seed + users):
        case = user_cases(seed)
        user, direction, runs = case.user, case.direction, case.runs
        sign = math.copysign(1.0, case.twist)
        cal = first_run_calibration(user)
        for name, (script, dist) in runs.items():
            rows = LoadGenerator(user, dist).run(script)
            for mode in modes:
                fr = _frames(rows, mode, cal)
                for key, value in measure(name, fr, rows, user.mass_kg, direction, sign):
                    put(mode, key, value)
        if progress is not None:
            progress(_("user {seed}: {rate:.2f} strides/s, {kg:.0f} kg").format(
                seed=seed, rate=user.stride_hz, kg=user.mass_kg))
    return out


# -- the real records -----------------------------------------------------------------------
def real_record(path: Path, mode: str) -> dict[str, float]:
    from bridge.offline.gaitpdb import load_record

    rec = load_record(path)
    rows = rec.rows()
    t0 = rows[0][0] + REAL_WALK_S
    cal = walk_calibration([r for r in rows if r[0] < t0])
    every = _frames(rows, mode, cal)
    frames = [f for f in every if f.t_s >= t0]
    minutes = (frames[-1].t_s - frames[0].t_s) / 60.0
    drift = max_turn_deg(frames, frames[0].t_s) / minutes
    side = travel_ratio(frames, frames[0].t_s, (0.0, 1.0), signed=False)
    agree, lags = [], []
    skip = len(every) - len(frames)
    for foot, total in (("r", rec.total_right_kg), ("l", rec.total_left_kg)):
        ours = np.array([getattr(f, f"contact_{foot}") for f in frames])
        ref = total[skip:] > CONTACT_FRACTION * rec.mass_kg
        agree.append(float(np.mean(ours == ref)))
        mine = onsets(ours)
        for i in onsets(ref):
            j = np.searchsorted(mine, i - 5)     # ours may come a little early
            if j < len(mine) and abs(mine[j] - i) < 30:
                lags.append((mine[j] - i) / 100.0)
    return {"real_drift": drift, "real_side": side, "real_contact": min(agree),
            "real_touch_lag": float(np.median(lags)) if lags else math.inf}


def real(modes: Iterable[str], fold_records: dict[str, list[Path]],
         progress: Callable[[str], None] | None = None) -> dict[str, dict[str, dict[str, Any]]]:
    """{fold: {mode: {row key: [value per record]}}}."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for fold, paths in fold_records.items():
        out[fold] = {m: {} for m in modes}
        for p in paths:
            for mode in modes:
                for k, v in real_record(p, mode).items():
                    out[fold][mode].setdefault(k, []).append(v)
            if progress is not None:
                progress(f"{fold}: {p.stem}")
    return out


def worst(row: Row, values: Sequence[float]) -> float:
    return max(values) if row.worse == "above" else min(values)


def held_out_table(pop: dict[str, dict[str, list[Any]]],
                   real_folds: dict[str, dict[str, dict[str, Any]]],
                   modes: Sequence[str], users: int, first_seed: int = 1
                   ) -> tuple[str, bool]:
    """The rows, worst case per mode and data, with the targets; and whether the last mode
    meets every target."""
    pop_name = (f"population of {users}" if first_seed == 1
                else f"users {first_seed}-{first_seed + users - 1}")
    lines = []
    all_met = True
    width = 62
    lines.append(f"{'held-out row, worst case':{width}s} {'target':>10s}  "
                 + "  ".join(f"{m:>10s}" for m in modes) + "  data")
    lines.append("-" * (len(lines[0]) + 12))
    for row in ROWS:
        sources = ([(fold, real_folds[fold]) for fold in real_folds] if row.real
                   else [(pop_name, pop)])
        for name, data in sources:
            vals = []
            for m in modes:
                v = data.get(m, {}).get(row.key, [])
                vals.append(worst(row, v) if v else None)
            if all(v is None for v in vals):
                continue
            last = vals[-1]
            ok = last is not None and row.meets(last)
            all_met = all_met and ok
            op = "<=" if row.worse == "above" else ">="
            target = f"{op} {row.target:g}{(' ' + row.unit) if row.unit else ''}"
            label = f"real, {name} fold" if row.real else name
            lines.append(f"{row.label:{width}s} {target:>10s}  "
                         + "  ".join(_fmt(v) for v in vals)
                         + f"  {label}{'' if ok else '  (target missed)'}")
    return "\n".join(lines), all_met


def _fmt(v: float | None) -> str:
    if v is None:
        return f"{'-':>10s}"
    if math.isinf(v):
        return f"{'never':>10s}"
    return f"{v:10.3f}" if abs(v) < 10 else f"{v:10.1f}"

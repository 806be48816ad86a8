"""The held-out population on a balance board (issue 34, part 3): the second load generator's
users (``loadgen.py``, written apart from ``sim_model.py``) each put on a board drawn at
random, and the board's rows measured against the slippers' targets.

What each user draws, beyond ``draw_user``'s feet: where the feet stand on the board (0.42-0.75
of the cells' half span, 18-32 cm apart), how much of the load's spread the plate passes (its
warp, 0-1: no document gives a real board's), each cell's factory calibration error (+-2 %), how
far each foot moves fore-aft in the board's turning gesture (0.2-0.4 half-foot, the feet
differing by up to +-30 %) and how far the user leans to walk (0.6-0.95 half-foot within the
feet, the slippers' generator's reach). Each calibrates first as a new board user does
(standing, then 12 s of walking in place, learned by the estimator's own learner), then runs
the cases. None of these draws, nor the generator, tuned anything: the board's two levels
were fitted on the real walks' tune fold (studies/board_levels.py).
"""

from __future__ import annotations

import dataclasses
import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bridge.core.calibration import Calibration
from bridge.core.frames import RigFrame
from bridge.core.i18n import _
from bridge.core.layout import BOARD
from bridge.core.plate import USER_STANCE, Plate
from bridge.estimator.improved import ImprovedEstimator
from bridge.estimator.improved_params import ImprovedParams
from bridge.offline.evaluation.heldout import (
    REAL_WALK_S,
    ROWS,
    STAND_S,
    WALK_S,
    Row,
    case_scripts,
    max_turn_deg,
    measure,
)
from bridge.offline.evaluation.suite import (
    SUITE,
    Result,
    run_case,
)
from bridge.offline.loadgen import Act, Disturbance, LoadGenerator, User, draw_user
from bridge.offline.replay import estimate_rows

DEFAULT_USERS = 12
WARPS = (0.0, 0.5, 1.0)     # a rigid, a middling and a soft board
# the population rows a board is measured on (a twist within a foot reads nothing on a board,
# so the wobbling heel and the pressing toes stay in as false-turn checks)
BOARD_ROWS: tuple[Row, ...] = tuple(r for r in ROWS if not r.real and r.key != "own_wobble_turn")

Rows = list[tuple[float, Sequence[float]]]


@dataclass(frozen=True)
class BoardUser:
    """One population user on a board: the feet, the board, and the gestures."""

    user: User
    plate: Plate
    gains: tuple[float, float, float, float]
    fore_aft: tuple[float, float]       # each foot's fore-aft move per unit of twist
    lean: float
    twist: float                        # + right: its sign alternates with the seed
    direction: tuple[float, float]      # of the start's lean (u right, v forward)


def board_user(seed: int) -> BoardUser:
    """Population user ``seed`` on its board: the same draws every time."""
    rng = random.Random(seed * 4409 + 17)
    u = rng.uniform
    g, a = u(0.2, 0.4), u(-0.3, 0.3)
    angle = u(0, 2 * math.pi)
    return BoardUser(
        user=draw_user(seed), plate=Plate(u(0.42, 0.75), u(0.0, 1.0)),
        gains=(u(0.98, 1.02), u(0.98, 1.02), u(0.98, 1.02), u(0.98, 1.02)),
        fore_aft=(-g * (1.0 + a), g * (1.0 - a)), lean=u(0.6, 0.95),
        twist=1.0 if seed % 2 else -1.0, direction=(math.sin(angle), math.cos(angle)))


def board_rows(bu: BoardUser, script: list[Act], disturbances: tuple[Disturbance, ...] = ()
               ) -> tuple[Rows, Rows]:
    """(the board's rows, the feet's own rows) of ``script``."""
    feet: Rows = list(LoadGenerator(bu.user, disturbances, fore_aft_twist=bu.fore_aft)
                      .run(script))
    board: Rows = [(t, tuple(c * k for c, k in zip(bu.plate.from_feet(v), bu.gains, strict=True)))
             for t, v in feet]
    return board, feet


def first_run_calibration(bu: BoardUser) -> Calibration:
    """The user's first run on the board: standing, the walk in place, standing again."""
    rows, _feet = board_rows(bu, [Act(STAND_S), Act(WALK_S, True), Act(1.5)])
    made: list[ImprovedEstimator] = []

    def learner(cal: Calibration, params: object) -> ImprovedEstimator:
        made.append(ImprovedEstimator(cal, params, walk_calibration=True))  # type: ignore[arg-type]
        return made[-1]

    for _rig in estimate_rows(rows, factory=learner, layout=BOARD):
        pass
    return dataclasses.replace(made[0].calibration, gait=made[0].gait_profile())


def _frames(rows: Rows, cal: Calibration) -> list[RigFrame]:
    return list(estimate_rows(rows, cal, layout=BOARD))


def population(users: int = DEFAULT_USERS, first_seed: int = 1,
               progress: Callable[[str], None] | None = None) -> dict[str, list[Any]]:
    """Every board row's values: {row key: [value per user]}."""
    out: dict[str, list[Any]] = {}

    def put(key: str, value: float) -> None:
        out.setdefault(key, []).append(value)

    for seed in range(first_seed, first_seed + users):
        bu = board_user(seed)
        cal = first_run_calibration(bu)
        rng = random.Random(seed * 613 + 1)
        wobble = Disturbance("heel", rng.uniform(0.06, 0.2), rng.uniform(3.0, 10.0), True)
        toe = Disturbance("toe", rng.uniform(0.06, 0.2), rng.uniform(3.0, 10.0), False)
        runs = case_scripts(bu.lean, bu.twist, wobble, toe, bu.direction)
        for name, (script, dist) in runs.items():
            if name == "own":       # a twist within a foot, read by nothing on a board
                continue
            rows, feet = board_rows(bu, script, dist)
            fr = _frames(rows, cal)
            for key, value in measure(name, fr, feet, bu.user.mass_kg, bu.direction,
                                      bu.twist):
                put(key, value)
        if progress is not None:
            progress(_("board user {seed}: feet {stance:.2f} of the span apart, warp "
                       "{warp:.2f}").format(seed=seed, stance=bu.plate.stance,
                                            warp=bu.plate.warp))
    return out


# -- the real walks through a board -----------------------------------------------------------
def real_walk(path: Path, plate: Plate, improved: ImprovedParams | None = None
              ) -> tuple[float, float, list[float]]:
    """(false turn deg/min, sideways travel m/min, the sideways lean reading frame by frame)
    of one gaitpdb record's feet on ``plate``, walk-calibrated on its first ``REAL_WALK_S`` as
    the slippers' held-out rows are, and measured after it."""
    from bridge.offline.gaitpdb import load_record

    rec = load_record(path)
    rows: Rows = [(t, plate.from_feet(v)) for t, v in rec.rows()]
    t0 = rows[0][0] + REAL_WALK_S
    made: list[ImprovedEstimator] = []

    def learner(cal: Calibration, params: object) -> ImprovedEstimator:
        made.append(ImprovedEstimator(cal, params, improved,  # type: ignore[arg-type]
                                      walk_calibration=True))
        return made[-1]

    for _rig in estimate_rows([r for r in rows if r[0] < t0], factory=learner, layout=BOARD):
        pass
    cal = dataclasses.replace(made[0].calibration, gait=made[0].gait_profile())
    used: list[ImprovedEstimator] = []

    def estimator(cal: Calibration, params: object) -> ImprovedEstimator:
        used.append(ImprovedEstimator(cal, params, improved))  # type: ignore[arg-type]
        return used[-1]

    frames, side = [], []
    for f in estimate_rows(rows, cal, layout=BOARD, factory=estimator):
        if f.t_s >= t0:
            frames.append(f)
            side.append(used[0].lean.reading[0])
    minutes = (frames[-1].t_s - frames[0].t_s) / 60.0
    drift = max_turn_deg(frames, frames[0].t_s) / minutes
    dx = frames[-1].waist.position[0] - frames[0].waist.position[0]
    return drift, abs(dx) / minutes, side


def real(fold_records: dict[str, list[Path]], warps: Sequence[float] = WARPS,
         progress: Callable[[str], None] | None = None) -> str:
    """The worst false turn and sideways travel over each fold's walks on boards of each warp,
    as lines of a table."""
    lines = [_("real walks through a board (walk-calibrated on their first 20 s): worst false "
               "turn (target <= 5 deg/min) and worst sideways travel")]
    for warp in warps:
        for fold, paths in fold_records.items():
            if not paths:
                continue
            got = {}
            for p in paths:
                if progress is not None:
                    progress(_("real walk {name} on a board of warp {warp:.1f}").format(
                        name=p.stem, warp=warp))
                got[p.stem] = real_walk(p, Plate(USER_STANCE, warp))[:2]
            turn = max(abs(v[0]) for v in got.values())
            walk = max(got, key=lambda k: got[k][1])
            lines.append(f"  warp {warp:.1f}  {fold:7s} {turn:6.1f} deg/min  "
                         f"{got[walk][1]:6.2f} m/min ({walk}), {len(paths)} walks")
    return "\n".join(lines)


# -- the suite on simulated boards ---------------------------------------------------------------
def suite(warps: Sequence[float] = WARPS, progress: Callable[[str], None] | None = None
          ) -> list[Result]:
    """Every case of the scenario suite on a simulated board of each warp (the user's feet at
    ``USER_STANCE``), the default estimator after the board's own calibration."""
    out = []
    for warp in warps:
        for case in SUITE:
            if progress is not None:
                progress(_("board of warp {warp:.1f}: {name}").format(warp=warp,
                                                                        name=case.name))
            r = run_case(case, "improved", plate=Plate(USER_STANCE, warp))
            out.append(dataclasses.replace(r, mode=f"warp {warp:.1f}"))
    return out


def table(values: dict[str, list[Any]], users: int) -> str:
    """The board's rows, the worst over the population, beside the targets."""
    lines = [f"{'row':64s} {'worst':>8s} {'target':>8s}  meets"]
    for r in BOARD_ROWS:
        got = values.get(r.key, [])
        if not got:
            continue
        worst = max(got) if r.worse == "above" else min(got)
        shown = "never" if math.isinf(worst) else f"{worst:.3f}"
        lines.append(f"{r.label:64s} {shown:>8s} {r.target:8.3f}  "
                     f"{'yes' if r.meets(worst) else 'NO'}")
    lines.append(_("worst over a population of {n} board users").format(n=users))
    return "\n".join(lines)

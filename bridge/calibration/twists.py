"""The calibration's twist steps: how far each foot twisted (``read_twist``), in kg, where the
layout has a cell at each corner of a foot (eq. 12's diagonal, estimator/cog.py) or only its
toes and its heel (a board: the board's gesture, each foot's fore-aft balance against how it
stood, estimator/stance.py's ``toe_heel_twist``)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from bridge.calibration.steps import BOARD_TWIST_WRONG, TWIST_MESSAGES
from bridge.core.calibration import DEFAULT_TWIST_FRACTION, MIN_TWIST_FRACTION
from bridge.core.errors import CalibrationError
from bridge.core.i18n import _
from bridge.core.layout import MODEL_LEFT, MODEL_RIGHT, SensorLayout
from bridge.estimator.cog import twist
from bridge.estimator.stance import toe_heel_twist

TWIST_MIN_FOOT_FRACTION = 0.4  # both feet stay down while twisting
TWIST_SMOOTH = 5              # samples averaged when finding the twist extreme


def read_twist(layout: SensorLayout, standing: Sequence[float],
               samples_kg: Sequence[Sequence[float]], right: bool
               ) -> tuple[tuple[float, float], bool]:
    """Each foot's twist at the step's extreme, (right foot, left foot) in kg (> 0 for a
    right twist), and whether a board hid it: a board's stiff shell hides most of a twist with
    both feet down (it passes little of the warp, core/plate.py), while whole stances show it
    on any board, so the twist's default size serves and the walk's stances read the turns.
    A CalibrationError, in one line, for a foot that left the ground, a twist too small on
    the slippers, or one read the wrong way."""
    sign = 1.0 if right else -1.0
    to_feet = layout.to_feet
    model = to_feet(standing)
    foot_r, foot_l = sum(model[MODEL_RIGHT]), sum(model[MODEL_LEFT])
    kg = [to_feet(s) for s in samples_kg]
    for s in kg:
        if (sum(s[MODEL_RIGHT]) < TWIST_MIN_FOOT_FRACTION * foot_r
                or sum(s[MODEL_LEFT]) < TWIST_MIN_FOOT_FRACTION * foot_l):
            raise CalibrationError(_("a foot left the ground; keep both feet down while "
                                     "twisting and retry"))
    d = [(_twist_kg(layout, s[MODEL_RIGHT], True, model),
          _twist_kg(layout, s[MODEL_LEFT], False, model)) for s in kg]
    n = max(1, min(TWIST_SMOOTH, len(d)))
    best: tuple[float, float] | None = None
    best_score = -math.inf
    for i in range(len(d) - n + 1):
        dr = sum(x[0] for x in d[i:i + n]) / n
        dl = sum(x[1] for x in d[i:i + n]) / n
        score = sign * (dr / foot_r + dl / foot_l)
        if score > best_score:
            best_score, best = score, (dr, dl)
    assert best is not None
    hidden = False
    for value, right_foot, stand in ((best[0], True, foot_r), (best[1], False, foot_l)):
        if sign * value < MIN_TWIST_FRACTION * stand:
            wrong = sign * value < -MIN_TWIST_FRACTION * stand
            if layout.plate is not None:
                if wrong:
                    raise CalibrationError(_(BOARD_TWIST_WRONG[(right_foot, right)])
                                           .format(kg=value))
                hidden = True
                continue
            raise CalibrationError(_(TWIST_MESSAGES[(right_foot, right, wrong)]).format(
                kg=value))
    if hidden:
        best = (sign * DEFAULT_TWIST_FRACTION * foot_r, sign * DEFAULT_TWIST_FRACTION * foot_l)
    return best, hidden


def _twist_kg(layout: SensorLayout, cells: Sequence[float], right: bool,
              standing: Sequence[float]) -> float:
    """One foot's twist in kg: eq. 12's diagonal where the layout has a cell at each corner of
    a foot; else (a board) the foot's fore-aft balance against how it stood times its
    standing load."""
    if layout.corners:
        return twist(cells)
    stand = standing[MODEL_RIGHT] if right else standing[MODEL_LEFT]
    total, f0 = sum(cells), sum(stand)
    if total <= 1e-6 or f0 <= 1e-6:
        return 0.0
    v = (cells[0] + cells[3] - cells[1] - cells[2]) / total
    v0 = (stand[0] + stand[3] - stand[1] - stand[2]) / f0
    return toe_heel_twist(v - v0, right) * f0

"""What the improved mode learns of a balance board's user in the walk calibration: where the
feet stand on the board (``StanceLearner``; docs/algorithm.md, "On a balance board")."""

from __future__ import annotations

import statistics
from collections.abc import Sequence

from bridge.core.plate import K_X, Plate, feet_x
from bridge.estimator.stance import side_moment

# single-support frames a walk needs before its median says where the feet stand
MIN_FRAMES = 50
MAX_FRAMES = 100_000


class StanceLearner:
    """The sideways centre of pressure |x| of the walk's single supports, where it is the
    support foot's, read with ``plate``."""

    def __init__(self, plate: Plate) -> None:
        self._plate = plate
        self._x: list[float] = []

    def add(self, cells_r: Sequence[float], cells_l: Sequence[float], total_r: float,
            total_l: float) -> None:
        """One single-support frame (the foot model's cells and each foot's total)."""
        if len(self._x) >= MAX_FRAMES:
            return
        side = side_moment(cells_r) + side_moment(cells_l)
        self._x.append(abs(feet_x(self._plate.stance, total_r, total_l, side)))

    def stance(self, side_on: float) -> float | None:
        """Where the user's feet stand, as the estimator reads it (core/plate.py's stance):
        the median |x| less the sideways lean that starts a walk (``side_on``, a foot's side
        units), in the plate's units. A stance read narrower than the user's makes a foot
        carrying a light share read as none (read at 0.40, a real walk's feet at 0.55 counted
        3 steps too many of 96, its light touch-downs split); read at the user's own, a lean
        away from the support foot makes the lifted one seem to carry a share (the simulated
        user leaning 3 cm left lost 3 steps, and never walked). None before ``MIN_FRAMES``."""
        if len(self._x) < MIN_FRAMES:
            return None
        return min(1.0, max(0.2, statistics.median(self._x) - K_X * side_on))

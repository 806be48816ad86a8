"""The improved mode's lean: what both feet agree on sideways and the mean of the feet fore-aft,
through a dead zone per axis (on the first step from standing, one elliptical dead zone for
both, read on how the user stood), and whether a step's lean still holds (docs/algorithm.md,
"improved mode" and "A lean that ends")."""

from __future__ import annotations

import math
from collections.abc import Callable

from bridge.core.plate import K_X, feet_x
from bridge.estimator.improved_foot import Foot, Triple
from bridge.estimator.improved_params import ImprovedParams
from bridge.estimator.stance import COP_V, X_HEEL, X_TOE, minmod, pair_lean


class LeanReader:
    """``reading``: the sideways and fore-aft lean before the dead zones; ``value``: after them
    (0 on an axis inside its dead zone; past it, the whole lean)."""

    def __init__(self, p: ImprovedParams, board: tuple[float, float] | None = None) -> None:
        """``board``: the feet stand on one plate (core/plate.py), whose cells cannot tell a
        foot's sideways balance from the feet's share: (the plate's stance, the body's side as
        the user stood, a foot's side units), and the sideways lean is the body's centre of
        pressure (``body_side_stride``)."""
        self._p = p
        self._board = board
        self.reading = (0.0, 0.0)
        self.value = (0.0, 0.0)
        self._leaning = [False, False]   # sideways, fore-aft

    def update(self, fr: Foot, fl: Foot, rr: Triple, rl: Triple, first_step: bool,
               side_levels: Callable[[bool], tuple[float, float]]) -> None:
        """This frame's lean from each foot's reading (``rr``, ``rl``); ``first_step``: the
        user stood and no stance has ended since (standing, or the first step from it);
        ``side_levels(first_step)``: the sideways lean's start and end levels."""
        p = self._p
        # sideways, what both pairs of both feet agree on: the outward loading of ordinary
        # walking is a mirror image; fore-aft, the mean of the feet
        if first_step:
            # standing, or the first step from it: no stance has shown how this user walks;
            # the lean is what both feet show, each read for as long as it was down (a foot
            # that takes the weight first may roll onto its heel, the other onto its toe)
            ar, al = fr.first_lean(), fl.first_lean()
            if self._board is not None:
                # A board cannot tell a sideways lean from the weight shift that starts a
                # step (the body's centre of pressure moves onto the support foot before the
                # other lifts): read as the standing reading held at the first lift-off, a
                # population user stepping in place travelled 1.4 m. So no sideways lean until
                # a whole stride shows it (``body_side_stride``).
                u = 0.0
            else:
                ur, ul = pair_lean(ar[X_TOE], ar[X_HEEL]), pair_lean(al[X_TOE], al[X_HEEL])
                u = minmod(ur, ul)
            v = minmod(ar[COP_V], al[COP_V])
            self.reading = (u, v)
            # Standing, the reading is the body's centre of pressure, a vector with no walk's
            # wander in it: a lean in any direction starts when it leaves the ellipse of the
            # two levels, and then moves both ways.
            was = self._leaning[0] or self._leaning[1]
            side = side_levels(True)
            a, b = (side[1], p.lean_off) if was else (side[0], p.lean_on)
            lean = math.hypot(u / a, v / b) > 1.0 if a > 0 and b > 0 else False
            self._leaning = [lean, lean]
            self.value = (u, v) if lean else (0.0, 0.0)
            return
        if self._board is not None:
            # against how the user walks straight where the walk calibration taught it; the
            # last reading until both feet have a whole stance
            body = self.body_side_stride(fr, fl)
            u = (self.reading[0] if body is None
                 else body - (fr.offset[X_TOE] + fl.offset[X_TOE]) / (2.0 * K_X))
        else:
            u = minmod(pair_lean(rr[X_TOE], rr[X_HEEL]), pair_lean(rl[X_TOE], rl[X_HEEL]))
            # ... and so does each foot's stance before that one: a real walk's sideways
            # balance wanders from stance to stance, a lean lasts
            prev_r, prev_l = fr.previous_lean, fl.previous_lean
            if prev_r is not None and prev_l is not None:
                u = minmod(u, minmod(prev_r, prev_l))
        v = (rr[COP_V] + rl[COP_V]) / 2.0
        self.reading = (u, v)
        # each axis through its dead zone; past it the step follows the whole lean: a first
        # step as long as the lean asks for, not one shortened by the dead zone
        leaning = self._leaning
        side_on, side_off = side_levels(False)
        sideways = leaning[0] = abs(u) > (side_off if leaning[0] else side_on)
        forward = leaning[1] = abs(v) > (p.lean_off if leaning[1] else p.lean_on)
        self.value = (u if sideways else 0.0, v if forward else 0.0)

    def body_side_stride(self, fr: Foot, fl: Foot) -> float | None:
        """The body's sideways centre of pressure over the last stride (each foot's last
        whole stance), against how the user stood: over a stride the centre of pressure is
        under the centre of mass, or the body would fall that way, so stepping alternates the
        feet and reads nothing, and a lean reads as itself. None until both feet have a whole
        stance."""
        assert self._board is not None
        stance, stood = self._board
        w_r, w_l = fr.stance.side_weight, fl.stance.side_weight
        if w_r <= 0.0 or w_l <= 0.0:
            return None
        side = fr.stance.last_side * w_r + fl.stance.last_side * w_l
        return feet_x(stance, w_r, w_l, side) / K_X - stood

    def holds(self, support: Foot, standing: bool, first_steps: bool) -> bool:
        """Whether the support foot still leans fore-aft as the
        step's lean says: its fore-aft now against the same frame of its last whole stance
        (heel-to-toe roll-over repeats from stance to stance, a lean that ends does not) has not
        fallen by more than ``let_go_share`` of the lean, nor by more than ``lean_off``. True
        while there is nothing to compare: no fore-aft lean, standing or the first steps from
        it, or a stance longer than the last (docs/algorithm.md, "A lean that ends")."""
        lean = self.value[1]
        now, last = support.v_now, support.v_last
        if lean == 0.0 or not now or len(now) > len(last) or standing or first_steps:
            return True
        fell = (last[len(now) - 1] - now[-1]) * math.copysign(1.0, lean)
        return fell <= max(self._p.let_go_share * abs(lean), self._p.lean_off)

"""Cells that fail without the device saying so, and nobody on the slippers, read from the loads.

The device flags a cell that gives no reading, and the source one on the converter's rail
(runtime/cell_health.py). A broken solder joint, a loose connector, a cable that picks up mains
or a cell knocked off its mount give neither: numbers go on arriving, but they do not measure
the foot. Each rule here follows from what four load cells under one rigid sole must do, needs
nothing but the standing loads of the calibration, and is measured in docs/algorithm.md ("Cells
that fail silently"): on every healthy load this project has (the simulator, the second load
generator, the 28 real walks) none fires.

- **Reads nothing.** A rigid sole on four corner cells tilts as a plane, so a cell's load is
  what its two neighbours (the other cell at its end, the other on its side) carry less the
  diagonal one, plus the twist, which moves a few percent of the foot's load (a cell reaches 0
  only with the whole foot on one diagonal). A cell under ``DEAD_SHARE`` of the foot's mean cell
  load where that plane puts at least ``LOADED_SHARE``, for ``DEAD_S`` of stance without once
  reading ``ALIVE_SHARE``, is not under the sole. A lean empties a cell only with one of its
  neighbours (forward: both heels), where the plane puts nothing, so no lean is read as this.
- **Frozen.** A working cell's reading changes every frame (its converter's noise alone is a
  few grams) and by its share whenever its foot lands or lifts. A reading that stays within
  ``FROZEN_EPS_KG`` of itself for ``FROZEN_S`` while the foot's other cells move by half their
  standing load is a number the device repeats. A value near zero is left to "reads nothing":
  a sensor that truly carries nothing may repeat 0 exactly (the real walks' force sensors do,
  from toe-off to forefoot contact).
- **Noisy.** The cells under one sole carry one foot's motion, so a heel strike or a shuffle
  shows in all four at once, and no load under a foot changes faster than its mechanics let
  it. A cell whose frame-to-frame roughness (the mean absolute second difference over
  ``NOISE_TAU_S``) is above ``NOISY_KG``, ``NOISY_RATIO`` times its foot's roughest other cell
  and ``WHITE_RATIO`` times its own mean change per frame is measuring something else.
- **Implausible.** A compression cell cannot pull, nor one corner carry more than
  ``MAX_BODY_SHARE`` of the body's weight: below ``-NEGATIVE_SHARE`` of its standing load (or
  ``NEGATIVE_KG``) or over that, for ``IMPLAUSIBLE_S``, it is wired wrong or drifted off its tare.
- **Nobody on the slippers.** Standing or stepping in place, the whole body's weight is on the
  slippers, give or take its bounce (8-30 %), and one foot is always down. The trusted cells
  carrying less than ``EMPTY_SHARE`` of the standing weight is no stance to read a step from:
  the estimate is ``held`` at once (until ``OCCUPIED_SHARE`` is back), since a body leaving the
  slippers lifts both feet and would read as a leap. Held for ``EMPTY_S`` (longer than a hop)
  is nobody standing (stepped off, or sitting down): ``occupied`` is False.

A flagged cell clears when it reads as a working cell again (a stance with its share, a moving
reading, a calm one, a plausible one). The checks run on the loads as read, never on a fill.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from bridge.core.i18n import _
from bridge.core.layout import SLIPPERS, SensorLayout

DEAD_SHARE = 0.10        # of the foot's mean cell load: "nothing"
LOADED_SHARE = 0.50      # what the plane of its neighbours must put on it
ALIVE_SHARE = 0.25       # a reading this high in stance is a working cell
DEAD_S = 0.30            # of stance under those conditions
STANCE_SHARE = 0.50      # of the foot's standing load: the foot stands
FROZEN_EPS_KG = 0.002    # within this of itself: the same number
FROZEN_S = 0.30
FROZEN_MOVE_SHARE = 0.50     # of the other cells' standing load
ZERO_SHARE = 0.10        # of the cell's standing load: "near zero", left to "reads nothing"
NOISE_TAU_S = 0.5
NOISY_KG = 1.0
NOISY_RATIO = 4.0
WHITE_RATIO = 1.0
NEGATIVE_SHARE = 0.25
NEGATIVE_KG = 2.0
MAX_BODY_SHARE = 1.5
IMPLAUSIBLE_S = 0.20
PLAUSIBLE_S = 2.0        # in range this long (longer than a swing): trusted again
EMPTY_SHARE = 0.30
OCCUPIED_SHARE = 0.50
EMPTY_S = 0.50
MAX_DT_S = 0.1           # a stall counts as this much time, not as the whole gap

REASON_DEAD = "dead"
REASON_FROZEN = "frozen"
REASON_NOISY = "noisy"
REASON_IMPLAUSIBLE = "implausible"



def _planes(layout: SensorLayout) -> tuple[tuple[int, int, int], ...] | None:
    """For each cell, the other cell on its side of its foot, the other at its end, and the
    diagonal one: the plane of the sole through them. None for a layout without a cell at
    each corner of a foot (a balance board): no plane to judge a cell by."""
    if not layout.corners:
        return None
    cells = layout.cells

    def at(k: int, end: int, side: int) -> int:
        (j,) = (j for j, c in enumerate(cells)
                if c.foot == cells[k].foot and c.end == end and c.side == side)
        return j

    return tuple((at(k, -c.end, c.side), at(k, c.end, -c.side), at(k, -c.end, -c.side))
                 for k, c in enumerate(cells))


class _Cell:
    __slots__ = ("dead_s", "frozen_at", "frozen_s", "last", "others_hi", "others_lo",
                 "prev2", "reason", "right_s", "rough", "slope", "wrong_s")

    def __init__(self) -> None:
        self.reason = ""
        self.dead_s = 0.0           # stance time reading nothing
        self.frozen_s = 0.0         # time within FROZEN_EPS_KG of frozen_at
        self.frozen_at = math.nan
        self.others_lo = math.inf   # the foot's other cells' load during the frozen run
        self.others_hi = -math.inf
        self.last = math.nan
        self.prev2 = math.nan
        self.rough = 0.0            # mean absolute second difference (kg)
        self.slope = 0.0            # mean absolute first difference (kg)
        self.wrong_s = 0.0          # time out of the plausible range
        self.right_s = 0.0          # time within it since


class LoadChecks:
    """Frame by frame, the cells the loads show not to measure the foot (``bad``, a mask like
    the device's), why (``reasons``), and whether anybody stands (``occupied``)."""

    def __init__(self, standing_kg: Sequence[float], layout: SensorLayout = SLIPPERS) -> None:
        self.layout = layout
        self.standing = tuple(float(v) for v in standing_kg)
        self.body_kg = sum(self.standing)
        self.feet = layout.feet
        self._plane = _planes(layout)
        self.foot_kg = tuple(sum(self.standing[k] for k in f) for f in self.feet)
        # per cell: the lowest plausible reading, and its foot's other cells' standing load
        self._low = tuple(-max(NEGATIVE_KG, NEGATIVE_SHARE * v) for v in self.standing)
        self._high = MAX_BODY_SHARE * self.body_kg
        self._others_kg = tuple(self.foot_kg[layout.foot_of(k)] - self.standing[k]
                                for k in range(layout.n))
        self._cells = [_Cell() for _k in range(layout.n)]
        self._t: float | None = None
        self._empty_s = 0.0
        self.held = False          # too little weight on the slippers to read a step from
        self.occupied = True       # held for EMPTY_S: nobody stands
        self.bad = 0

    @property
    def reasons(self) -> dict[int, str]:
        return {k: c.reason for k, c in enumerate(self._cells) if c.reason}

    def update(self, loads: Sequence[float], t_s: float, known_bad: int = 0) -> int:
        """One frame's loads (kg, as read); ``known_bad``: the cells the device flags, which
        are neither judged nor counted. Returns ``bad``. (Written for speed: it runs every
        frame, 8-9 us on this VM; docs/performance.md.)"""
        dt = 0.0 if self._t is None else min(MAX_DT_S, max(0.0, t_s - self._t))
        self._t = t_s
        self._occupancy(loads, dt, known_bad | self.bad)
        cells = self._cells
        if self.held:
            for c in cells:              # nothing to judge a cell by; start afresh
                c.last = c.prev2 = math.nan
                c.dead_s = c.frozen_s = 0.0
            return self.bad
        bad = 0
        k_rough = 1.0 - math.exp(-dt / NOISE_TAU_S) if dt > 0 else 0.0
        isfinite = math.isfinite
        plane = self._plane
        for f, foot in enumerate(self.feet):
            total = sum([loads[k] for k in foot])
            mean = total / len(foot)
            standing = total >= STANCE_SHARE * self.foot_kg[f]
            whole = True
            for k in foot:           # first every cell's roughness: the noise rule compares them
                c = cells[k]
                x = loads[k]
                if known_bad >> k & 1 or not isfinite(x):
                    c.reason = ""
                    c.last = c.prev2 = math.nan
                    whole = False
                    continue
                last = c.last
                if c.prev2 == c.prev2:          # not NaN
                    c.rough += (abs(x - 2.0 * last + c.prev2) - c.rough) * k_rough
                    c.slope += (abs(x - last) - c.slope) * k_rough
                c.prev2, c.last = last, x
                if c.reason:
                    whole = False
            if not isfinite(total):
                continue
            # a foot with a cell already known bad has no plane and no sum to judge the others
            # by: only the rules a cell meets alone go on there
            for k in foot:
                c = cells[k]
                if known_bad >> k & 1:
                    continue
                x = loads[k]
                sk = self.standing[k]
                # an impossible load
                if x < self._low[k] or x > self._high:
                    c.wrong_s += dt
                    c.right_s = 0.0
                    if c.wrong_s >= IMPLAUSIBLE_S and not c.reason:
                        c.reason = REASON_IMPLAUSIBLE
                else:
                    c.wrong_s = 0.0
                    c.right_s += dt
                if whole or c.reason:
                    # reads nothing
                    if standing:
                        if x >= ALIVE_SHARE * mean:
                            c.dead_s = 0.0
                        elif x < DEAD_SHARE * mean and plane is not None and (
                                loads[plane[k][0]] + loads[plane[k][1]]
                                - loads[plane[k][2]] >= LOADED_SHARE * mean):
                            c.dead_s += dt
                            if c.dead_s >= DEAD_S and not c.reason:
                                c.reason = REASON_DEAD
                    # stuck at one value
                    others = total - x
                    if not abs(x - c.frozen_at) <= FROZEN_EPS_KG or abs(x) <= ZERO_SHARE * sk:
                        c.frozen_at = x
                        c.frozen_s = 0.0
                        c.others_lo = c.others_hi = others
                    else:
                        c.frozen_s += dt
                        if others < c.others_lo:
                            c.others_lo = others
                        elif others > c.others_hi:
                            c.others_hi = others
                        if (c.frozen_s >= FROZEN_S and not c.reason and c.others_hi - c.others_lo
                                >= FROZEN_MOVE_SHARE * self._others_kg[k]):
                            c.reason = REASON_FROZEN
                if not c.reason:
                    if c.rough > NOISY_KG and self._noisy(k, foot):
                        c.reason = REASON_NOISY
                elif self._cleared(c, k, x, mean, standing, foot):
                    c.reason = ""
                if c.reason:
                    bad |= 1 << k
        self.bad = bad
        return bad

    # -- the rules ---------------------------------------------------------------------------
    def _occupancy(self, loads: Sequence[float], dt: float, untrusted: int) -> None:
        if untrusted:
            good = [k for k in range(self.layout.n) if not untrusted & (1 << k)
                    and math.isfinite(loads[k])]
            share_kg = sum(self.standing[k] for k in good)
            if share_kg <= 0 or any(all(k not in good for k in f) for f in self.feet):
                # with a whole foot untrusted, the other one's lift would read as nobody: the
                # occupancy stays as it was
                return
            share = sum(loads[k] for k in good) / share_kg
        else:
            share = sum(loads) / self.body_kg if self.body_kg > 0 else 1.0
            if not math.isfinite(share):
                return
        self.held = share < EMPTY_SHARE or (self.held and share < OCCUPIED_SHARE)
        self._empty_s = self._empty_s + dt if self.held else 0.0
        self.occupied = not self.held or self._empty_s < EMPTY_S

    def _noisy(self, k: int, foot: tuple[int, ...], scale: float = 1.0) -> bool:
        """Rough beyond ``NOISY_KG``, beyond ``NOISY_RATIO`` times its foot's roughest other
        cell, and white: a foot's loads change no faster than its mechanics let them (a heel
        rocking at 3-10 Hz has a second difference 0.2-0.6 times its first at 100 Hz), where
        noise from frame to frame has 1.7 times (``WHITE_RATIO``). ``scale`` < 1 is the looser
        test a flagged cell must fail to clear."""
        c = self._cells[k]
        others = max(self._cells[j].rough for j in foot if j != k)
        return (c.rough > NOISY_KG * scale and c.rough > NOISY_RATIO * scale * others
                and c.rough > WHITE_RATIO * scale * c.slope)

    def _cleared(self, c: _Cell, k: int, x: float, mean: float, standing: bool,
                 foot: tuple[int, ...]) -> bool:
        """Whether a flagged cell reads as a working one again."""
        if c.reason == REASON_DEAD:
            return standing and x >= ALIVE_SHARE * mean
        if c.reason == REASON_FROZEN:
            return c.frozen_s == 0.0 and abs(x) > ZERO_SHARE * self.standing[k]
        if c.reason == REASON_IMPLAUSIBLE:
            # a cell wired backwards reads about 0 through each swing of its foot
            return c.right_s >= PLAUSIBLE_S
        return not self._noisy(k, foot, 0.5)

    def describe(self) -> str:
        """The failing cells and why, in a few words ("" when none)."""
        words = {REASON_DEAD: _("reads nothing"), REASON_FROZEN: _("stuck at one value"),
                 REASON_NOISY: _("noisy"), REASON_IMPLAUSIBLE: _("reads an impossible load")}
        layout = self.layout
        return "; ".join(f"{layout.names[k]} ({layout.label(k)}) {words[r]}"
                         for k, r in self.reasons.items())

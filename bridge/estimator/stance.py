"""What one foot's cells say, pair by pair, and what it stood for over a stance.

A slipper has a toe pair (toe-right, toe-left) and a heel pair (heel-right, heel-left). Each
pair's own sideways balance, ``x_toe = (tr - tl) / toe`` and ``x_heel = (hr - hl) / heel``,
tells apart what eq. 12's single diagonal d mixes up:

- a **twist** (a torque about the vertical axis) pushes the toe one way and the heel the other:
  x_toe and x_heel move in *opposite* senses, together;
- a **sideways lean** moves both the *same* way;
- a **loose heel** rocking, or a toe pressing sideways, moves *one* pair only.

``pair_twist`` and ``pair_lean`` keep only what both pairs agree on (``minmod``). Everything is
a ratio of the foot's own loads, so it does not depend on body mass or on how the weight is
shared between the feet. Deterministic: time is an argument.
"""

from __future__ import annotations

from collections.abc import Sequence

X_TOE, X_HEEL, COP_V = 0, 1, 2
CHANNELS = 3

# A pair of cells (the toe pair or the heel pair) carrying less than this share of the foot's
# load says nothing about its own sideways balance: its ratio is then noise and partial contact.
PAIR_MIN_SHARE = 0.15


def minmod(a: float, b: float) -> float:
    """The part two readings agree on: 0 when their signs differ, else the smaller one."""
    if a > 0.0 and b > 0.0:
        return min(a, b)
    if a < 0.0 and b < 0.0:
        return max(a, b)
    return 0.0


def pair_signals(cells: Sequence[float]) -> tuple[float, float, float, bool] | None:
    """(x_toe, x_heel, v, pairs valid) of one foot's cells (toe-right, heel-right, heel-left,
    toe-left): the toe pair's and the heel pair's sideways centres of pressure and the foot's
    centre of pressure forward, v = (toe - heel) / total, all in half-foot units.

    The x values are 0 and ``pairs valid`` is False while either pair carries less than
    ``PAIR_MIN_SHARE`` of the foot's load. None when the foot carries (almost) nothing."""
    tr, hr, hl, tl = cells
    f = tr + hr + hl + tl
    if f <= 1e-6:
        return None
    toe, heel = tr + tl, hr + hl
    v = (toe - heel) / f
    if min(toe, heel) < PAIR_MIN_SHARE * f:
        return (0.0, 0.0, v, False)
    return ((tr - tl) / toe, (hr - hl) / heel, v, True)


def centre_of_pressure(cells: Sequence[float]) -> tuple[float, float] | None:
    """(u right, v forward) of one foot's cells in half-foot units; None when it carries
    (almost) nothing."""
    tr, hr, hl, tl = cells
    f = tr + hr + hl + tl
    if f <= 1e-6:
        return None
    return ((tr + hr - hl - tl) / f, (tr + tl - hr - hl) / f)


def side_moment(cells: Sequence[float]) -> float:
    """One foot's right edge minus its left edge (cells toe-right, heel-right, heel-left,
    toe-left), kg."""
    return cells[0] + cells[1] - cells[2] - cells[3]


def pair_twist(dx_toe: float, dx_heel: float) -> float:
    """The twist both pairs agree on (+ right), halved so that a twist spread evenly over the
    foot reads as eq. 12's d/F."""
    return minmod(dx_toe, -dx_heel) / 2.0


def toe_heel_twist(v: float, right: bool) -> float:
    """The twist one foot's fore-aft balance ``v`` reads as where a foot has only its toes and
    its heel (a balance board): turning right brings the body's left side forward, the left
    foot's pressure towards its toes and the right foot's towards its heel, so -v/2 on the
    right foot and +v/2 on the left (+ right). A lean moves both feet the same way, so the
    two feet agreeing (``minmod``) is a turn and a lean is not; halved as ``pair_twist``."""
    return -v / 2.0 if right else v / 2.0


def pair_lean(dx_toe: float, dx_heel: float) -> float:
    """The sideways shift both pairs agree on (+ right, half-foot units)."""
    return minmod(dx_toe, dx_heel)


class StanceMean:
    """A foot's pairs over the stance so far, and over its last whole stance, as ratios of
    summed loads: x_toe = sum(tr - tl) / sum(toe), x_heel = sum(hr - hl) / sum(heel),
    v = sum(toe - heel) / sum(total). Each pair thus counts in proportion to what it carried
    (a toe pair that barely touched says little), and a stance reads like the standing baseline,
    which is the same ratio of mean loads."""

    __slots__ = ("_s", "before", "last", "last_side", "last_weight", "side_weight")

    def __init__(self) -> None:
        self._s = [0.0] * 6     # toe diff, toe, heel diff, heel, toe - heel, total (kg s)
        self.last: tuple[float, float, float] | None = None
        self.before: tuple[float, float, float] | None = None   # the stance before the last
        self.last_weight = 0.0
        # the last whole stance's side balance over the whole foot, sum(right - left) /
        # sum(total), and what it carried (kg s): a board's (improved_lean.py), whose pairs
        # differ fore-aft, kept for every stance that carried anything (a heel-heavy one
        # too, whose toe pair may carry too little for ``mean``)
        self.last_side = 0.0
        self.side_weight = 0.0

    def add(self, cells: Sequence[float], dt: float) -> None:
        tr, hr, hl, tl = cells
        s = self._s
        s[0] += (tr - tl) * dt
        s[1] += (tr + tl) * dt
        s[2] += (hr - hl) * dt
        s[3] += (hr + hl) * dt
        s[4] += (tr + tl - hr - hl) * dt
        s[5] += (tr + hr + hl + tl) * dt

    @property
    def weight(self) -> float:
        """kg s carried so far this stance."""
        return self._s[5]

    def mean(self) -> tuple[float, float, float] | None:
        """This stance's (x_toe, x_heel, v) so far; None until both pairs carried
        ``PAIR_MIN_SHARE`` of what the foot did."""
        s = self._s
        if s[5] <= 0 or min(s[1], s[3]) < PAIR_MIN_SHARE * s[5]:
            return None
        return (s[0] / s[1], s[2] / s[3], s[4] / s[5])

    def pairs(self, min_kg_s: float) -> tuple[float | None, float | None, float | None]:
        """Each pair's ratio so far once that pair has carried ``min_kg_s`` (early in a
        stance only the heel pair has), and v once the foot has."""
        s = self._s
        return (s[0] / s[1] if s[1] >= min_kg_s else None,
                s[2] / s[3] if s[3] >= min_kg_s else None,
                s[4] / s[5] if s[5] >= min_kg_s else None)

    def close(self) -> tuple[float, float, float] | None:
        """The stance ended: its means become the last ones (kept when it had none)."""
        m = self.mean()
        s = self._s
        if m is not None:
            self.before, self.last, self.last_weight = self.last, m, s[5]
        if s[5] > 0.0:
            self.last_side, self.side_weight = (s[0] + s[2]) / s[5], s[5]
        self.restart()
        return m

    def restart(self) -> None:
        """A stance starts without the last one ending (the first step from standing)."""
        self._s = [0.0] * 6

    def forget(self) -> None:
        """Standing again: no stance is under way and none before it counts."""
        self.restart()
        self.last = self.before = None
        self.side_weight = 0.0

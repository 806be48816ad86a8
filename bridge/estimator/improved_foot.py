"""One foot as the improved mode reads it: how it stood, its walking neutral (learned step by
step), its stance means and the low-passed readings of its four cells."""

from __future__ import annotations

from collections.abc import Sequence

from bridge.core.plate import K_X
from bridge.estimator.filters import LowPass2Bank
from bridge.estimator.improved_params import ImprovedParams
from bridge.estimator.stance import (
    COP_V,
    PAIR_MIN_SHARE,
    X_HEEL,
    X_TOE,
    StanceMean,
    pair_lean,
    pair_signals,
    pair_twist,
    toe_heel_twist,
)

Triple = tuple[float, float, float]

# A swinging foot carrying this share of its standing load is touching down.
TOUCH_FRACTION = 0.15


def triple(v: Sequence[float]) -> Triple:
    return (float(v[0]), float(v[1]), float(v[2]))


class Foot:
    """One foot: its neutral, its stance means and its standing reading."""

    def __init__(self, key: str, standing: Sequence[float], offset: Triple, steps: int,
                 p: ImprovedParams, toe_heel: bool = False) -> None:
        """``toe_heel``: the foot has only its toes and its heel (a balance board), so a
        twist is read from its fore-aft balance (``twist_of``)."""
        self.key = key                  # "r" or "l"
        self.toe_heel = toe_heel
        self._right = key == "r"
        self.standing_kg = sum(standing)
        # what the foot's signals need to count, and a stance's load before any ended (kg s)
        self.min_load_kg = p.min_load_fraction * self.standing_kg
        self.touch_kg = TOUCH_FRACTION * self.standing_kg
        self.first_stance_kg_s = p.first_stance_s * self.standing_kg
        sig = pair_signals(standing)
        # how this foot stood for the baseline: a user standing a little off centre is not
        # leaning, and a foot's pairs rarely balance exactly
        self.stand: Triple = ((sig[0], sig[1], sig[2]) if sig is not None and sig[3]
                              else (0.0, 0.0, sig[2] if sig is not None else 0.0))
        self.offset = list(offset)      # walking neutral minus the standing one
        self.start_offset = tuple(offset)   # ... as the walk calibration (or prior) gave it
        self.walk_shift = [0.0, 0.0, 0.0]   # offset - start_offset (``stances_changed``)
        self.steps = steps              # steps learned (the prior's or calibration's count)
        self.stance = StanceMean()
        self.recent: Triple | None = None   # its recent whole stances (absolute means)
        self.pending: Triple | None = None  # the last whole stance, not yet among them
        self.in_stance = False
        self.landed_t: float | None = None
        self.down = True                # as the last frame had it
        self.hold = LowPass2Bank(p.hold_tau_s, 4)     # the four cells, standing
        self.held = False
        self.load = 0.0
        self.t: float | None = None
        # the lean's reading on the first step from standing: the cells low-passed as they
        # come, standing and on into the first stance (``hold`` stops at the first lift-off)
        self.first = LowPass2Bank(p.first_tau_s, 4)
        # the cells as they come while the foot is down (the support foot's twist now, which
        # a turn goes on with: ``TurnReader.swing``), low-passed as ``first``
        self.now = LowPass2Bank(p.first_tau_s, 4)
        # its fore-aft now, frame by frame, over this stance and the last whole one (what a
        # step goes on with: ``LeanReader.holds``)
        self.v_now: list[float] = []
        self.v_last: list[float] = []
        self.first_v: float | None = None   # its fore-aft at the first lift-off
        # what every frame reads of the stances and the neutral, which change only when a foot
        # lands or lifts and when the user stands still again (``stances_changed``)
        self.last_rel: Triple | None = None     # rel(stance.last)
        self.recent_rel: Triple | None = None   # rel(recent)
        self.previous_lean: float | None = None
        self.previous_twist: float | None = None    # ... and its twist (a board's, twist_of)
        self.stances_changed()

    def stances_changed(self) -> None:
        """Recompute ``last_rel``, ``recent_rel`` and ``previous_lean``: call it after any change
        of ``stance.last``, ``stance.before``, ``in_stance``, ``recent`` or ``offset``."""
        last = self.stance.last
        self.walk_shift = [o - s for o, s in zip(self.offset, self.start_offset, strict=True)]
        self.last_rel = self.rel(last) if last is not None else None
        self.recent_rel = self.rel(self.recent) if self.recent is not None else None
        # the sideways lean of its stance before the one under way: the last whole one while
        # it is down, else the one before that
        before = last if self.in_stance else self.stance.before
        self.previous_lean = (None if before is None
                              else pair_lean(*self.rel(before)[:2]))
        if self.toe_heel:
            self.previous_twist = None if before is None else self.twist_of(self.rel(before))

    def twist_of(self, m: Sequence[float]) -> float:
        """The twist a reading ``m`` (x_toe, x_heel, v) of this foot says (+ right): its two
        pairs in opposite senses, or on a foot of toes and heel only, its fore-aft balance
        (stance.py's ``toe_heel_twist``)."""
        if self.toe_heel:
            return toe_heel_twist(m[COP_V], self._right)
        return pair_twist(m[X_TOE], m[X_HEEL])

    def rel(self, m: Sequence[float], walking: bool = True) -> Triple:
        """``m`` (x_toe, x_heel, v) relative to how the foot stood, and to its walking neutral
        when ``walking``."""
        o = self.offset if walking else (0.0, 0.0, 0.0)
        return (m[0] - self.stand[0] - o[0], m[1] - self.stand[1] - o[1],
                m[2] - self.stand[2] - o[2])

    def hold_value(self) -> Triple:
        """The low-passed standing reading, relative to how the foot stood."""
        sig = pair_signals(self.hold.values) if self.held else None
        if sig is None or not sig[3]:
            return (0.0, 0.0, 0.0 if sig is None else sig[2] - self.stand[2])
        return self.rel(sig[:3], walking=False)

    def first_lean(self) -> Triple:
        """The lean on the first step from standing: the pairs as they come (they agree on a
        lean, not on a roll-over), fore-aft as the foot stood at the first lift-off (a stance
        reads its heel first and its toe last)."""
        sig = pair_signals(self.first.values) if self.held else None
        if sig is None:
            m = (0.0, 0.0, 0.0)
        else:
            m = self.rel(sig[:3], walking=False)
            if not sig[3]:
                m = (0.0, 0.0, m[2])
        return m if self.first_v is None else (m[0], m[1], self.first_v)

    def reading(self, standing: bool, settle_kg_s: float) -> Triple:
        """What this foot stands for now, relative to its neutral: standing, the low-passed
        reading; else each pair over this stance once the foot has carried ``settle_kg_s``
        (fore-aft, over its last whole stance), else over its last stance, else the reading it
        stood with."""
        if standing:
            return self.hold_value()
        before = self.last_rel if self.last_rel is not None else self.hold_value()
        if not self.in_stance or self.stance.weight < settle_kg_s:
            return before
        # each pair as this stance has it once it carried a share of the settling load (the
        # toe pair comes late in a stance), else as the last stance had it
        now = self.stance.pairs(PAIR_MIN_SHARE * settle_kg_s)
        o = self.offset
        # fore-aft, a stance reads its heel first and its toe last: only a whole one counts
        return (now[0] - self.stand[0] - o[0] if now[0] is not None else before[0],
                now[1] - self.stand[1] - o[1] if now[1] is not None else before[1], before[2])


def learn_neutral(f: Foot, m: Triple, o: Triple, a: float, common: bool, toe_heel: bool,
                  body: float | None) -> None:
    """Learn foot ``f``'s walking neutral from its stance just ended (``m``, against its
    neutral) and the other foot's last (``o``), at rate ``a``: only the part in which the feet
    differ, or in a walk calibration (``common``) all of it. ``toe_heel``: a board's foot,
    whose walk calibration learns the body's side over the stride (``body``) instead."""
    # In the pairs' own terms: the twist (toe and heel pair in opposite senses), the
    # sideways shift (both the same way) and fore-aft. Of each, only the half in which
    # this foot differs from the other is learned: a turn and a lean are the body's and
    # show on both feet; roll-over and placement are each foot's own, mostly mirrored.
    tw, tw_o = (m[X_TOE] - m[X_HEEL]) / 2.0, (o[X_TOE] - o[X_HEEL]) / 2.0
    sd, sd_o = (m[X_TOE] + m[X_HEEL]) / 2.0, (o[X_TOE] + o[X_HEEL]) / 2.0
    d_tw, d_sd = a * (tw - tw_o) / 2.0, a * (sd - sd_o) / 2.0
    # On a board the feet's fore-aft difference is the turning gesture (Foot.twist_of) and
    # their sum the lean: the body's both, so none of it is learned while walking.
    d_v = 0.0 if toe_heel else a * (m[COP_V] - o[COP_V]) / 2.0
    if common:
        # the calibration's stepping in place: nothing the feet share is a turn or a lean
        d_tw, d_sd, d_v = a * tw, a * sd, a * m[COP_V]
    if toe_heel:
        # A board's feet have no pairs of their own: their side balance is the plate's,
        # read as the body's (improved_lean.py), and nothing turns on it. What the walk
        # calibration teaches is how the body's side sits over a stride of stepping
        # straight (a user who stands 53/47 may step 50/50), kept as each foot's side
        # neutral in the plate's own units (a share of the cells' half span, so within
        # +-1 as a pair's ratio is); walking, it is a lean, and not learned.
        d_tw = 0.0
        d_sd = a * (body * K_X - f.offset[X_TOE]) if body is not None else 0.0
    f.offset[X_TOE] += d_tw + d_sd
    f.offset[X_HEEL] += d_sd - d_tw
    f.offset[COP_V] += d_v

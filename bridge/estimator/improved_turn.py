"""The improved mode's turn: what the feet's pairs say of a twist, step by step, and how far
the swinging foot turns with it (docs/algorithm.md, "improved mode" and "Letting go within a
step"). ``TurnReader`` holds the turn's state; the estimator feeds it each frame's readings."""

from __future__ import annotations

import math
from collections.abc import Sequence

from bridge.core.calibration import Calibration
from bridge.core.frames import PHASE_AIR, PHASE_DOUBLE
from bridge.core.gait import GaitProfile
from bridge.estimator.improved_foot import Foot, Triple
from bridge.estimator.improved_params import ImprovedParams, Prior
from bridge.estimator.stance import minmod, pair_signals
from bridge.estimator.twist import change_twist, toward

# the step period before two lift-offs measured it, and the range it is taken in, s
STEP_S, STEP_MIN_S, STEP_MAX_S = 0.5, 0.25, 1.5
# how fast the level a turn holds eases (``TurnReader.swing``), s
HOLD_EASE_S = 1.0


def turn_levels(p: ImprovedParams, prior: Prior, gait: GaitProfile | None,
                own: bool = False) -> tuple[float, float, float, float]:
    """The twist's and the change's start and end levels: the ones ``p`` sets, else with a
    walk calibration (``gait``) the user's own twist noise, as sharp as the floor allows, else
    the prior's. A ValueError for levels whose end is not below their start."""
    on, off = prior.twist_on, prior.twist_off
    if gait is not None:
        # the user's own walk: its twist noise, as sharp as the floor allows
        mine = max(p.twist_floor, p.noise_on * gait.twist_noise)
        # a board's (``own``) level is what real stances scatter: the user's own noise may
        # raise it, never lower it
        on = max(on, mine) if own else min(on, mine)
        off = on * prior.twist_off / prior.twist_on
    twist_on = p.twist_on if p.twist_on is not None else on
    twist_off = p.twist_off if p.twist_off is not None else off
    if not 0 <= twist_off < twist_on:
        raise ValueError("improved: need 0 <= twist_off < twist_on")
    change_on = p.change_on if p.change_on is not None else min(prior.change_on, twist_on)
    change_off = p.change_off if p.change_off is not None else (
        change_on * prior.change_off / prior.change_on)
    if not 0 <= change_off < change_on:
        raise ValueError("improved: need 0 <= change_off < change_on")
    return twist_on, twist_off, change_on, change_off


def twist_max(cal: Calibration, feet: Sequence[Foot], sign: float) -> float:
    """The calibrated full twist as a fraction of the standing foot load (mean of the feet),
    to the right for a ``sign`` >= 0, else to the left."""
    fr = [cal.twist_right_kg[k] / f.standing_kg if sign >= 0
          else -cal.twist_left_kg[k] / f.standing_kg
          for k, f in enumerate(feet)]
    return sum(fr) / len(fr)


class TurnReader:
    """The turn a step asks for (``step``) and the swing's turn towards it (``swing``).

    ``calibrated``: a walk calibration's neutral is what a twist is read against."""

    def __init__(self, p: ImprovedParams, levels: tuple[float, float, float, float],
                 calibrated: bool, max_right: float, max_left: float,
                 theta_max_deg: float) -> None:
        self._p = p
        self.twist_on, self.twist_off, self.change_on, self.change_off = levels
        self._calibrated = calibrated
        # the calibrated full twist each way, as a fraction of the standing foot load
        self._max_right, self._max_left = max_right, max_left
        self._theta_max_deg = theta_max_deg
        self._noise = [0.0, 0]      # sum of squares and count of the twist reading, stepping
        self.reading = 0.0          # the cross-foot pair twist of this frame (d/F, + right)
        self.ref: tuple[Triple, Triple] | None = None   # each foot's stance before a turn
        self.turning = False
        self._level = False         # turning on the reading against the neutral
        # the swing's turn (``swing``): how far the swinging foot has turned, whether the
        # support foot's twist still holds, and its level in this turn
        self._swing_rot = 0.0
        self._holds = False
        self._hold_level = 0.0

    def stop(self) -> None:
        """Standing, or no load to read: no turn, and none under way."""
        self.turning = self._level = False
        self.ref = None

    def noise(self) -> float:
        """The rms of the cross-foot twist reading over the steps seen so far."""
        s, n = self._noise
        return min(0.2, math.sqrt(s / n)) if n else 0.0

    def step(self, fr: Foot, fl: Foot, rr: Triple, rl: Triple, may_turn: bool) -> float:
        """The turn the step under way asks for (eq. 16's Final_rot, from the stances), given
        each foot's reading (``rr``, ``rl``); 0 unless ``may_turn``."""
        # A twist turns both feet the same way, each foot's two pairs in opposite senses;
        # roll-over, a loose heel and a foot of its own only ever show on part of them.
        # With a walk calibration the twist is read against the neutral the user's own
        # straight walk gave, not the one learned since: that one follows the walk, and a
        # lean changing sides leaks into it through the one-stance lag of learning the
        # feet's difference (after the tour's walk right, +0.055 of each pair on both
        # feet, as large as a slow twist, which then read nothing: issue 30). The lean
        # and the travel still read against the learned one (``foot_twist``).
        e = minmod(self.foot_twist(fr, rr), self.foot_twist(fl, rl))
        if fr.toe_heel:
            # A board reads a twist from each foot's fore-aft balance, which a real walk's
            # stances scatter far more than a slipper's pairs (gaitpdb through a board: a
            # foot's stance-to-stance sd 0.06 half-foot): a twist lasts, so each foot's
            # stance before this one agrees too, as a sideways lean's does.
            pr, pl = fr.previous_twist, fl.previous_twist
            e = minmod(e, minmod(pr, pl)) if pr is not None and pl is not None else 0.0
        self.reading = e
        if not self.turning and fr.stance.last is not None and fl.stance.last is not None:
            self._noise[0] += e * e
            self._noise[1] += 1
        on, off = self.twist_on, self.twist_off
        # the reading against the neutral, with its own levels
        self._level = abs(e) > (off if self._level else on)
        eff = math.copysign(abs(e) - off, e) if self._level else 0.0
        if (self.ref is None and fr.recent is not None and fl.recent is not None
                and not fr.toe_heel):
            # A twist is also a change: both pairs of both feet moving apart from where that
            # foot's recent stances sat. A foot whose pairs sit off its neutral (a heel that
            # presses sideways in walking, a roll-over not yet learned) hides a twist from the
            # reading above, not from this one. Straight walking changes far less from stance
            # to stance than it sits off a neutral learned from a few steps, so a change has
            # levels of its own (the prior's); the turn is then read against those stances
            # until it ends.
            recent_r, recent_l = fr.recent_rel, fl.recent_rel
            assert recent_r is not None and recent_l is not None    # they are, with recent
            ec = change_twist(fr, fl, rr, rl, recent_r, recent_l)
            if abs(ec) > self.change_on:
                self.ref = (fr.recent, fl.recent)
        if self.ref is not None:
            et = change_twist(fr, fl, rr, rl, fr.rel(self.ref[0]), fl.rel(self.ref[1]))
            if abs(et) > self.change_off:
                ch = math.copysign(abs(et) - self.change_off, et)
                if abs(ch) > abs(eff):
                    eff = ch
            else:
                self.ref = None
        self.turning = eff != 0.0
        if not self.turning or not may_turn:
            # what it read is the same either way; without a walk calibration it turns nothing
            return 0.0
        # Eq. 16 with the foot's share of the load taken out: the paper divides a single-support
        # foot's twist (twice its standing load) by the standing twist maximum, so a step turns
        # by theta_max * 2 * (d/F) / (d_max/F_standing).
        full = self._max_right if eff >= 0 else self._max_left
        k = 2.0 * self._p.turn_gain * eff / full
        return self._theta_max_deg * max(-1.0, min(1.0, k))

    def swing(self, target: float, phase: str, dt: float, support: Foot,
              step_s: float) -> float:
        """How far the swinging foot has turned: towards ``target`` at no more than twice the
        top speed, a step at most the top speed times the step period (so the heading, the mean
        of the feet, turns at most that fast), and further only while the support foot's twist
        now holds (docs/algorithm.md, "Letting go within a step"). 0 with both feet down: the
        next swing starts from the support foot."""
        p = self._p
        if phase == PHASE_DOUBLE:
            # the next swing starts from the support foot (whether the twist holds carries on:
            # a let-go seen at the end of a stance stops the next step's turn too)
            self._swing_rot = 0.0
            return 0.0
        if phase == PHASE_AIR:
            return self._swing_rot
        rot = self._swing_rot
        now = self._twist_now(support)
        if not self.turning:
            self._hold_level = 0.0
        elif now is not None and now * target > 0.0:
            # the level this turn holds: its strongest reading, easing over a stride (a let-go
            # decays within a load time constant, 0.03-0.15 s; easing a twist takes strides)
            self._hold_level = max(abs(now), self._hold_level * math.exp(-dt / HOLD_EASE_S))
        if now is not None:
            # where the pairs do not read (a heel strike, a toe-off), the last decision holds
            self._holds = (target != 0.0 and now * target > 0.0 and abs(now) > self.twist_off
                           and abs(now) >= p.let_go_share * self._hold_level)
        cap = p.max_turn_deg_s * min(STEP_MAX_S, max(STEP_MIN_S, step_s))
        target = max(-cap, min(cap, target))
        move = 2.0 * p.max_turn_deg_s * dt
        if (rot * target < 0.0 or abs(target) < abs(rot)  # the turn asked for fell: back
                or (self._holds and abs(target) > abs(rot))):
            rot = toward(rot, target, move)
        self._swing_rot = rot
        return rot

    def _twist_now(self, f: Foot) -> float | None:
        """The foot's pair twist now (its cells low-passed), against the neutral the turn's
        reading uses; None where a pair does not read.

        On a board the foot's fore-aft balance now is mostly its roll-over, heel to toe,
        which crossed the levels within every stance (a let-go held on for a stride: 28.6
        deg after it, population user 9): it is read against the same frame of the foot's
        last whole stance, where the roll-over repeats and a twist let go does not (as the
        fore-aft lean's ``LeanReader.holds``), on top of that stance's twist. None while
        there is nothing to compare."""
        if f.toe_heel:
            now, last = f.v_now, f.v_last
            if f.last_rel is None or not now or len(now) > len(last):
                return None
            dv = now[-1] - last[len(now) - 1]
            return self.foot_twist(f, f.last_rel) + f.twist_of((0.0, 0.0, dv))
        sig = pair_signals(f.now.values)
        if sig is None or not sig[3]:
            return None
        return self.foot_twist(f, f.rel(sig[:3]))

    def foot_twist(self, f: Foot, m: Triple) -> float:
        """The pair twist of ``m`` (relative to ``f``'s learned neutral), against the neutral a
        turn is read on: the walk calibration's where there is one (``step``)."""
        if self._calibrated:
            ws = f.walk_shift
            return f.twist_of((m[0] + ws[0], m[1] + ws[1], m[2] + ws[2]))
        return f.twist_of(m)


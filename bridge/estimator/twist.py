"""The twist both feet agree on, read against references (the improved mode's turn), and the
one rule for what moves at a speed."""

from __future__ import annotations

import math

from bridge.estimator.improved_foot import Foot, Triple
from bridge.estimator.stance import minmod


def toward(x: float, target: float, step: float) -> float:
    """``x`` moved towards ``target`` by ``step`` at most (what moves at a speed here)."""
    return target if abs(target - x) <= step else x + math.copysign(step, target - x)


def cross_twist(fr: Foot, fl: Foot, rr: Triple, rl: Triple, ref_r: Triple, ref_l: Triple
                ) -> float:
    """The twist both feet agree on, each foot read against its ``ref`` (against none,
    ``_turn`` reads it as ``minmod`` of the two feet's ``Foot.twist_of`` directly)."""
    return minmod(fr.twist_of((rr[0] - ref_r[0], rr[1] - ref_r[1], rr[2] - ref_r[2])),
                  fl.twist_of((rl[0] - ref_l[0], rl[1] - ref_l[1], rl[2] - ref_l[2])))


def change_twist(fr: Foot, fl: Foot, rr: Triple, rl: Triple, ref_r: Triple, ref_l: Triple
                 ) -> float:
    """The change of the cross-foot pair twist from each foot's ``ref`` (its recent stances,
    relative to its neutral), less the twist those stances carried themselves when the change
    undoes it.

    A twist is a torque the user holds: letting go brings both feet back to how they walk
    straight, and that return is the end of a turn, not a turn the other way. Read as a plain
    change from stances taken under the twist, it was one (a twist from the first step, let go
    after 6 s: up to 90 deg back within 2 s). The stances carried a twist when both feet's sat
    twisted the same way; then the larger of the two counts, since a neutral learned from a
    few steps may hide part of it on one foot (a turn starts on what both agree on; a let-go
    is judged the other way round, on the safe side). One foot sitting off its neutral is that
    foot's own: a gentle twist the other way is still a change from it."""
    c = cross_twist(fr, fl, rr, rl, ref_r, ref_l)
    tr = fr.twist_of(ref_r)
    tl = fl.twist_of(ref_l)
    # max(tr, tl, key=abs), without the key calls
    carried = (tl if abs(tl) > abs(tr) else tr) if tr * tl > 0.0 else 0.0
    if c * carried < 0.0:
        return math.copysign(max(0.0, abs(c) - abs(carried)), c)
    return c

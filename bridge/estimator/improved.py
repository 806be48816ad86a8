"""``mode = "improved"``: the paper's rig control, driven by what feet and load cells do.

It keeps the paper's structure (eqs 1-16: a foot moves only in the air, it lands where it was,
a twist turns the swing foot, the bases follow the support foot) and changes what drives it.
docs/algorithm.md ("improved mode") gives the measurement behind every constant.

- **Pairs, not diagonals.** Each foot is read pair by pair (``stance.pair_signals``): a twist
  moves the toe pair's and the heel pair's sideways balance in opposite senses together, a
  sideways lean moves both the same way, a loose heel or a toe pressing sideways moves one.
- **Stances, not instants.** What a foot stands for is the load-weighted mean of its stance
  so far (once it has carried part of a usual stance), else its last stance's, held while it
  swings; standing still, it is the low-passed reading. Roll-over and a wobble change within a
  stance; a twist and a lean last.
- **Both feet.** A twist and a lean are the body's: both feet show them. Roll-over, a foot
  placed off its line and a loose heel are each foot's own, mostly a mirror image across the
  feet. The turn is what both feet agree on (``minmod``), the sideways lean too; fore-aft is
  the mean of the feet.
- **A turn is also a change** of both pairs of both feet from where each foot's stances before
  it sat, read at levels of its own (straight walking changes from stance to stance far less
  than it sits off a neutral learned from a few steps), then against those stances until it
  ends.
- **Learning that cannot learn a turn away.** Each foot's walking neutral (how its pairs sit
  in an ordinary stance, relative to how it stood) starts from the standing baseline and the
  population prior (``prior.json``, fitted offline on real walks) and is refined step by step
  with the part in which the two feet *differ*. What they share (a turn, a lean) is learned
  at a small rate only, so a cell's zero creeping over minutes fades while a deliberate turn
  keeps its force. ``calibrate --walk`` only gives the neutral a better start.
- **Contact** is the foot's total against shares of the body weight, with the narrow
  hysteresis real walks need and no dwell: a touch-down is reported in the frame the load
  crosses.
- **The first step from standing** reads the lean the user stood with: each foot's cells
  low-passed for as long as it is down, fore-aft frozen at the first lift-off, what both feet
  agree on, through one elliptical dead zone for both axes (no stance has shown how this user
  walks yet, and a standing reading has no roll-over in it).
- **Stepping** drives the swing foot with the lean through a dead zone per axis; the swing
  foot's displacement only grows during a swing and freezes at touch-down. **Waist** adds the
  lean through a short critically damped low-pass; **heading** is the mean of the feet's yaws
  while a foot swings, the last-landed foot's with both down. A swing turns towards its step's
  turn at a top speed, and only while the support foot's twist holds (``_swing_turn``).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, ClassVar

from bridge.core.calibration import Calibration, GaitProfile
from bridge.core.frames import PHASE_AIR, PHASE_DOUBLE, PHASE_LEFT, PHASE_RIGHT
from bridge.core.geometry import Vec3
from bridge.core.i18n import N_
from bridge.estimator.contact import ContactDetector, ContactParams
from bridge.estimator.filters import LowPass2Bank
from bridge.estimator.paper import MIN_TOTAL_KG, PaperEstimator
from bridge.estimator.params import EstimatorParams
from bridge.estimator.stance import (
    COP_V,
    PAIR_MIN_SHARE,
    X_HEEL,
    X_TOE,
    StanceMean,
    minmod,
    pair_lean,
    pair_signals,
    pair_twist,
)

# A swinging foot carrying this share of its standing load is touching down.
TOUCH_FRACTION = 0.15
# the step period before two lift-offs measured it, and the range it is taken in, s
STEP_S, STEP_MIN_S, STEP_MAX_S = 0.5, 0.25, 1.5
# how fast the level a turn holds eases (``_swing_turn``), s
HOLD_EASE_S = 1.0
# a stance needs this many frames to stand for the next one's fore-aft (``_lean_holds``)
MIN_TRACE_FRAMES = 6
# ... and is kept for this many at most (a user standing still for an hour is one stance)
MAX_TRACE_FRAMES = 2000
PRIOR_FILE = "prior.json"

Triple = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Prior:
    """What real walking taught offline (tools/fit_prior.py on the tune fold)."""

    twist_on: float         # cross-foot pair twist (d/F) that starts a turn ...
    twist_off: float        # ... and below which it ends
    side_on: float          # sideways lean (both feet, both pairs) that starts travel ...
    side_off: float         # ... and ends it
    change_on: float        # a change of the cross-foot pair twist from the recent stances
    change_off: float       # that starts a turn, and below which it ends
    fitted_on: tuple[str, ...]


@functools.cache
def population_prior() -> Prior:
    """The prior shipped beside this module as data (``prior.json``)."""
    text = resources.files("bridge.estimator").joinpath(PRIOR_FILE).read_text(encoding="utf-8")
    d = json.loads(text)
    return Prior(twist_on=float(d["twist_on"]), twist_off=float(d["twist_off"]),
                 side_on=float(d["side_on"]), side_off=float(d["side_off"]),
                 change_on=float(d["change_on"]), change_off=float(d["change_off"]),
                 fitted_on=tuple(d["fitted_on"]))


def _triple(v: Sequence[float]) -> Triple:
    return (float(v[0]), float(v[1]), float(v[2]))


def _p(default: Any, doc: str) -> Any:
    """A field with its one line of doc (the config's comment for the key)."""
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True, slots=True)
class ImprovedParams:
    """What the improved mode adds to the paper's parameters (docs/algorithm.md). Each field's
    doc is the config's comment for its [improved] key."""

    # contact: the foot's total against shares of the body weight (calibrated standing total)
    contact_on: float = _p(0.11, N_("a foot is down above this share of the body weight"))
    contact_off: float = _p(0.09, N_("... and up again below this share"))
    # readings
    min_load_fraction: float = _p(0.25, N_("a foot's signals count above this share of its "
                                           "standing load"))
    hold_tau_s: float = _p(0.05, N_("low-pass of the reading while standing, s"))
    first_tau_s: float = _p(0.02, N_("low-pass of the lean standing and on the first step, s"))
    settle: float = _p(0.3, N_("a stance's pairs speak for it once it carried this share of "
                               "the last one's load"))
    first_stance_s: float = _p(0.4, N_("before any stance ended: that load, as seconds at "
                                       "standing"))
    standing_s: float = _p(0.6, N_("both feet down this long after a lift-off: standing, s"))
    min_stance_s: float = _p(0.15, N_("a shorter stance is not a step to learn from, s"))
    max_stance_s: float = _p(2.5, N_("... nor a longer one, s"))
    # learning the walking neutral, per step: what the feet do differently is each foot's own
    differ_rate: float = _p(0.4, N_("how fast each foot's walking neutral learns what the "
                                    "feet do differently (after a plain mean of the first "
                                    "steps)"))
    prior_steps: int = _p(1, N_("steps the neutral counts as learned before the first one, "
                                "without a walk calibration"))
    recent_rate: float = _p(0.3, N_("how fast a foot's recent stances (what a turn's start is "
                                    "read against) follow it"))
    # turning: a calibrated walk's own noise, else the prior's levels (None)
    twist_on: float | None = _p(None, N_("the twist both feet agree on (d/F) that starts a "
                                         "turn"))
    twist_off: float | None = _p(None, N_("... and below which it ends"))
    change_on: float | None = _p(None, N_("its change from the recent stances that starts "
                                          "one"))
    change_off: float | None = _p(None, N_("... and below which it ends"))
    noise_on: float = _p(4.0, N_("with a walk calibration, twist_on is this many times its "
                                 "twist noise ..."))
    twist_floor: float = _p(0.006, N_("... and at least this (at most the prior's level)"))
    turn_gain: float = _p(1.7, N_("a turn per step, against the paper's eq. 16"))
    max_turn_deg_s: float = _p(120.0, N_("top speed of turning, deg/s: a step turns at most "
                                         "this times the time since the step before"))
    let_go_share: float = _p(0.5, N_("a turn or a step goes on while the support foot's "
                                      "twist or lean keeps this share of its level (a let-go "
                                      "decays)"))
    # stepping
    lean_on: float = _p(0.10, N_("fore-aft lean (half-foot units) that starts travel"))
    lean_off: float = _p(0.05, N_("... and ends it"))
    side_on: float | None = _p(None, N_("sideways lean that starts travel"))
    side_off: float | None = _p(None, N_("... and ends it"))
    swing_speed_m_s: float = _p(6.0, N_("a swinging foot moves towards its step at most this "
                                        "fast, m/s"))
    # waist
    waist_tau_s: float = _p(0.08, N_("low-pass of the waist's lean, s"))
    # without a walk calibration, turn on the population prior's levels anyway (research:
    # the held-out rows of issue 16 measured that; a user's run never does, issue 30)
    turn_without_walk: bool = _p(False, N_("turn on the population prior's levels without a "
                                           "walk calibration (research; a twist may then be "
                                           "missed or start late)"))

    def __post_init__(self) -> None:
        if (self.twist_on is not None and self.twist_off is not None
                and not 0 <= self.twist_off < self.twist_on):
            raise ValueError("improved: need 0 <= twist_off < twist_on")
        if not 0 <= self.lean_off < self.lean_on:
            raise ValueError("improved: need 0 <= lean_off < lean_on")
        if (self.side_on is not None and self.side_off is not None
                and not 0 <= self.side_off < self.side_on):
            raise ValueError("improved: need 0 <= side_off < side_on")
        if not 0 <= self.contact_off < self.contact_on:
            raise ValueError("improved: need 0 <= contact_off < contact_on")
        if min(self.hold_tau_s, self.first_tau_s, self.waist_tau_s) < 0:
            raise ValueError("improved: time constants must be >= 0")
        if not 0 <= self.differ_rate <= 1:
            raise ValueError("improved: need 0 <= differ_rate <= 1")
        if not self.max_turn_deg_s > 0:
            raise ValueError("improved: need max_turn_deg_s > 0")
        if not 0 <= self.let_go_share < 1:
            raise ValueError("improved: need 0 <= let_go_share < 1")
        if not self.swing_speed_m_s > 0:
            raise ValueError("improved: need swing_speed_m_s > 0")


class _Foot:
    """One foot: its neutral, its stance means and its standing reading."""

    def __init__(self, key: str, standing: Sequence[float], offset: Triple, steps: int,
                 p: ImprovedParams) -> None:
        self.key = key                  # "r" or "l"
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
        # a turn goes on with: ``ImprovedEstimator._swing_turn``), low-passed as ``first``
        self.now = LowPass2Bank(p.first_tau_s, 4)
        # its fore-aft now, frame by frame, over this stance and the last whole one (what a
        # step goes on with: ``ImprovedEstimator._lean_holds``)
        self.v_now: list[float] = []
        self.v_last: list[float] = []
        self.first_v: float | None = None   # its fore-aft at the first lift-off
        # what every frame reads of the stances and the neutral, which change only when a foot
        # lands or lifts and when the user stands still again (``stances_changed``)
        self.last_rel: Triple | None = None     # rel(stance.last)
        self.recent_rel: Triple | None = None   # rel(recent)
        self.previous_lean: float | None = None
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


# what a calibration without the walk costs (``ImprovedEstimator.missing``)
NO_WALK = N_("no walk calibration: twisting does not turn you (walking and leaning work); "
             "run 'slipper-bridge calibrate', whose walk step teaches it your steps")


class ImprovedEstimator(PaperEstimator):
    """Without a walk calibration (``Calibration.gait``) it never turns: how a user's feet
    roll over while walking straight is what a twist is read against, and a population prior
    alone turned one user's twist and missed another's (issue 30)."""

    mode: ClassVar[str] = "improved"
    params_type: ClassVar[type | None] = ImprovedParams
    # eq. 7's moving average: its waist follows the lean through ImprovedParams.waist_tau_s
    unused_params: ClassVar[tuple[str, ...]] = ("ma_window_frames",)

    @classmethod
    def missing(cls, calibration: Calibration | None,
                mode_params: dict[str, Any] | None = None) -> str | None:
        if mode_params and mode_params.get("turn_without_walk"):
            return None             # it turns on the prior's levels, as asked
        gait = calibration.gait if calibration is not None else None
        return NO_WALK if gait is None or gait.signals != 2 else None

    def own_steps(self) -> tuple[int, int]:
        """The steps each foot learned from the user's own walking (not the prior's or the
        calibration's count): what the calibration's walk counts."""
        return (self._fr.steps - self._own_from[0], self._fl.steps - self._own_from[1])

    def __init__(self, calibration: Calibration, params: EstimatorParams | None = None,
                 improved: ImprovedParams | None = None, *, walk_calibration: bool = False
                 ) -> None:
        """``walk_calibration``: the user is stepping in place without turning or leaning on
        purpose (``calibrate --walk``), so what both feet share is learned too."""
        super().__init__(calibration, params)
        if self.params.contact != ContactParams():
            # the paper's contact is a share of each foot's standing load with a dwell; this
            # mode's is a share of the body weight with none (ImprovedParams.contact_on/off)
            raise ValueError("the improved mode does not use EstimatorParams.contact: set "
                             "ImprovedParams.contact_on and contact_off")
        self.improved = p = improved or ImprovedParams()
        self._learn_common = walk_calibration
        prior = population_prior()
        body = sum(calibration.foot_standing_kg)
        contact = ContactParams(p.contact_on, p.contact_off, 0.0)
        self._contact_r = ContactDetector(body, contact)
        self._contact_l = ContactDetector(body, contact)
        gait = calibration.gait
        self._calibrated = gait is not None and gait.signals == 2
        self._may_turn = self._calibrated or p.turn_without_walk
        self._untrusted = False     # a cell is a fill from its foot's others (set_untrusted_cells)
        nl = calibration.standing_kg
        if self._calibrated:
            assert gait is not None
            starts = (_triple(gait.pattern[0][0]), _triple(gait.pattern[1][0]))
            steps = gait.steps
        else:
            # the real records have no standing to measure a walking neutral against: each foot
            # starts from how it stood and learns the rest from its first steps
            starts, steps = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), (p.prior_steps, p.prior_steps)
        self._own_from = steps
        on, off = prior.twist_on, prior.twist_off
        if self._calibrated:
            assert gait is not None
            # the user's own walk: its twist noise, as sharp as the floor allows
            on = min(on, max(p.twist_floor, p.noise_on * gait.twist_noise))
            off = on * prior.twist_off / prior.twist_on
        self._side = (p.side_on if p.side_on is not None else prior.side_on,
                      p.side_off if p.side_off is not None else prior.side_off)
        if not 0 <= self._side[1] < self._side[0]:
            raise ValueError("improved: need 0 <= side_off < side_on")
        self._twist_on = p.twist_on if p.twist_on is not None else on
        self._twist_off = p.twist_off if p.twist_off is not None else off
        if not 0 <= self._twist_off < self._twist_on:
            raise ValueError("improved: need 0 <= twist_off < twist_on")
        self._change_on = p.change_on if p.change_on is not None else min(
            prior.change_on, self._twist_on)
        self._change_off = p.change_off if p.change_off is not None else (
            self._change_on * prior.change_off / prior.change_on)
        if not 0 <= self._change_off < self._change_on:
            raise ValueError("improved: need 0 <= change_off < change_on")
        self._noise = [0.0, 0]      # sum of squares and count of the twist reading, stepping
        self.twist_reading = 0.0    # the cross-foot pair twist of this frame (d/F, + right)
        self._ref: tuple[Triple, Triple] | None = None   # each foot's stance before a turn
        self.lean_reading = (0.0, 0.0)  # the sideways and fore-aft lean, before the dead zones
        self._feet = {"r": _Foot("r", nl[0:4], starts[0], steps[0], p),
                      "l": _Foot("l", nl[4:8], starts[1], steps[1], p)}
        self._fr, self._fl = self._feet["r"], self._feet["l"]
        # the swing's turn (``_swing_turn``): how far the swinging foot has turned, whether the
        # support foot's twist still holds, its level in this turn, and the step period
        self._swing_rot = 0.0
        self._holds = False
        self._hold_level = 0.0
        self._frame_t: float | None = None
        self._dt = 0.0          # this frame's period (0.05 s at most)
        self._lift_t: float | None = None
        self._step_s = STEP_S
        self._landed: str | None = None     # the foot that touched down last
        self._turning = False
        self._level = False          # turning on the reading against the neutral
        self._standing = True
        # the user was seen standing still (both feet down for standing_s) before this walk:
        # a replay of a walk under way has no standing to read the first step's lean from
        self._stood = False
        self._both_down_t: float | None = None   # since when both feet are down
        self._leaning = [False, False]   # sideways, fore-aft
        self._lean = (0.0, 0.0)
        self._waist = LowPass2Bank(p.waist_tau_s, 3)     # the waist's x, y, z
        self._swing = {"r": (0.0, 0.0), "l": (0.0, 0.0)}
        # metres of COG per unit of lean: the paper's single-support foot COG for the same lean
        self._cog_per_lean = self.params.foot_gain[0] * sum(self._nl) / 2.0
        # the calibrated full twist each way, as a fraction of the standing foot load
        self._twist_max_right = self._twist_max(1.0)
        self._twist_max_left = self._twist_max(-1.0)

    def set_untrusted_cells(self, mask: int) -> None:
        """A filled cell keeps its foot's load, centre of pressure and standing diagonal
        (runtime/cell_health.py), not its pair's sideways balance, which this mode reads: the
        roll-over of every step then reads as a twist of that foot, and learning the feet's
        difference would put half of it on the healthy foot, where both feet then agree on it
        (a flagged dead cell turned up to 29.5 deg in benchmarks/user_behaviours.py, issue 30).
        So while any cell is a fill nothing turns and nothing is learned; when all are back,
        the stances read under the fill are forgotten."""
        untrusted = mask != 0
        if untrusted != self._untrusted and not untrusted:
            for f in self._feet.values():
                f.recent = f.pending = None
                f.stances_changed()
            self._ref = None
        self._untrusted = untrusted

    def observe(self) -> dict[str, Any]:
        """What the last frame read (bridge.estimator.base), for research and the tools: the
        cross-foot twist and the lean before their dead zones, the levels in use, whether a
        turn is under way (read even without a walk calibration, when it turns nothing),
        standing, and per foot its reading now and its change from its recent stances (None
        before it has any)."""
        rr, rl = self._readings()
        out: dict[str, Any] = {
            "twist": self.twist_reading, "lean": self.lean_reading,
            "twist_levels": (self._twist_on, self._twist_off),
            "change_levels": (self._change_on, self._change_off),
            "side_levels": self._side, "turning": self._turning, "may_turn": self._may_turn,
            "standing": self._standing, "untrusted": self._untrusted,
            "first_step": (self._stood and self._feet["r"].stance.last is None
                           and self._feet["l"].stance.last is None)}
        for key, m in (("r", rr), ("l", rl)):
            f = self._feet[key]
            out[f"reading_{key}"] = m
            out[f"change_{key}"] = (pair_twist(*(a - b for a, b in zip(m[:2], f.rel(
                f.recent)[:2], strict=True))) if f.recent is not None else None)
            out[f"stance_{key}"] = f.in_stance
        return out

    def gait_profile(self) -> GaitProfile | None:
        """The walking neutral learned from the user's own steps so far (None before a step of
        each foot): what ``calibrate --walk`` stores."""
        fr, fl = self._feet["r"], self._feet["l"]
        own = (fr.steps - self._own_from[0], fl.steps - self._own_from[1])
        if min(own) < 1 and not self._calibrated:
            return None
        return GaitProfile(stance_s=(self._stance_s(fr), self._stance_s(fl)),
                           pattern=((tuple(fr.offset),), (tuple(fl.offset),)),
                           steps=(fr.steps, fl.steps), twist_noise=self.twist_noise(),
                           signals=2)

    def twist_noise(self) -> float:
        """The rms of the cross-foot twist reading over the steps seen so far."""
        s, n = self._noise
        return min(0.2, math.sqrt(s / n)) if n else 0.0

    @staticmethod
    def _stance_s(f: _Foot) -> float:
        w = f.stance.last_weight
        return min(1.5, max(0.25, w / (1.2 * f.standing_kg))) if w > 0 else 0.6

    # -- per-frame signals, before the paper's turning step ---------------------------------
    def _observe(self, f: _Foot, other: _Foot, cells: Sequence[float], total: float,
                 down: bool, t_s: float) -> None:
        if down != f.down:
            if down:
                f.stance.restart()
                f.in_stance, f.landed_t = True, t_s
                self._landed = f.key
                if len(f.v_now) >= MIN_TRACE_FRAMES:
                    f.v_last = f.v_now
                f.v_now = []
            else:
                if self._lift_t is not None:
                    self._step_s = t_s - self._lift_t
                self._lift_t = t_s
                self._lifted(f, other, t_s)
                if not other.in_stance:
                    # the first step from standing: the support foot's stance starts now
                    other.stance.restart()
                    other.in_stance, other.landed_t = True, t_s
            f.down = down
            f.stances_changed()
            other.stances_changed()
        if f.t is None:
            dt = 0.0
        else:
            # min(0.05, max(0.0, t_s - f.t)), without the two calls
            dt = t_s - f.t
            dt = dt if dt > 0.0 else 0.0
            dt = dt if dt < 0.05 else 0.05
        f.t = t_s
        if not down:
            return
        now = f.now.update(cells, t_s)
        load = now[0] + now[1] + now[2] + now[3]
        if load > 1e-6 and len(f.v_now) < MAX_TRACE_FRAMES:
            # (toe - heel) / total, as pair_signals' v (cells: tr, hr, hl, tl)
            f.v_now.append((now[0] + now[3] - now[1] - now[2]) / load)
        if f.in_stance:
            f.stance.add(cells, dt)
        if self._standing or (self._stood and f.in_stance and f.stance.last is None):
            # the lean's reading follows a foot for as long as it is down
            f.first.update(cells, t_s)
        if total < f.min_load_kg:
            return
        if self._standing:
            # standing still: as it comes, low-passed
            f.hold.update(cells, t_s)
            f.held = True

    def _lifted(self, f: _Foot, other: _Foot, t_s: float) -> None:
        """A foot left the ground: learn its stance, only the part in which the feet differ
        (each foot's own roll-over and placement; in a walk calibration, all of it)."""
        p = self.improved
        if self._standing:
            for g in self._feet.values():
                g.first_v = g.first_lean()[2]
        self._standing = False
        self._swing[f.key] = (0.0, 0.0)
        dur = t_s - f.landed_t if f.landed_t is not None else 0.0
        was = f.in_stance
        f.in_stance = False
        whole = f.stance.close()
        if not was or whole is None or not p.min_stance_s <= dur <= p.max_stance_s:
            return
        if self._untrusted:
            return
        m = f.rel(whole)
        if self._ref is None:
            # how this foot's recent stances sat, whatever its neutral: a twist starts as a
            # change from there (held still during a turn). The stance just ended joins them
            # one stance late, so that a twist that began within it is not half taken in.
            r = p.recent_rate
            prev, f.pending = f.pending, whole
            if prev is not None:
                f.recent = prev if f.recent is None else (
                    f.recent[0] + r * (prev[0] - f.recent[0]),
                    f.recent[1] + r * (prev[1] - f.recent[1]),
                    f.recent[2] + r * (prev[2] - f.recent[2]))
        o = (other.rel(other.stance.last) if other.stance.last is not None
             else other.hold_value())
        a = p.differ_rate if p.differ_rate == 0 else max(p.differ_rate, 1.0 / (f.steps + 1))
        # In the pairs' own terms: the twist (toe and heel pair in opposite senses), the
        # sideways shift (both the same way) and fore-aft. Of each, only the half in which
        # this foot differs from the other is learned: a turn and a lean are the body's and
        # show on both feet; roll-over and placement are each foot's own, mostly mirrored.
        tw, tw_o = (m[X_TOE] - m[X_HEEL]) / 2.0, (o[X_TOE] - o[X_HEEL]) / 2.0
        sd, sd_o = (m[X_TOE] + m[X_HEEL]) / 2.0, (o[X_TOE] + o[X_HEEL]) / 2.0
        d_tw, d_sd = a * (tw - tw_o) / 2.0, a * (sd - sd_o) / 2.0
        d_v = a * (m[COP_V] - o[COP_V]) / 2.0
        if self._learn_common:
            # the calibration's stepping in place: nothing the feet share is a turn or a lean
            d_tw, d_sd, d_v = a * tw, a * sd, a * m[COP_V]
        f.offset[X_TOE] += d_tw + d_sd
        f.offset[X_HEEL] += d_sd - d_tw
        f.offset[COP_V] += d_v
        f.steps += 1

    def _update_standing(self, t_s: float) -> None:
        if not (self._fr.down and self._fl.down):
            self._both_down_t = None
            return
        if self._both_down_t is None:
            self._both_down_t = t_s
        still = t_s - self._both_down_t > self.improved.standing_s
        self._stood = self._stood or still
        if self._standing:
            return
        if still:
            self._standing = True
            for f in self._feet.values():
                # a new start reads how the user stands then, not the walk before it
                f.stance.forget()
                f.recent = f.pending = None
                f.in_stance = False
                f.hold.reset()
                f.first.reset()
                f.v_now, f.v_last = [], []
                f.first_v = None
                f.held = False
                f.stances_changed()

    def _readings(self) -> tuple[Triple, Triple]:
        settle, standing = self.improved.settle, self._standing
        fr, fl = self._fr, self._fl
        last_r, last_l = fr.stance.last_weight, fl.stance.last_weight
        # a stance speaks for the foot once it carried a share of a usual one (the last)
        return (fr.reading(standing, settle * (last_r if last_r > 0 else fr.first_stance_kg_s)),
                fl.reading(standing, settle * (last_l if last_l > 0 else fl.first_stance_kg_s)))

    # -- the paper's hooks -------------------------------------------------------------------
    def _turn(self, cells_r: Sequence[float], cells_l: Sequence[float], total_r: float,
              total_l: float, phase: str, t_s: float) -> float:
        # this frame's period, for what moves at a speed (the swing's turn, step and height)
        dt = 0.0 if self._frame_t is None else t_s - self._frame_t
        self._dt = 0.0 if dt < 0.0 else 0.05 if dt > 0.05 else dt
        self._frame_t = t_s
        return self._swing_turn(self._step_turn(cells_r, cells_l, total_r, total_l, phase, t_s),
                                phase)

    def _step_turn(self, cells_r: Sequence[float], cells_l: Sequence[float], total_r: float,
                   total_l: float, phase: str, t_s: float) -> float:
        """The turn the step under way asks for (eq. 16's Final_rot, from the stances)."""
        fr, fl = self._fr, self._fl
        fr.load, fl.load = total_r, total_l
        self._observe(fr, fl, cells_r, total_r, phase in (PHASE_DOUBLE, PHASE_RIGHT), t_s)
        self._observe(fl, fr, cells_l, total_l, phase in (PHASE_DOUBLE, PHASE_LEFT), t_s)
        self._update_standing(t_s)
        rr, rl = self._readings()
        self._update_lean(rr, rl)
        if self._standing or total_r + total_l <= MIN_TOTAL_KG:
            self._turning = self._level = False
            self._ref = None
            return 0.0
        # A twist turns both feet the same way, each foot's two pairs in opposite senses;
        # roll-over, a loose heel and a foot of its own only ever show on part of them.
        # With a walk calibration the twist is read against the neutral the user's own
        # straight walk gave, not the one learned since: that one follows the walk, and a
        # lean changing sides leaks into it through the one-stance lag of learning the
        # feet's difference (after the tour's walk right, +0.055 of each pair on both
        # feet, as large as a slow twist, which then read nothing: issue 30). The lean
        # and the travel still read against the learned one (``_foot_twist``).
        e = minmod(self._foot_twist(fr, rr), self._foot_twist(fl, rl))
        self.twist_reading = e
        if not self._turning and fr.stance.last is not None and fl.stance.last is not None:
            self._noise[0] += e * e
            self._noise[1] += 1
        on, off = self._twist_on, self._twist_off
        # the reading against the neutral, with its own levels
        self._level = abs(e) > (off if self._level else on)
        eff = math.copysign(abs(e) - off, e) if self._level else 0.0
        if self._ref is None and fr.recent is not None and fl.recent is not None:
            # A twist is also a change: both pairs of both feet moving apart from where that
            # foot's recent stances sat. A foot whose pairs sit off its neutral (a heel that
            # presses sideways in walking, a roll-over not yet learned) hides a twist from the
            # reading above, not from this one. Straight walking changes far less from stance
            # to stance than it sits off a neutral learned from a few steps, so a change has
            # levels of its own (the prior's); the turn is then read against those stances
            # until it ends.
            recent_r, recent_l = fr.recent_rel, fl.recent_rel
            assert recent_r is not None and recent_l is not None    # they are, with recent
            ec = _change_twist(rr, rl, recent_r, recent_l)
            if abs(ec) > self._change_on:
                self._ref = (fr.recent, fl.recent)
        if self._ref is not None:
            et = _change_twist(rr, rl, fr.rel(self._ref[0]), fl.rel(self._ref[1]))
            if abs(et) > self._change_off:
                ch = math.copysign(abs(et) - self._change_off, et)
                if abs(ch) > abs(eff):
                    eff = ch
            else:
                self._ref = None
        self._turning = eff != 0.0
        if not self._turning or not self._may_turn or self._untrusted:
            # what it read is the same either way; without a walk calibration it turns nothing
            return 0.0
        # Eq. 16 with the foot's share of the load taken out: the paper divides a single-support
        # foot's twist (twice its standing load) by the standing twist maximum, so a step turns
        # by theta_max * 2 * (d/F) / (d_max/F_standing).
        twist_max = self._twist_max_right if eff >= 0 else self._twist_max_left
        k = 2.0 * self.improved.turn_gain * eff / twist_max
        return self.params.theta_max_deg * max(-1.0, min(1.0, k))

    def _swing_turn(self, target: float, phase: str) -> float:
        """How far the swinging foot has turned: towards ``target`` at no more than twice the
        top speed, a step at most the top speed times the step period (so the heading, the mean
        of the feet, turns at most that fast), and further only while the support foot's twist
        now holds (docs/algorithm.md, "Letting go within a step"). 0 with both feet down: the
        next swing starts from the support foot."""
        p, dt = self.improved, self._dt
        if phase == PHASE_DOUBLE:
            # the next swing starts from the support foot (whether the twist holds carries on:
            # a let-go seen at the end of a stance stops the next step's turn too)
            self._swing_rot = 0.0
            return 0.0
        if phase == PHASE_AIR:
            return self._swing_rot
        rot = self._swing_rot
        support = self._fr if phase == PHASE_RIGHT else self._fl
        now = self._twist_now(support)
        if not self._turning:
            self._hold_level = 0.0
        elif now is not None and now * target > 0.0:
            # the level this turn holds: its strongest reading, easing over a stride (a let-go
            # decays within a load time constant, 0.03-0.15 s; easing a twist takes strides)
            self._hold_level = max(abs(now), self._hold_level * math.exp(-dt / HOLD_EASE_S))
        if now is not None:
            # where the pairs do not read (a heel strike, a toe-off), the last decision holds
            self._holds = (target != 0.0 and now * target > 0.0 and abs(now) > self._twist_off
                           and abs(now) >= p.let_go_share * self._hold_level)
        cap = p.max_turn_deg_s * min(STEP_MAX_S, max(STEP_MIN_S, self._step_s))
        target = max(-cap, min(cap, target))
        move = 2.0 * p.max_turn_deg_s * dt
        if (rot * target < 0.0 or abs(target) < abs(rot)  # the turn asked for fell: back
                or (self._holds and abs(target) > abs(rot))):
            rot = _toward(rot, target, move)
        self._swing_rot = rot
        return rot

    def _twist_now(self, f: _Foot) -> float | None:
        """The foot's pair twist now (its cells low-passed), against the neutral the turn's
        reading uses; None where a pair does not read."""
        sig = pair_signals(f.now.values)
        if sig is None or not sig[3]:
            return None
        return self._foot_twist(f, f.rel(sig[:3]))

    def _foot_twist(self, f: _Foot, m: Triple) -> float:
        """The pair twist of ``m`` (relative to ``f``'s learned neutral), against the neutral a
        turn is read on: the walk calibration's where there is one (``_step_turn``)."""
        if self._calibrated:
            return pair_twist(m[X_TOE] + f.walk_shift[X_TOE], m[X_HEEL] + f.walk_shift[X_HEEL])
        return pair_twist(m[X_TOE], m[X_HEEL])

    def _twist_max(self, sign: float) -> float:
        """The calibrated full twist as a fraction of the standing foot load (mean of the feet),
        to the right for a ``sign`` >= 0, else to the left (``__init__`` keeps both)."""
        cal = self.calibration
        fr = [cal.twist_right_kg[k] / f.standing_kg if sign >= 0
              else -cal.twist_left_kg[k] / f.standing_kg
              for k, f in enumerate(self._feet.values())]
        return sum(fr) / len(fr)

    def _update_lean(self, rr: Triple, rl: Triple) -> None:
        p = self.improved
        # sideways, what both pairs of both feet agree on: the outward loading of ordinary
        # walking is a mirror image; fore-aft, the mean of the feet
        fr, fl = self._fr, self._fl
        if self._stood and fr.stance.last is None and fl.stance.last is None:
            # standing, or the first step from it: no stance has shown how this user walks;
            # the lean is what both feet show, each read for as long as it was down (a foot
            # that takes the weight first may roll onto its heel, the other onto its toe)
            ar, al = fr.first_lean(), fl.first_lean()
            ur, ul = pair_lean(ar[X_TOE], ar[X_HEEL]), pair_lean(al[X_TOE], al[X_HEEL])
            u, v = minmod(ur, ul), minmod(ar[COP_V], al[COP_V])
            self.lean_reading = (u, v)
            # Standing, the reading is the body's centre of pressure, a vector with no walk's
            # wander in it: a lean in any direction starts when it leaves the ellipse of the
            # two levels, and then moves both ways.
            was = self._leaning[0] or self._leaning[1]
            side = self.side_levels(first_step=True)
            a, b = (side[1], p.lean_off) if was else (side[0], p.lean_on)
            lean = math.hypot(u / a, v / b) > 1.0 if a > 0 and b > 0 else False
            self._leaning = [lean, lean]
            self._lean = (u, v) if lean else (0.0, 0.0)
            return
        u = minmod(pair_lean(rr[X_TOE], rr[X_HEEL]), pair_lean(rl[X_TOE], rl[X_HEEL]))
        # ... and so does each foot's stance before that one: a real walk's sideways balance
        # wanders from stance to stance, a lean lasts
        prev_r, prev_l = fr.previous_lean, fl.previous_lean
        if prev_r is not None and prev_l is not None:
            u = minmod(u, minmod(prev_r, prev_l))
        v = (rr[COP_V] + rl[COP_V]) / 2.0
        self.lean_reading = (u, v)
        # each axis through its dead zone; past it the step follows the whole lean: a first
        # step as long as the lean asks for, not one shortened by the dead zone
        leaning = self._leaning
        side_on, side_off = self.side_levels(first_step=False)
        sideways = leaning[0] = abs(u) > (side_off if leaning[0] else side_on)
        forward = leaning[1] = abs(v) > (p.lean_off if leaning[1] else p.lean_on)
        self._lean = (u if sideways else 0.0, v if forward else 0.0)

    def side_levels(self, first_step: bool) -> tuple[float, float]:
        """The sideways lean's start and end levels (a hook research scripts may replace:
        studies/trade_off.py scales them while walking only); ``first_step``: the first
        step from standing, read on the standing lean."""
        return self._side

    def _swing_drive(self, foot: str, support_cog: Vec3, t_s: float) -> tuple[float, float]:
        g = self.params.foot_step_gain
        c = self._cog_per_lean
        want = (g[0] * c * self._lean[0], g[2] * c * self._lean[1])
        have = self._swing[foot]
        f = self._feet[foot]
        if f.load > f.touch_kg:
            # the foot is touching down: what the support foot reads now is the landing, not
            # the lean, so the step is where it was
            return have
        if want[0] * have[0] + want[1] * have[1] < 0:
            have = (0.0, 0.0)       # the lean turned round: the step starts again from the base
        # It grows towards the step the lean asks for at a foot's speed, while the support foot
        # still leans so, and only grows: a stop never pulls a swinging foot back.
        dx, dz = want[0] - have[0], want[1] - have[1]
        d = math.hypot(dx, dz)
        if d > 0.0 and math.hypot(*want) > math.hypot(*have) and self._lean_holds(foot):
            k = min(1.0, self.improved.swing_speed_m_s * self._dt / d)
            have = (have[0] + k * dx, have[1] + k * dz)
        self._swing[foot] = have
        return have

    def _foot_height(self, foot: str, target: float, t_s: float) -> float:
        """Towards eq. 9's height at the swing's speed: a touch-down brought a foot 8.5 cm down
        in one frame (8.7 m/s on the wire, benchmarks/tracker_speeds.py, issue 31)."""
        return _toward(self._r_y if foot == "r" else self._l_y, target,
                       self.improved.swing_speed_m_s * self._dt)

    def _lean_holds(self, foot: str) -> bool:
        """Whether the support foot (the one that is not ``foot``) still leans fore-aft as the
        step's lean says: its fore-aft now against the same frame of its last whole stance
        (heel-to-toe roll-over repeats from stance to stance, a lean that ends does not) has not
        fallen by more than ``let_go_share`` of the lean, nor by more than ``lean_off``. True
        while there is nothing to compare: no fore-aft lean, standing or the first steps from
        it, or a stance longer than the last (docs/algorithm.md, "A lean that ends")."""
        lean = self._lean[1]
        support = self._fl if foot == "r" else self._fr
        now, last = support.v_now, support.v_last
        if (lean == 0.0 or not now or len(now) > len(last) or self._standing
                or self._fr.stance.last is None or self._fl.stance.last is None):
            return True
        fell = (last[len(now) - 1] - now[-1]) * math.copysign(1.0, lean)
        return fell <= max(self.improved.let_go_share * abs(lean), self.improved.lean_off)

    def _waist_cog(self, phase: str, cog: Vec3, rcog: Vec3, lcog: Vec3, t_s: float) -> Vec3:
        c = self._cog_per_lean
        if phase == PHASE_AIR:
            x, y, z = self._waist.values
        else:
            x, y, z = self._waist.update((c * self._lean[0], cog[1], c * self._lean[1]), t_s)
        return (x, y, z)

    def _heading(self) -> float:
        """Both feet down: the yaw of the foot that landed last (its step's turn is done); a
        foot in the air: the mean of the feet. The mean alone brought the turn of the step
        before to the heading only at the trailing foot's next lift-off, which after a let-go
        is a turn the user no longer asks for (docs/algorithm.md, "Letting go within a step")."""
        if self._was_down_r and self._was_down_l and self._landed is not None:
            return self._r_yaw if self._landed == "r" else self._l_yaw
        return (self._r_yaw + self._l_yaw) / 2.0


def _toward(x: float, target: float, step: float) -> float:
    """``x`` moved towards ``target`` by ``step`` at most (what moves at a speed here)."""
    return target if abs(target - x) <= step else x + math.copysign(step, target - x)


def _cross_twist(rr: Triple, rl: Triple, ref_r: Triple, ref_l: Triple) -> float:
    """The pair twist both feet agree on, each foot read against its ``ref`` (against none,
    ``_turn`` reads it as ``minmod`` of the two ``pair_twist`` directly)."""
    return minmod(pair_twist(rr[X_TOE] - ref_r[X_TOE], rr[X_HEEL] - ref_r[X_HEEL]),
                  pair_twist(rl[X_TOE] - ref_l[X_TOE], rl[X_HEEL] - ref_l[X_HEEL]))


def _change_twist(rr: Triple, rl: Triple, ref_r: Triple, ref_l: Triple) -> float:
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
    c = _cross_twist(rr, rl, ref_r, ref_l)
    tr = pair_twist(ref_r[X_TOE], ref_r[X_HEEL])
    tl = pair_twist(ref_l[X_TOE], ref_l[X_HEEL])
    # max(tr, tl, key=abs), without the key calls
    carried = (tl if abs(tl) > abs(tr) else tr) if tr * tl > 0.0 else 0.0
    if c * carried < 0.0:
        return math.copysign(max(0.0, abs(c) - abs(carried)), c)
    return c

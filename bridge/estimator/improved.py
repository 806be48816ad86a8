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
  turn at a top speed, and only while the support foot's twist holds (``improved_turn.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

from bridge.core.calibration import Calibration
from bridge.core.frames import PHASE_AIR, PHASE_DOUBLE, PHASE_LEFT, PHASE_RIGHT
from bridge.core.gait import GaitProfile
from bridge.core.geometry import Vec3
from bridge.core.i18n import N_
from bridge.core.layout import MODEL_LEFT, MODEL_RIGHT
from bridge.core.plate import K_X, feet_x
from bridge.estimator.contact import ContactDetector, ContactParams
from bridge.estimator.filters import LowPass2Bank
from bridge.estimator.improved_board import StanceLearner
from bridge.estimator.improved_foot import Foot, Triple, learn_neutral, triple
from bridge.estimator.improved_lean import LeanReader
from bridge.estimator.improved_params import ImprovedParams, board_prior, population_prior
from bridge.estimator.improved_turn import STEP_S, TurnReader, turn_levels, twist_max
from bridge.estimator.paper import MIN_TOTAL_KG, PaperEstimator
from bridge.estimator.params import EstimatorParams
from bridge.estimator.stance import side_moment
from bridge.estimator.twist import toward

# a stance needs this many frames to stand for the next one's fore-aft (``LeanReader.holds``)
MIN_TRACE_FRAMES = 6
# ... and is kept for this many at most (a user standing still for an hour is one stance)
MAX_TRACE_FRAMES = 2000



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
        # a foot of toes and heel only (a board) turns on the board's gesture (Foot.twist_of)
        self._toe_heel = toe_heel = not calibration.sensor_layout.corners
        # a board has levels of its own (improved_params.py)
        prior = board_prior(population_prior()) if toe_heel else population_prior()
        body = sum(calibration.foot_standing_kg)
        contact = ContactParams(p.contact_on, p.contact_off, 0.0)
        self._contact_r = ContactDetector(body, contact)
        self._contact_l = ContactDetector(body, contact)
        gait = calibration.gait
        self._calibrated = gait is not None and gait.signals == 2
        self._may_turn = self._calibrated or p.turn_without_walk
        self._untrusted = False     # a cell is a fill from its foot's others (set_untrusted_cells)
        nl = self._nl                    # the foot model's standing loads (paper.py)
        if self._calibrated:
            assert gait is not None
            starts = (triple(gait.pattern[0][0]), triple(gait.pattern[1][0]))
            steps = gait.steps
        else:
            # the real records have no standing to measure a walking neutral against: each foot
            # starts from how it stood and learns the rest from its first steps
            starts, steps = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), (p.prior_steps, p.prior_steps)
        self._own_from = steps
        self._side = (p.side_on if p.side_on is not None else prior.side_on,
                      p.side_off if p.side_off is not None else prior.side_off)
        if not 0 <= self._side[1] < self._side[0]:
            raise ValueError("improved: need 0 <= side_off < side_on")
        levels = turn_levels(p, prior, gait if self._calibrated else None, own=toe_heel)
        plate = calibration.plate
        self._plate = plate
        # a board's walk calibration learns where the feet stand (``gait_profile``)
        self._stance = (StanceLearner(plate) if plate is not None and walk_calibration
                        else None)
        board = None
        if plate is not None:
            # the body's side as the user stood, a foot's side units
            right, left = nl[MODEL_RIGHT], nl[MODEL_LEFT]
            stood = feet_x(plate.stance, sum(right), sum(left),
                           side_moment(right) + side_moment(left)) / K_X
            board = (plate.stance, stood)
        self.lean = LeanReader(p, board)    # the lean, before and after its dead zones
        self._feet = {"r": Foot("r", nl[MODEL_RIGHT], starts[0], steps[0], p, toe_heel),
                      "l": Foot("l", nl[MODEL_LEFT], starts[1], steps[1], p, toe_heel)}
        self._fr, self._fl = self._feet["r"], self._feet["l"]
        self._frame_t: float | None = None
        self._dt = 0.0          # this frame's period (0.05 s at most)
        self._lift_t: float | None = None
        self._step_s = STEP_S
        self._landed: str | None = None     # the foot that touched down last
        self._standing = True
        # the user was seen standing still (both feet down for standing_s) before this walk:
        # a replay of a walk under way has no standing to read the first step's lean from
        self._stood = False
        self._both_down_t: float | None = None   # since when both feet are down
        self._waist = LowPass2Bank(p.waist_tau_s, 3)     # the waist's x, y, z
        self._swing = {"r": (0.0, 0.0), "l": (0.0, 0.0)}
        # metres of COG per unit of lean: the paper's single-support foot COG for the same lean
        self._cog_per_lean = self.params.foot_gain[0] * sum(self._nl) / 2.0
        feet = list(self._feet.values())
        self.turn = TurnReader(p, levels, self._calibrated, twist_max(calibration, feet, 1.0),
                               twist_max(calibration, feet, -1.0), self.params.theta_max_deg)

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
            self.turn.ref = None
        self._untrusted = untrusted

    def observe(self) -> dict[str, Any]:
        """What the last frame read (bridge.estimator.base), for research and the tools: the
        cross-foot twist and the lean before their dead zones, the levels in use, whether a
        turn is under way (read even without a walk calibration, when it turns nothing),
        standing, and per foot its reading now and its change from its recent stances (None
        before it has any)."""
        rr, rl = self._readings()
        out: dict[str, Any] = {
            "twist": self.turn.reading, "lean": self.lean.reading,
            "twist_levels": (self.turn.twist_on, self.turn.twist_off),
            "change_levels": (self.turn.change_on, self.turn.change_off),
            "side_levels": self._side, "turning": self.turn.turning,
            "may_turn": self._may_turn,
            "standing": self._standing, "untrusted": self._untrusted,
            "first_step": (self._stood and self._feet["r"].stance.last is None
                           and self._feet["l"].stance.last is None)}
        for key, m in (("r", rr), ("l", rl)):
            f = self._feet[key]
            out[f"reading_{key}"] = m
            out[f"change_{key}"] = (f.twist_of(tuple(a - b for a, b in zip(m, f.rel(
                f.recent), strict=True))) if f.recent is not None else None)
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
                           signals=2, board_stance=self._board_stance())

    def _board_stance(self) -> float | None:
        """A board's stance: the walk's (improved_board.py), else the calibration's."""
        if self._plate is None:
            return None
        learnt = self._stance.stance(self._side[0]) if self._stance is not None else None
        if learnt is not None:
            return learnt
        return self._plate.stance if self.calibration.gait is not None else None

    def twist_noise(self) -> float:
        """The rms of the cross-foot twist reading over the steps seen so far."""
        return self.turn.noise()

    @staticmethod
    def _stance_s(f: Foot) -> float:
        w = f.stance.last_weight
        return min(1.5, max(0.25, w / (1.2 * f.standing_kg))) if w > 0 else 0.6

    # -- per-frame signals, before the paper's turning step ---------------------------------
    def _observe(self, f: Foot, other: Foot, cells: Sequence[float], total: float,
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

    def _lifted(self, f: Foot, other: Foot, t_s: float) -> None:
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
        if self.turn.ref is None:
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
        body = (self.lean.body_side_stride(self._fr, self._fl)
                if self._toe_heel and self._learn_common else None)
        learn_neutral(f, m, o, a, self._learn_common, self._toe_heel, body)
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
        target = self._step_turn(cells_r, cells_l, total_r, total_l, phase, t_s)
        return self.turn.swing(target, phase, self._dt, self._fr if phase == PHASE_RIGHT
                               else self._fl, self._step_s)

    def _step_turn(self, cells_r: Sequence[float], cells_l: Sequence[float], total_r: float,
                   total_l: float, phase: str, t_s: float) -> float:
        """The turn the step under way asks for (eq. 16's Final_rot, from the stances)."""
        fr, fl = self._fr, self._fl
        fr.load, fl.load = total_r, total_l
        self._observe(fr, fl, cells_r, total_r, phase in (PHASE_DOUBLE, PHASE_RIGHT), t_s)
        self._observe(fl, fr, cells_l, total_l, phase in (PHASE_DOUBLE, PHASE_LEFT), t_s)
        if (self._stance is not None and total_r + total_l > MIN_TOTAL_KG
                and phase in (PHASE_RIGHT, PHASE_LEFT)):
            self._stance.add(cells_r, cells_l, total_r, total_l)
        self._update_standing(t_s)
        rr, rl = self._readings()
        self.lean.update(fr, fl, rr, rl, self._stood and fr.stance.last is None
                         and fl.stance.last is None, self.side_levels)
        if self._standing or total_r + total_l <= MIN_TOTAL_KG:
            self.turn.stop()
            return 0.0
        return self.turn.step(fr, fl, rr, rl, self._may_turn and not self._untrusted)

    def side_levels(self, first_step: bool) -> tuple[float, float]:
        """The sideways lean's start and end levels (a hook research scripts may replace:
        studies/trade_off.py scales them while walking only); ``first_step``: the first
        step from standing, read on the standing lean."""
        return self._side

    def _swing_drive(self, foot: str, support_cog: Vec3, t_s: float) -> tuple[float, float]:
        g = self.params.foot_step_gain
        c = self._cog_per_lean
        lean = self.lean.value
        want = (g[0] * c * lean[0], g[2] * c * lean[1])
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
        if d > 0.0 and math.hypot(*want) > math.hypot(*have) and self.lean.holds(
                self._fl if foot == "r" else self._fr, self._standing,
                self._fr.stance.last is None or self._fl.stance.last is None):
            k = min(1.0, self.improved.swing_speed_m_s * self._dt / d)
            have = (have[0] + k * dx, have[1] + k * dz)
        self._swing[foot] = have
        return have

    def _foot_height(self, foot: str, target: float, t_s: float) -> float:
        """Towards eq. 9's height at the swing's speed: a touch-down brought a foot 8.5 cm down
        in one frame (8.7 m/s on the wire, benchmarks/tracker_speeds.py, issue 31)."""
        return toward(self._r_y if foot == "r" else self._l_y, target,
                       self.improved.swing_speed_m_s * self._dt)

    def _waist_cog(self, phase: str, cog: Vec3, rcog: Vec3, lcog: Vec3, t_s: float) -> Vec3:
        c = self._cog_per_lean
        if phase == PHASE_AIR:
            x, y, z = self._waist.values
        else:
            lean = self.lean.value
            x, y, z = self._waist.update((c * lean[0], cog[1], c * lean[1]), t_s)
        return (x, y, z)

    def _heading(self) -> float:
        """Both feet down: the yaw of the foot that landed last (its step's turn is done); a
        foot in the air: the mean of the feet. The mean alone brought the turn of the step
        before to the heading only at the trailing foot's next lift-off, which after a let-go
        is a turn the user no longer asks for (docs/algorithm.md, "Letting go within a step")."""
        if self._was_down_r and self._was_down_l and self._landed is not None:
            return self._r_yaw if self._landed == "r" else self._l_yaw
        return (self._r_yaw + self._l_yaw) / 2.0



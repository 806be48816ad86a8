"""``mode = "improved"``: the paper's rig control with its three measured weaknesses fixed.

It keeps the paper's structure (eqs 1-16: a foot moves only in the air, it lands where it was,
a twist turns the swing foot, the bases follow the support foot) and changes what drives it:

- **Turning** reads each foot's twist as a fraction of that foot's own load and subtracts the
  foot's *own roll-over pattern* (``stance.StancePattern``: what d/F normally does at this
  point of a stance, learned step by step, without the part both feet share when that part
  is a turn). What is left is low-passed and averaged over the stance; a turn starts above
  3 sigma of the user's own gait noise when a second foot agrees (the last step, or the other
  foot when both are down), and eq. 16 turns it into Final_rot.
- **Stepping** drives the swing foot with the *lean*: the support foot's centre of pressure
  minus the shape of its usual heel-to-toe sweep (the sweep alone moved the paper's swing foot
  back and forth by tens of centimetres in every step), through a dead zone with hysteresis.
  The swing foot's displacement only grows during a swing and freezes at touch-down, so a stop
  never pulls a foot back.
- **Waist** adds the lean through a short critically damped low-pass instead of eq. 7's
  100-frame moving average (a second of lag).
- **Heading** is the mean of the two feet's yaws, the swing foot's included, so a turn shows
  from the first swing instead of at the next support change.

docs/algorithm.md ("improved mode") gives the reasons and the measurements.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from bridge.calibration.model import Calibration, GaitProfile
from bridge.estimator.filters import LowPass2
from bridge.estimator.paper import MIN_TOTAL_KG, PaperEstimator
from bridge.estimator.params import EstimatorParams
from bridge.estimator.rig import PHASE_AIR
from bridge.estimator.stance import COP_U, COP_V, TWIST, StancePattern, foot_signals
from bridge.geometry import Vec3

# A foot that stood still starts its roll-over about this long before the other foot lifts ...
FIRST_STANCE_LEAD_S = 0.06
# ... or when it takes this share of the weight (the shift that starts a first step).
WEIGHT_SHIFT = 0.6
# A swinging foot carrying this share of its standing load is touching down.
TOUCH_FRACTION = 0.15


@dataclass(frozen=True, slots=True)
class ImprovedParams:
    """What the improved mode adds to the paper's parameters (defaults: docs/algorithm.md)."""

    # turning
    twist_tau_s: float = 0.05     # low-pass of each foot's twist residual (two one-poles)
    twist_on: float = 0.010       # |residual d/F| that starts a turn, at least ...
    twist_off: float = 0.005      # ... and the level below which it ends, at least;
    noise_on: float = 3.0         # in units of the user's own gait noise (rms), at least
    noise_off: float = 1.5
    noise_agree: float = 3.0      # the last stance agrees with a turn beyond this many sigma ...
    agree_double: bool = True     # ... or both feet do, when both are down
    decisive: float = 3.0         # a twist this many times the start level needs no agreement
    noise_tau_s: float = 10.0     # how fast the gait noise is learned (while not turning)
    turn_leak: float = 0.1        # share of a turn's common twist learned as roll-over anyway
    turn_gain: float = 1.7        # Final_rot per step relative to the paper's eq. 16
    learn_steps: int = 6          # steps per foot learned before any turn is believed
    pattern_rate: float = 0.15    # how much of each new step goes into the learned pattern
    min_load_fraction: float = 0.25   # a foot's signals count above this share of its standing
    # stepping
    lean_tau_s: float = 0.005     # low-pass of the lean (centre of pressure residual)
    lean_on: float = 0.12         # |lean| (half-foot units) that starts travel ...
    lean_off: float = 0.03        # ... and ends it, with a calibrated gait;
    lean_on_uncalibrated: float = 0.15    # without one the roll-over's own mean stays in the
    lean_off_uncalibrated: float = 0.06   # lean, and the dead zone must cover it
    # waist
    waist_tau_s: float = 0.08     # low-pass of the waist's lean offset

    def __post_init__(self) -> None:
        if not 0 <= self.twist_off < self.twist_on:
            raise ValueError("improved: need 0 <= twist_off < twist_on")
        if not (0 <= self.lean_off < self.lean_on
                and 0 <= self.lean_off_uncalibrated < self.lean_on_uncalibrated):
            raise ValueError("improved: need 0 <= lean_off < lean_on")
        if min(self.twist_tau_s, self.lean_tau_s, self.waist_tau_s) < 0:
            raise ValueError("improved: time constants must be >= 0")


class _Foot:
    """One foot's learned pattern, filters and dead-zone state."""

    def __init__(self, standing_kg: float, p: ImprovedParams, pattern: StancePattern) -> None:
        self.standing_kg = standing_kg
        self.pattern = pattern
        self.cop_offset = ((pattern.mean(COP_U), pattern.mean(COP_V))
                           if pattern.steps_learned else (0.0, 0.0))
        self.twist = LowPass2(p.twist_tau_s)
        self.last_residual: float | None = None   # mean d/F residual of its last stance
        self.load = 0.0
        self.residual: tuple[float, float, float] | None = None
        self.run_sum = 0.0
        self.run_n = 0

    def begin_stance(self, t_s: float) -> None:
        """This foot's stance (and its roll-over) starts at ``t_s``."""
        self.pattern.landed(t_s)
        self.run_sum, self.run_n = 0.0, 0


class ImprovedEstimator(PaperEstimator):
    mode = "improved"

    def __init__(self, calibration: Calibration, params: EstimatorParams | None = None,
                 improved: ImprovedParams | None = None) -> None:
        super().__init__(calibration, params)
        self.improved = p = improved or ImprovedParams()
        stand_r, stand_l = calibration.foot_standing_kg
        self._feet = {"r": _Foot(stand_r, p, self._seed(0)), "l": _Foot(stand_l, p, self._seed(1))}
        self._turning = False
        gait = calibration.gait
        self._noise_var = (gait.twist_noise if gait is not None else p.twist_off) ** 2
        self._noise_n = 0 if gait is None else 10**6   # frames learned (a calibration: many)
        self._last_stance: float | None = None   # mean d/F residual of the last stance
        self._noise_t: float | None = None
        self._leaning = False
        self._lean = (0.0, 0.0)
        self._lean_u = LowPass2(p.lean_tau_s)
        self._lean_v = LowPass2(p.lean_tau_s)
        self._waist_x = LowPass2(p.waist_tau_s)
        self._waist_z = LowPass2(p.waist_tau_s)
        self._waist_y = LowPass2(p.waist_tau_s)
        self._swing = {"r": (0.0, 0.0), "l": (0.0, 0.0)}
        self._down = {"r": True, "l": True}
        # metres of COG per unit of lean: the paper's single-support foot COG for the same lean
        self._cog_per_lean = self.params.foot_gain[0] * sum(self._nl) / 2.0

    def _seed(self, foot: int) -> StancePattern:
        """The user's calibrated stepping pattern, or an empty one to learn from the first steps."""
        g = self.calibration.gait
        rate = self.improved.pattern_rate
        if g is None:
            return StancePattern(rate)
        return StancePattern(rate, g.pattern[foot], g.stance_s[foot], g.steps[foot])

    def gait_profile(self) -> GaitProfile | None:
        """What has been learned of the user's stepping so far (None before the first steps)."""
        r, lf = self._feet["r"].pattern, self._feet["l"].pattern
        if not (r.steps_learned and lf.steps_learned):
            return None
        return GaitProfile(stance_s=(r.stance_s, lf.stance_s),
                           pattern=(tuple(tuple(x) for x in r.table),
                                    tuple(tuple(x) for x in lf.table)),
                           steps=(r.steps_learned, lf.steps_learned),
                           twist_noise=math.sqrt(self._noise_var))

    # -- per-frame signals, before the paper's turning step ---------------------------------
    def _observe(self, key: str, cells: Sequence[float], total: float, down: bool,
                 t_s: float) -> None:
        f = self._feet[key]
        p = self.improved
        if down and not self._down[key]:
            f.begin_stance(t_s)
            f.twist.reset()
        elif not down and self._down[key]:
            self._learn(key, t_s)
            self._swing[key] = (0.0, 0.0)
            other = self._feet["l" if key == "r" else "r"].pattern
            if other.bin(t_s) is None:
                # the first step after standing, without a weight shift seen before it
                other.landed(t_s - FIRST_STANCE_LEAD_S)
        self._down[key] = down
        if (down and f.pattern.bin(t_s) is None and self._down_both()
                and total > WEIGHT_SHIFT * (self._feet["r"].load + self._feet["l"].load)):
            # a standing foot takes the weight: the first step's stance (its roll-over) starts
            f.begin_stance(t_s)
        sig = foot_signals(cells)
        if not down or sig is None or total < p.min_load_fraction * f.standing_kg:
            f.residual = None
            return
        usual = f.pattern.observe(t_s, sig)
        shape_u, shape_v = self._shape(f.pattern, usual, f.cop_offset)
        r = f.twist.update(sig[TWIST] - (usual[TWIST] if usual else 0.0), t_s)
        # the turn reads the stance so far, not one moment of it: the toe-off is the most
        # variable part of a step and is exactly when the swing foot lands
        f.run_sum += r
        f.run_n += 1
        r = f.run_sum / f.run_n
        f.residual = (r, sig[COP_U] - shape_u, sig[COP_V] - shape_v)

    def _learn(self, key: str, t_s: float) -> None:
        """A stance ended: learn it as roll-over, except for the part both feet agree on when
        that part is large enough to be a turn (a twist turns both feet the same way; roll-over
        loads them diagonally in opposite senses)."""
        f = self._feet[key]
        other = self._feet["l" if key == "r" else "r"]
        m = f.pattern.stance_twist_residual()
        turn = 0.0
        if m is not None and other.last_residual is not None:
            common = (m + other.last_residual) / 2.0
            if abs(common) >= self.improved.twist_on:
                # a turn, mostly: a share of it is learned all the same, so a bias that only
                # looks like a turn (a cell's zero creeping since the calibration) fades out
                # within a minute of stepping while a deliberate turn keeps most of its force
                turn = common * (1.0 - self.improved.turn_leak)
        f.last_residual = m
        self._last_stance = m
        f.pattern.lifted(t_s, twist_turn=turn)

    @staticmethod
    def _shape(pattern: StancePattern, usual: tuple[float, float, float] | None,
               offset: tuple[float, float]) -> tuple[float, float]:
        """The usual centre of pressure of stepping in place: the learned heel-to-toe sweep
        without its mean (so a lean the user holds for many steps is never learned away) plus
        the calibrated stance mean of stepping in place (``offset``, zero without one)."""
        if usual is None:
            return (0.0, 0.0)
        return (usual[COP_U] - pattern.mean(COP_U) + offset[0],
                usual[COP_V] - pattern.mean(COP_V) + offset[1])

    def _down_both(self) -> bool:
        return self._down["r"] and self._down["l"]

    def _weighted(self, channel: int) -> float | None:
        num = den = 0.0
        for f in self._feet.values():
            if f.residual is not None:
                num += f.load * f.residual[channel]
                den += f.load
        return num / den if den > 0 else None

    # -- the paper's hooks -------------------------------------------------------------------
    def _turn(self, cells_r: Sequence[float], cells_l: Sequence[float], total_r: float,
              total_l: float, phase: str, t_s: float) -> float:
        self._feet["r"].load, self._feet["l"].load = total_r, total_l
        self._observe("r", cells_r, total_r, phase in ("double", "right"), t_s)
        self._observe("l", cells_l, total_l, phase in ("double", "left"), t_s)
        self._update_lean(t_s)
        p = self.improved
        e = self._weighted(0)
        learned = min(f.pattern.steps_learned for f in self._feet.values()) >= p.learn_steps
        if e is None or not learned or total_r + total_l <= MIN_TOTAL_KG:
            self._turning = False
            return 0.0
        sigma = math.sqrt(self._noise_var)
        on, off = max(p.twist_on, p.noise_on * sigma), max(p.twist_off, p.noise_off * sigma)
        last = self._last_stance
        level = max(p.twist_off, p.noise_agree * sigma)
        # Consecutive steps agree: the stance that just ended twisted the same way.
        agree = last is not None and last * e > 0 and abs(last) > level
        dt = 0.0 if self._noise_t is None else max(0.0, t_s - self._noise_t)
        self._noise_t = t_s
        stepping = any(not f.pattern.standing for f in self._feet.values())
        if stepping and not (self._turning or agree) and p.noise_tau_s > 0:
            # the user's gait noise, from ordinary steps: a twist that the last step shares is
            # (the start of) a turn, and must not raise the level it has to reach
            # a plain mean of the first frames, then a slow forgetting
            self._noise_n += 1
            a = max(1.0 - math.exp(-dt / p.noise_tau_s), 1.0 / self._noise_n)
            self._noise_var += (e * e - self._noise_var) * a
        if self._turning:
            self._turning = abs(e) > off
        else:
            both = [f.residual[TWIST] for f in self._feet.values() if f.residual is not None]
            if p.agree_double and len(both) == 2:
                # both feet down and twisted the same way now: the other foot agrees at once
                agree = agree or all(r * e > 0 and abs(r) > level for r in both)
            self._turning = abs(e) > on and (agree or abs(e) > p.decisive * on)
        if not self._turning:
            return 0.0
        eff = math.copysign(abs(e) - off, e)
        # Eq. 16 with the foot's share of the load taken out: the paper divides a single-support
        # foot's twist (twice its standing load) by the standing twist maximum, so a step turns
        # by theta_max * 2 * (d/F) / (d_max/F_standing). Using the stance's residual instead of
        # this instant's load keeps the turn steady up to the landing that commits it.
        k = 2.0 * p.turn_gain * eff / self._twist_max(eff)
        return self.params.theta_max_deg * max(-1.0, min(1.0, k))

    def _twist_max(self, sign: float) -> float:
        """The calibrated full twist as a fraction of the standing foot load (mean of the feet)."""
        cal = self.calibration
        fr = [cal.twist_right_kg[k] / f.standing_kg if sign >= 0
              else -cal.twist_left_kg[k] / f.standing_kg
              for k, f in enumerate(self._feet.values())]
        return sum(fr) / len(fr)

    def _update_lean(self, t_s: float) -> None:
        p = self.improved
        u, v = self._weighted(1), self._weighted(2)
        if u is None or v is None:
            return
        u, v = self._lean_u.update(u, t_s), self._lean_v.update(v, t_s)
        mag = math.hypot(u, v)
        on, off = ((p.lean_on, p.lean_off) if self.calibration.gait is not None
                   else (p.lean_on_uncalibrated, p.lean_off_uncalibrated))
        self._leaning = mag > (off if self._leaning else on)
        if not self._leaning or mag == 0:
            self._lean = (0.0, 0.0)
        else:
            k = (mag - off) / mag
            self._lean = (u * k, v * k)

    def _swing_drive(self, foot: str, support_cog: Vec3, t_s: float) -> tuple[float, float]:
        g = self.params.foot_step_gain
        c = self._cog_per_lean
        want = (g[0] * c * self._lean[0], g[2] * c * self._lean[1])
        have = self._swing[foot]
        f = self._feet[foot]
        if f.load > TOUCH_FRACTION * f.standing_kg:
            # the foot is touching down: what the support foot reads now is the landing, not
            # the lean, so the step is where it was (the contact is confirmed a dwell later)
            return have
        # It only grows (a stop never pulls a swinging foot back), unless the lean turns round.
        if (math.hypot(*want) > math.hypot(*have)
                or want[0] * have[0] + want[1] * have[1] < 0):
            self._swing[foot] = want
        return self._swing[foot]

    def _waist_cog(self, phase: str, cog: Vec3, rcog: Vec3, lcog: Vec3, t_s: float) -> Vec3:
        c = self._cog_per_lean
        if phase == PHASE_AIR:
            return (self._waist_x.value, self._waist_y.value, self._waist_z.value)
        return (self._waist_x.update(c * self._lean[0], t_s),
                self._waist_y.update(cog[1], t_s),
                self._waist_z.update(c * self._lean[1], t_s))

    def _heading(self) -> float:
        return (self._r_yaw + self._l_yaw) / 2.0

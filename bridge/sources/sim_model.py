"""A stepping-in-place body model that produces the 8 slipper loads (for demo, tests, benchmarks).

The simulated user stands on two slippers and, depending on the current *activity*, stands
still, steps in place, leans into a direction while stepping (walking), or twists on the support
foot while stepping (turning). Each foot's load is spread over its four cells from a centre of
pressure (u right, v forward, |u| + |v| <= 1) by a planar split, plus a diagonal twist pattern
that leaves the total and the centre of pressure unchanged. Time is an argument; the noise comes
from a seeded generator, so a scenario is reproducible bit for bit.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

STRIDE_S = 1.0            # one right step + one left step
DOUBLE_SUPPORT = 0.12     # share of the stride spent shifting weight, per step
LEAN = 0.45               # centre-of-pressure shift while walking, in half-foot units
TURN_TWIST = 0.05         # twist fraction on the support foot while turning
CAL_TWIST = 0.40          # twist fraction during the calibration twists (both feet down)
RAMP_S = 0.3              # how fast lean and twist build up and fade
# On a balance board (``SimModel(board=True)``) the user turns with the board's gesture, each
# foot's centre of pressure moving fore-aft, and leans further sideways: the board reads the
# body's centre of pressure over a stride, which real walks scatter more than a foot's own
# balance (docs/algorithm.md, "On a balance board"). Assumed, as no board was measured here:
# turning while stepping moves each foot 0.3 half-foot (2.3 cm, the hips turned some 10 deg
# over feet 24 cm apart), a full twist standing 0.5; a sideways lean is 1.0 half-foot (3 cm).
BOARD_TURN_V = 0.3
BOARD_TWIST_V = 0.5
BOARD_LEAN = 1.0
# A slipper's insole is not rigid: a mass set over one cell rests mostly on that cell.
POINT_SHARE = 0.7
SWAY_COP = 0.03           # quiet-standing sway of the centre of pressure
SWAY_HZ = 0.3


# Roll-over (real walking, PhysioNet gaitpdb): a foot takes its load on the outer heel and
# leaves on the inner forefoot. Two patches carry it, their shares moving heel -> toe over the
# stance; a patch off the foot's centre loads its cells bilinearly, which is a diagonal load
# difference that eq. 12 reads as a twist, of opposite sign on the two feet.
HEEL_PATCH = (0.25, -0.7)      # (u outward, v forward), in half-foot units
FORE_PATCH = (-0.15, 0.6)
SOLE_SOFTNESS = 0.6            # how much of a patch's bilinear pattern reaches the cells
WOBBLE_HZ = 7.0                # a plain slipper's heel rocking side to side


@dataclass(frozen=True, slots=True)
class Realism:
    """What makes real slippers hard, all off by default (the scenarios stay as they were).

    ``rollover``: 0 none, 1 as in real forward walking (the diagonal bias measured on gaitpdb,
    +-0.01..0.04 of a foot's load, opposite on the two feet). ``wobble``: heel rocking, as a
    diagonal fraction of the heel's load (0.05 is a loose slipper). ``drift_kg_per_min``: each
    cell's zero creeping (HX711 and load-cell temperature drift), a seeded sign per cell.
    ``asymmetry``: -1..1, the right foot's roll-over times (1 + a), the left's times (1 - a),
    and a standing weight share of 0.5 + 0.1 a on the right."""

    rollover: float = 0.0
    wobble: float = 0.0
    drift_kg_per_min: float = 0.0
    asymmetry: float = 0.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.rollover <= 3.0 and 0.0 <= self.wobble <= 0.5
                and 0.0 <= self.drift_kg_per_min <= 10.0 and -1.0 <= self.asymmetry <= 1.0):
            raise ValueError("realism: rollover 0-3, wobble 0-0.5, drift_kg_per_min 0-10, "
                             "asymmetry -1..1")

    @property
    def active(self) -> bool:
        return bool(self.rollover or self.wobble or self.drift_kg_per_min or self.asymmetry)


def stance_progress(phase: float, right: bool) -> float | None:
    """How far through its stance a foot is (0 heel strike .. 1 toe off), None in swing."""
    ph = phase if right else (phase + 0.5) % 1.0
    end = 0.5 + DOUBLE_SUPPORT
    return ph / end if ph < end else None


def rollover_pattern(progress: float, outward: float) -> tuple[float, float, float]:
    """(u, v, diagonal fraction d/F) of a foot's two patches at a point of its stance;
    ``outward`` is +1 for the right foot (outward = +u), -1 for the left."""
    w_f = progress
    w_h = 1.0 - progress
    (uh, vh), (uf, vf) = HEEL_PATCH, FORE_PATCH
    u = outward * (w_h * uh + w_f * uf)
    v = w_h * vh + w_f * vf
    # a patch at (u, v) adds F * u * v / 2 to eq. 12's d
    d = SOLE_SOFTNESS * (w_h * (outward * uh) * vh + w_f * (outward * uf) * vf) / 2.0
    return u, v, d


@dataclass(frozen=True, slots=True)
class Activity:
    """What the simulated user does: step or not, where to lean, how to twist, on or off."""

    stepping: bool = False
    lean_u: float = 0.0     # + right
    lean_v: float = 0.0     # + forward
    twist: float = 0.0      # + right (clockwise)
    on_slippers: bool = True
    point_cell: int | None = None   # calibration: a reference mass placed over this cell
    point_mass_kg: float = 0.0


ACTIVITIES: dict[str, Activity] = {
    "empty": Activity(on_slippers=False),
    "stand": Activity(),
    "step": Activity(stepping=True),
    "walk_forward": Activity(stepping=True, lean_v=LEAN),
    "walk_backward": Activity(stepping=True, lean_v=-LEAN),
    "walk_left": Activity(stepping=True, lean_u=-LEAN),
    "walk_right": Activity(stepping=True, lean_u=LEAN),
    "turn_left": Activity(stepping=True, twist=-TURN_TWIST),
    "turn_right": Activity(stepping=True, twist=TURN_TWIST),
    "twist_left": Activity(twist=-CAL_TWIST),
    "twist_right": Activity(twist=CAL_TWIST),
}


def board_gesture(twist: float) -> float:
    """How far each foot's centre of pressure moves fore-aft on a board (half-foot units, the
    left foot forward for + right) for an activity's ``twist``: the calibration's full twist or
    a turn while stepping."""
    if twist == 0.0:
        return 0.0
    return math.copysign(BOARD_TWIST_V if abs(twist) >= CAL_TWIST else BOARD_TURN_V, twist)


def right_share(phase: float) -> float:
    """Share of body weight on the right foot at a point of the stride (phase in [0, 1))."""
    ds = DOUBLE_SUPPORT
    if phase < ds:                      # left -> right transfer
        return _smooth(phase / ds)
    if phase < 0.5:                     # right support, left foot swings
        return 1.0
    if phase < 0.5 + ds:                # right -> left transfer
        return 1.0 - _smooth((phase - 0.5) / ds)
    return 0.0                          # left support, right foot swings


def _smooth(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


def split_foot(total_kg: float, u: float, v: float, twist: float) -> tuple[float, ...]:
    """Four cell loads (toe-right, heel-right, heel-left, toe-left) of one foot.

    A rigid sole on four equal load cells tilts as a plane, so the loads are linear in the
    cells' positions: ``F/4 * (1 + u*x_k + v*z_k)`` with x_k, z_k = +-1. (A bilinear split would
    add a ``u*v`` diagonal term that reads as a twist.) ``twist`` adds the diagonal pattern the
    paper attributes to a twist of the foot, leaving total and centre of pressure unchanged.
    """
    q = total_kg / 4.0
    t = twist * q
    return (q * (1.0 + u + v) + t, q * (1.0 + u - v) - t,
            q * (1.0 - u - v) + t, q * (1.0 - u + v) - t)


class SimModel:
    """Generates loads in kg (after tare) for a simulated user, one sample per call."""

    def __init__(self, mass_kg: float = 70.0, noise_kg: float = 0.05, seed: int = 1,
                 realism: Realism | None = None, board: bool = False) -> None:
        """``board``: the user stands on a balance board, where a twist cannot be felt
        within a foot and turning is the board's gesture instead: to turn right the body's
        left side goes forward, each foot's centre of pressure moving fore-aft by
        ``board_gesture`` (the left towards its toes, the right towards its heel), and a
        sideways lean is ``BOARD_LEAN``."""
        if not 20.0 <= mass_kg <= 250.0:
            raise ValueError("simulated mass_kg must be within 20-250 kg")
        if noise_kg < 0:
            raise ValueError("noise_kg must be >= 0")
        self.mass_kg = mass_kg
        self.noise_kg = noise_kg
        self._rng = random.Random(seed)
        self.realism = realism or Realism()
        self.board = board
        # its own generator, so the default scenarios draw the same noise as before
        extra = random.Random(seed * 104729 + 7)
        self._drift_sign = tuple(extra.choice((-1.0, 1.0)) for _ in range(8))
        self._wobble_phase = (extra.uniform(0, 2 * math.pi), extra.uniform(0, 2 * math.pi))
        self._phase = DOUBLE_SUPPORT / 2.0   # weight even, as when standing
        self._stepping = False
        self._u = self._v = self._twist = self._gesture = 0.0
        self._on = 1.0
        self._t_prev: float | None = None

    def sample(self, t_s: float, activity: Activity) -> list[float]:
        dt = 0.0 if self._t_prev is None else max(0.0, t_s - self._t_prev)
        self._t_prev = t_s
        k = 1.0 - math.exp(-dt / RAMP_S) if dt > 0 else 0.0
        lean_u = activity.lean_u * (BOARD_LEAN / LEAN) if self.board else activity.lean_u
        self._u += (lean_u - self._u) * k
        if self.board:
            self._gesture += (board_gesture(activity.twist) - self._gesture) * k
        self._v += (activity.lean_v - self._v) * k
        self._twist += (activity.twist - self._twist) * k
        self._on += ((1.0 if activity.on_slippers else 0.0) - self._on) * min(1.0, 4 * k)

        self._advance_gait(dt, activity.stepping)
        r = self.realism
        share_r = right_share(self._phase) if self._stepping else 0.5 + 0.1 * r.asymmetry
        bounce = 0.08 * math.sin(4.0 * math.pi * self._phase) if self._stepping else 0.0
        weight = self.mass_kg * self._on * (1.0 + bounce)
        su = SWAY_COP * math.sin(2 * math.pi * SWAY_HZ * t_s)
        sv = SWAY_COP * math.sin(2 * math.pi * SWAY_HZ * 0.77 * t_s + 1.0)
        u, v = self._u + su, self._v + sv
        # the board's turning gesture: the feet's centres of pressure fore-aft, opposite ways
        g = self._gesture
        if not r.active:
            loads = [*split_foot(weight * share_r, u, v - g, self._twist),
                     *split_foot(weight * (1.0 - share_r), u, v + g, self._twist)]
        else:
            loads = [*self._real_foot(t_s, weight * share_r, u, v - g, right=True),
                     *self._real_foot(t_s, weight * (1.0 - share_r), u, v + g, right=False)]
        if activity.point_cell is not None:
            k, m = activity.point_cell, activity.point_mass_kg
            foot = range(0, 4) if k < 4 else range(4, 8)
            for j in foot:
                loads[j] += m * (POINT_SHARE if j == k else (1.0 - POINT_SHARE) / 3.0)
        if r.drift_kg_per_min:
            creep = r.drift_kg_per_min * t_s / 60.0
            loads = [x + sign * creep for x, sign in zip(loads, self._drift_sign, strict=True)]
        n = self.noise_kg
        if n > 0:
            gauss = self._rng.gauss
            loads = [x + gauss(0.0, n) for x in loads]
        return loads

    def _real_foot(self, t_s: float, total: float, u: float, v: float, right: bool
                   ) -> tuple[float, ...]:
        """One foot with roll-over and heel wobble on top of the lean and the twist."""
        r = self.realism
        twist = self._twist
        progress = stance_progress(self._phase, right) if self._stepping else None
        if progress is not None and r.rollover:
            k = r.rollover * (1.0 + r.asymmetry if right else 1.0 - r.asymmetry)
            du, dv, d = rollover_pattern(progress, 1.0 if right else -1.0)
            u, v = u + 0.5 * k * du, v + 0.5 * k * dv
            twist += 2.0 * k * d                  # split_foot's twist adds twist * F / 2 to d
        if r.wobble and (progress is None or progress < 0.7):   # while the heel carries load
            heel = 1.0 if progress is None else 1.0 - progress
            ph = self._wobble_phase[0 if right else 1]
            twist += 2.0 * r.wobble * heel * math.sin(2 * math.pi * WOBBLE_HZ * t_s + ph)
        return split_foot(total, u, v, twist)

    def _advance_gait(self, dt: float, want_stepping: bool) -> None:
        ds = DOUBLE_SUPPORT
        if want_stepping and not self._stepping:
            self._stepping = True
            self._phase = ds / 2.0
        elif self._stepping:
            before = self._phase
            self._phase = (self._phase + dt / STRIDE_S) % 1.0
            if not want_stepping:
                # Finish the current step and stop when the weight is even again.
                for even in (ds / 2.0, 0.5 + ds / 2.0):
                    crossed = (before < even <= self._phase) or (
                        self._phase < before and (even > before or even <= self._phase))
                    if crossed:
                        self._stepping = False
                        self._phase = ds / 2.0
                        break

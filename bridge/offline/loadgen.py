"""A second load generator, written apart from ``sources/sim_model.py``, with its assumptions
drawn at random per simulated user: the population ``slipper-bridge evaluate`` reports the worst
case over.

Where ``sim_model`` spreads a foot's load over its cells from a centre of pressure by a planar
split and adds roll-over as two fixed patches, this one models what a load cell under a sole
sees: the foot presses along a line from the heel to the toe. That line runs from the outer heel
to the inner forefoot (by a drawn amount, different on the two feet), the pressure along it is a
bump that travels heel -> toe over the stance (a drawn sweep, shape and width), and every point
of it is shared bilinearly by the four corner cells (a rigid plate on four supports). On top:

- a lean shifts the whole pressure line (sideways and fore-aft), built up with a drawn time
  constant;
- a twist is a torque about the vertical axis that a semi-restrained slipper turns into a
  sideways push of the toe one way and of the heel the other: each *pair* of cells (toe-right/
  toe-left, heel-right/heel-left) gets a diagonal difference in proportion to what that pair
  carries, the other share as one diagonal over the whole foot;
- disturbances that are *not* a twist: a loose heel rocking (heel pair only: heel-left against
  heel-right, the toe cells unchanged) and a toe-only disturbance, each at a drawn frequency,
  the same on both feet (common) or each foot its own;
- each cell's gain (+-7 %), a zero that drifts, noise; cadence 0.5-1.5 strides/s, double
  support, bounce, standing share and the roll-over of each foot drawn per user.

Time is an argument and every draw comes from one seed, so a user and a case are reproducible.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

RATE_HZ = 100.0
POINTS = tuple(-0.9 + 1.8 * i / 7 for i in range(8))   # along the foot, heel (-1) to toe (+1)
COP_REACH = 0.8     # the farthest forward or back a lean moves the centre of pressure


@dataclass(frozen=True)
class User:
    """One simulated user and pair of slippers (every field drawn by ``draw_user``)."""

    seed: int
    mass_kg: float = 70.0
    stride_hz: float = 1.0          # strides (a right and a left step) per second
    double_support: float = 0.12    # share of a stride spent shifting weight, per step
    first_shift_s: float = 0.19     # the weight shift before the first lift-off
    bounce: float = 0.05            # vertical force swing while stepping, share of the weight
    share_right: float = 0.5        # standing weight share on the right foot
    roll: tuple[float, float] = (0.15, 0.15)    # outer heel -> inner toe, half-foot (R, L)
    offset: tuple[float, float] = (0.0, 0.0)    # where each foot presses sideways (+ right)
    sweep: tuple[float, float] = (0.5, 0.5)     # how far the pressure travels heel -> toe
    centre: tuple[float, float] = (0.0, 0.0)    # where the sweep is centred along the foot
    width: float = 0.55             # width of the pressure bump along the foot
    lean_tau_s: float = 0.1         # how fast a lean or a twist builds up
    pair_twist: float = 0.7         # share of a twist that loads the pairs in proportion
    gains: tuple[float, ...] = (1.0,) * 8
    drift_kg_per_min: tuple[float, ...] = (0.0,) * 8
    noise_kg: float = 0.05
    sway: float = 0.02              # standing sway of the centre of pressure, half-foot


def draw_user(seed: int) -> User:
    """A user with every assumption drawn from the ranges of issue 16."""
    rng = random.Random(seed * 7907 + 3)
    u = rng.uniform
    asym = u(-0.4, 0.4)
    # roll 0.05-0.3 gives each foot a diagonal (the pairs' x_toe - x_heel, over 4) of up to
    # +-0.04 over a stance, and offsets of +-0.3 a sideways press of each foot: the ranges the
    # real gaitpdb walks show (up to 0.036 and 0.37), a little wider
    roll = u(0.05, 0.3)
    sweep = u(0.2, 0.8)
    return User(
        seed=seed, mass_kg=u(45.0, 110.0), stride_hz=u(0.5, 1.5),
        double_support=u(0.06, 0.2), first_shift_s=u(0.12, 0.3), bounce=u(0.0, 0.1),
        share_right=u(0.4, 0.6),
        roll=(roll * (1 + asym), roll * (1 - asym)),
        offset=(u(-0.3, 0.3), u(-0.3, 0.3)),
        sweep=(sweep * (1 + u(-0.3, 0.3)), sweep * (1 + u(-0.3, 0.3))),
        centre=(u(-0.2, 0.2), u(-0.2, 0.2)), width=u(0.4, 0.8),
        lean_tau_s=u(0.03, 0.15), pair_twist=u(0.4, 1.0),
        gains=tuple(u(0.93, 1.07) for _ in range(8)),
        drift_kg_per_min=tuple(u(-0.5, 0.5) for _ in range(8)),
        noise_kg=u(0.02, 0.15), sway=u(0.0, 0.04))


@dataclass(frozen=True)
class Disturbance:
    """A diagonal load change that is not a twist: ``pair`` "heel" or "toe" only, ``amp`` as a
    share of that pair's load, at ``hz``; ``common`` to both feet (one phase) or each its own."""

    pair: str = "heel"
    amp: float = 0.1
    hz: float = 7.0
    common: bool = True


@dataclass(frozen=True)
class Act:
    """One part of a script: stepping or not, lean (u right, v forward, half-foot) and twist
    (+ right; the diagonal share of the foot's load)."""

    seconds: float
    stepping: bool = False
    lean: tuple[float, float] = (0.0, 0.0)
    twist: float = 0.0


@dataclass
class _Foot:
    right: bool
    wobble_phase: dict[str, float] = field(default_factory=dict)


class LoadGenerator:
    """Loads in kg after tare (the slipper's sensor map), one frame per ``sample(t)``."""

    def __init__(self, user: User, disturbances: tuple[Disturbance, ...] = (),
                 fore_aft_twist: tuple[float, float] | None = None) -> None:
        """``fore_aft_twist``: the user stands on a balance board, where a twist is the
        board's gesture: each foot's pressure line moves fore-aft by the twist times these
        (right foot, left foot; + forward), instead of the slippers' pair diagonals."""
        self.user = user
        self.disturbances = disturbances
        self.fore_aft_twist = fore_aft_twist
        gait = random.Random(user.seed * 104723 + 11)
        self._first_right = gait.random() < 0.5
        self._sway_phase = gait.uniform(0, 2 * math.pi)
        self._rng = random.Random(user.seed * 31 + 5)      # the cells' noise
        # the disturbances draw from their own generator: the same user walks the same way
        # with and without them
        rng = random.Random(user.seed * 7 + 13)
        common = {d.pair + str(i): rng.uniform(0, 2 * math.pi)
                  for i, d in enumerate(disturbances)}
        self._feet = []
        for right in (True, False):
            own = {d.pair + str(i): (common[d.pair + str(i)] if d.common
                                     else rng.uniform(0, 2 * math.pi))
                   for i, d in enumerate(disturbances)}
            self._feet.append(_Foot(right, wobble_phase=own))
        self._jitter_hz = [d.hz * rng.uniform(0.9, 1.1) for d in disturbances]
        self._lean = [0.0, 0.0]
        self._twist = 0.0
        self._t: float | None = None
        self._step_t: float | None = None   # time into stepping (None: standing)
        self._stopping = False

    # -- gait ------------------------------------------------------------------------------
    def _shares(self, t: float) -> tuple[float, float, float | None, float | None]:
        """(right share, left share, right stance progress, left stance progress)."""
        u = self.user
        s0 = u.share_right
        if self._step_t is None:
            return s0, 1.0 - s0, None, None
        shift = u.first_shift_s
        ts = self._step_t
        if ts < shift:      # the first weight shift onto the first support foot
            x = _smooth(ts / shift)
            r = s0 + ((1.0 if self._first_right else 0.0) - s0) * x
            return r, 1.0 - r, None, None
        ds = u.double_support
        ph = self._phase(t, ts, shift)
        # phase 0: the right foot has just taken all the weight (the left lifts off)
        if ph < 0.5 - ds:
            r = 1.0
        elif ph < 0.5:
            r = 1.0 - _smooth((ph - (0.5 - ds)) / ds)
        elif ph < 1.0 - ds:
            r = 0.0
        else:
            r = _smooth((ph - (1.0 - ds)) / ds)
        # stance progress: the right foot lands at 1 - ds and leaves at 0.5
        span = 0.5 + ds
        pr = ((ph + ds) % 1.0) / span
        pl = ((ph + ds + 0.5) % 1.0) / span
        return r, 1.0 - r, (pr if pr <= 1.0 else None), (pl if pl <= 1.0 else None)

    def _phase(self, t: float, ts: float, shift: float) -> float:
        """Where in its stride the gait is at ``t``, ``ts`` s after the stepping started and
        ``shift`` s after the first weight shift began (0: the right foot has just taken all
        the weight; each foot's half of the stride is 0.5). A generator with another cadence
        or an uneven stride replaces this alone (benchmarks/user_behaviours.py)."""
        ph = ((ts - shift) / (1.0 / self.user.stride_hz)) % 1.0
        return (ph + 0.5) % 1.0 if not self._first_right else ph

    def sample(self, t: float, act: Act) -> list[float]:
        u = self.user
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        k = 1.0 - math.exp(-dt / u.lean_tau_s) if dt > 0 else 0.0
        self._lean[0] += (act.lean[0] - self._lean[0]) * k
        self._lean[1] += (act.lean[1] - self._lean[1]) * k
        self._twist += (act.twist - self._twist) * k
        if act.stepping and self._step_t is None:
            self._step_t = 0.0
            self._stopping = False
        elif self._step_t is not None:
            before = self._shares(t)[0]
            self._step_t += dt
            if not act.stepping:
                self._stopping = True
            if self._stopping and self._step_t > u.first_shift_s:
                after = self._shares(t)[0]
                # stop when the weight passes the standing share again
                if (before - u.share_right) * (after - u.share_right) <= 0:
                    self._step_t = None
        sr, sl, pr, pl = self._shares(t)
        stepping = self._step_t is not None
        w = u.mass_kg * (1.0 + (u.bounce * math.sin(4 * math.pi * u.stride_hz * t)
                                if stepping else 0.0))
        sway = u.sway * math.sin(2 * math.pi * 0.3 * t + self._sway_phase)
        cells = []
        for foot, share, prog in ((self._feet[0], sr, pr), (self._feet[1], sl, pl)):
            cells += self._foot(foot, w * share, prog, stepping, t, sway)
        rng = self._rng
        return [(c * g + d * t / 60.0 + rng.gauss(0.0, u.noise_kg))
                for c, g, d in zip(cells, u.gains, u.drift_kg_per_min, strict=True)]

    def _foot(self, foot: _Foot, load: float, prog: float | None, stepping: bool, t: float,
              sway: float) -> list[float]:
        """toe-right, heel-right, heel-left, toe-left of one foot."""
        u = self.user
        i = 0 if foot.right else 1
        out = 1.0 if foot.right else -1.0
        if prog is None:    # standing, or a foot that just takes or gives the weight
            centre, width, roll = 0.0, 1.2, 0.3 * u.roll[i]
        else:
            centre = u.centre[i] + u.sweep[i] * (2.0 * prog - 1.0)
            width, roll = u.width, u.roll[i]
        lu, lv = self._lean[0] + sway + u.offset[i], self._lean[1] + 0.5 * sway
        board = self.fore_aft_twist
        if board is not None:
            lv += self._twist * board[i]
        tr = hr = hl = tl = 0.0
        ws = _bump_leaning(centre, width, lv)
        total_w = sum(ws)
        for z, wz in zip(POINTS, ws, strict=True):
            x = max(-0.95, min(0.95, -out * roll * z + lu))   # outer heel .. inner toe
            zz = max(-0.95, min(0.95, z))
            f = load * wz / total_w
            xr, xl = (1 + x) / 2, (1 - x) / 2
            zt, zh = (1 + zz) / 2, (1 - zz) / 2
            tr += f * xr * zt
            hr += f * xr * zh
            hl += f * xl * zh
            tl += f * xl * zt
        toe, heel = tr + tl, hr + hl
        # a twist: the toe pushed one way, the heel the other (+ right = clockwise)
        tw = self._twist if board is None else 0.0
        pt, pu = u.pair_twist, 1.0 - u.pair_twist
        d_toe = tw * (pt * toe + pu * load / 2.0)
        d_heel = tw * (pt * heel + pu * load / 2.0)
        tr += d_toe / 2
        tl -= d_toe / 2
        hl += d_heel / 2
        hr -= d_heel / 2
        for j, d in enumerate(self.disturbances):
            ph = foot.wobble_phase[d.pair + str(j)]
            a = d.amp * math.sin(2 * math.pi * self._jitter_hz[j] * t + ph)
            if d.pair == "heel":
                hl += a * heel / 2
                hr -= a * heel / 2
            else:
                tr += a * toe / 2
                tl -= a * toe / 2
        return [tr, hr, hl, tl]

    def run(self, script: list[Act], rate_hz: float = RATE_HZ
            ) -> list[tuple[float, list[float]]]:
        """Every frame of ``script``: (t_s, loads_kg)."""
        rows = []
        t, n = 0.0, 0
        for act in script:
            end = t + act.seconds
            while t < end - 1e-9:
                rows.append((t, self.sample(t, act)))
                n += 1
                t = n / rate_hz
        return rows


def _bump(centre: float, width: float) -> tuple[list[float], float, float]:
    """The pressure bump's weights over ``POINTS``, their mean and variance."""
    ws = [math.exp(-0.5 * ((z - centre) / width) ** 2) for z in POINTS]
    total = sum(ws)
    mean = sum(w * z for w, z in zip(ws, POINTS, strict=True)) / total
    var = sum(w * (z - mean) ** 2 for w, z in zip(ws, POINTS, strict=True)) / total
    return ws, mean, var


def _bump_leaning(centre: float, width: float, lean: float) -> list[float]:
    """The bump moved so that its centre of pressure is ``lean`` further forward than it is
    without the lean (up to the cells' reach, +-``COP_REACH``).

    A lean held still puts the centre of pressure under the centre of mass, so a lean is a
    shift of the centre of pressure. Shifting the bump's centre by ``lean`` does not do that
    when the bump is wide (standing, 1.2 half-foot): it is cut off by the sole's ends, and its
    pressure centre moved 9-22 % of the lean. The bump's centre is found by Newton's method on
    the mean (d mean / d centre = variance / width^2)."""
    ws, mean, var = _bump(centre, width)
    if lean == 0.0:
        return ws
    goal = max(-COP_REACH, min(COP_REACH, mean + lean))
    c = centre + lean
    for _ in range(8):
        ws, mean, var = _bump(c, width)
        err = goal - mean
        if abs(err) < 1e-4:
            break
        c += max(-1.0, min(1.0, err * width * width / max(var, 1e-3)))
    return ws


def _smooth(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


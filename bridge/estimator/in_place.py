"""The body a tracker shows: a smooth body frame, and the hip and feet in it, moving as a body
moves (issue 31).

The estimate's feet (paper eqs 8-11) live in the world the avatar walks in: a turning foot
turns where it stands, and a step carries it a whole stride from where it lifted. Its travel
(the feet's midpoint, the heading) jumps with them: half a step in the frames a foot swings, up
to 21 deg of heading in the frame a foot lifts or lands. Taking that travel out of the world
poses does not give the user's real feet either: in a turn the feet's line on the ground turns
backwards in the heading's frame, and a side step shows a whole stride.

So the trackers are built in a *shown body frame* of their own:

- **The body** (``InPlace.body``): the travel's position and heading averaged over
  ``body_window_s`` and low-passed over ``body_smoothing_s``, the filter the VRChat sink's
  locomotion puts on the same travel before it becomes ``/input`` axes (sinks/locomotion.py's
  window and smoothing), so that in VRChat's input mode the body frame moves as the avatar is
  made to move; its speed is at most ``hip_speed_m_s``.
- **The hip**: the estimate's waist relative to the feet's midpoint (its sway), in the body's
  heading.
- **Each foot** has a *home* in the body frame, the standing width apart (x = +-half of it,
  z = 0), and:
  - a foot on the floor is *planted*: it stays where it is in the world while the body frame
    moves and turns over it (in the body frame it moves back as the body walks on, and turns
    back about the body as the body turns);
  - a swinging foot moves by the estimate's step (the step so far, in the heading of its
    lift), less the body frame's own motion, lifted as the estimate lifts it: it lands where
    the estimate's foot lands relative to the other, planted one. Its swing undoes the body's
    turn since it landed (a turn in place re-places the feet side by side, step by step), and
    at its lift it moves by the difference between the feet's centre and the estimate's
    midpoint (which moves the centre by half of it), so that drift (from the rules below, the
    speed limits and the body's lag) halves with every step;
  - the right foot stays between ``min_gap_m`` and ``max_gap_m`` right of the left one (the
    swinging foot gives way; with both down, both do), and a foot within ``max_reach_m`` of
    its home: the only ways a planted foot slides;
  - its yaw is its own twist relative to the body's heading (``max_yaw_deg`` at most).
- **Speeds**: between two frames no foot moves faster than ``foot_speed_m_s`` and the hip no
  faster than ``hip_speed_m_s``, both in the body frame (what VRChat's input mode, SteamVR and
  VMC get) and carried by the body (VRChat's travel mode): a swing's chase gets what the
  body's own motion leaves of the budget. A walking person's swinging foot peaks near 4-5 m/s
  and the body moves at walking speed, under 2 m/s (docs/algorithm.md, "Trackers that move like
  a body").

Deterministic: time is an argument; no I/O.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

from bridge.core.geometry import Pose, quat_yaw_deg, rotate_xz, wrap_deg

MAX_DT_S = 0.1      # a longer gap (a stall) counts as this long: the trackers catch up, not jump


@dataclass(frozen=True, slots=True)
class InPlaceParams:
    max_reach_m: float = 0.45   # the farthest a foot is shown from its home
    min_gap_m: float = 0.10     # right foot at least this far right of the left one (two
                                # soles side by side, centre to centre) ...
    max_gap_m: float = 0.90     # ... and at most this far
    max_yaw_deg: float = 45.0   # a foot's own twist relative to the body, at most
    foot_speed_m_s: float = 4.5     # a foot tracker's top speed between frames (issue 31: 5)
    hip_speed_m_s: float = 1.8      # the hip's, and the body frame's (issue 31: 2)
    body_window_s: float = 0.5      # the body frame: the travel averaged over this ...
    body_smoothing_s: float = 0.15  # ... then low-passed with this time constant


class InPlace(NamedTuple):
    """One frame's shown body: ``body`` in the estimate's world frame; the hip and feet in
    ``body``'s frame (on or above the floor, y as the estimate lifts them)."""

    body: Pose
    waist: Pose
    rfoot: Pose
    lfoot: Pose


class _Foot:
    __slots__ = ("down", "home_x", "lift_cos", "lift_pos", "lift_sin", "pos", "rho", "step",
                 "stood", "tx", "tz")

    def __init__(self, home_x: float) -> None:
        self.home_x = home_x
        self.stood: tuple[float, float] | None = None      # world (x, z) while it carried
        self.lift_pos: tuple[float, float] | None = None   # ... when it last lifted
        # cos and sin of -(the heading when it lifted): the step in that heading's frame
        self.lift_cos, self.lift_sin = 1.0, 0.0
        self.step = (0.0, 0.0)          # the step so far, in that frame
        self.pos = [home_x, 0.0, 0.0]   # shown, in the body frame (x, y, z)
        self.tx, self.tz = home_x, 0.0  # where it is to be shown (body frame)
        self.rho = 0.0                  # the body's turn since it landed (undone by a swing)
        self.down = True

    def follow(self, x: float, z: float, down: bool, heading_deg: float, back_x: float,
               back_z: float, ca: float, sa: float, turned: float, err_x: float,
               err_z: float) -> None:
        """One frame of the foot (the estimate's foot at world x, z): its target. ``ca``,
        ``sa``: the cos and sin of the body's turn back (-turned); ``back``: its move back."""
        if down:
            if not self.down:       # it lands where it is shown, planted from this frame on
                px, pz = self.pos[0], self.pos[2]
                self.tx = px * ca + pz * sa - back_x
                self.tz = -px * sa + pz * ca - back_z
                self.rho = turned
            else:                   # planted: the body walks and turns over it
                tx, tz = self.tx, self.tz
                self.tx = tx * ca + tz * sa - back_x
                self.tz = -tx * sa + tz * ca - back_z
                self.rho += turned
            self.stood = (x, z)
            self.down = True
            return
        if self.down or self.lift_pos is None:
            # it lifts now: its step is measured from where it stood (the estimate may move it
            # in the frame it lifts), in the heading of now; its swing undoes the body's turn
            # since it landed, and it takes the feet's centre error with it, which halves the
            # centre's (the body's drift from the estimate's feet)
            self.lift_pos = self.stood if self.stood is not None else (x, z)
            a = math.radians(-heading_deg)
            self.lift_cos, self.lift_sin = math.cos(a), math.sin(a)
            self.step = (0.0, 0.0)
            if self.rho:
                self.tx, self.tz = rotate_xz(self.rho, self.tx, self.tz)
                self.rho = 0.0
            self.tx += err_x
            self.tz += err_z
        self.down = False
        c, s = self.lift_cos, self.lift_sin
        dx, dz = x - self.lift_pos[0], z - self.lift_pos[1]
        sx, sz = dx * c + dz * s, -dx * s + dz * c
        # the step's growth this frame, less the body's own motion
        self.tx += sx - self.step[0] - back_x
        self.tz += sz - self.step[1] - back_z
        self.step = (sx, sz)


class _BodyFilter:
    """The travel (x, z, heading unwrapped) averaged over a time window, then low-passed."""

    __slots__ = ("_hist", "_sums", "_unwrapped", "out")

    def __init__(self) -> None:
        self._hist: deque[tuple[float, float, float, float, float]] = deque()
        self._sums = [0.0, 0.0, 0.0, 0.0]     # weight, x, z, heading (weighted)
        self._unwrapped: float | None = None
        self.out: list[float] | None = None

    def update(self, t_s: float, dt: float, x: float, z: float, heading_deg: float,
               window_s: float, k: float) -> list[float]:
        u = self._unwrapped
        h = heading_deg if u is None else u + wrap_deg(heading_deg - u)
        self._unwrapped = h
        w = dt if dt > 0.0 else 1e-3
        hist, sums = self._hist, self._sums
        hist.append((t_s, w, x, z, h))
        sums[0] += w
        sums[1] += w * x
        sums[2] += w * z
        sums[3] += w * h
        while len(hist) > 1 and t_s - hist[0][0] >= window_s:
            _t, w0, x0, z0, h0 = hist.popleft()
            sums[0] -= w0
            sums[1] -= w0 * x0
            sums[2] -= w0 * z0
            sums[3] -= w0 * h0
        n = sums[0]
        out = self.out
        if out is None:
            out = self.out = [x, z, h]
        else:
            out[0] += (sums[1] / n - out[0]) * k
            out[1] += (sums[2] / n - out[1]) * k
            out[2] += (sums[3] / n - out[2]) * k
        return out

    def reset(self) -> None:
        self._hist.clear()
        self._sums = [0.0, 0.0, 0.0, 0.0]
        self._unwrapped = None
        self.out = None


class InPlaceFeet:
    """The shown body frame, the hip and the feet in it (module docstring)."""

    def __init__(self, half_width_m: float, params: InPlaceParams | None = None) -> None:
        self.params = params or InPlaceParams()
        self._r, self._l = _Foot(half_width_m), _Foot(-half_width_m)
        self._filter = _BodyFilter()
        self._t: float | None = None
        self._body: tuple[float, float, float] | None = None    # x, z, heading (unwrapped)
        self._waist: list[float] | None = None
        self._last: InPlace | None = None
        self._k_dt, self._k = -1.0, 0.0

    def update(self, t_s: float, heading_deg: float, travel_x: float, travel_z: float,
               waist: Pose, rfoot: Pose, lfoot: Pose, down_r: bool, down_l: bool,
               yaws: tuple[float, float, float] | None = None) -> InPlace:
        """One frame: the estimate's world poses and travel (the feet's midpoint, the
        heading) in, the shown body out. ``yaws``: the waist's, the right and the left foot's
        yaw (deg), when the caller has them (else read from the poses)."""
        p = self.params
        r, left = self._r, self._l
        rpos, lpos, wpos = rfoot.position, lfoot.position, waist.position
        # one sum: a NaN or an infinity anywhere makes it one (so does an overflow of values
        # no pose has)
        if not math.isfinite(t_s + heading_deg + travel_x + travel_z + rpos[0] + rpos[1]
                             + rpos[2] + lpos[0] + lpos[1] + lpos[2] + wpos[0] + wpos[1]
                             + wpos[2]):
            # nothing to learn from; the last answer stands (the sinks hold bad poses too)
            if self._last is not None:
                return self._last
            half = r.home_x
            return InPlace(Pose.from_yaw(0.0, 0.0, 0.0, 0.0), Pose.from_yaw(0.0, 0.9, 0.0, 0.0),
                           Pose.from_yaw(half, 0.0, 0.0, 0.0), Pose.from_yaw(-half, 0.0, 0.0, 0.0))
        if self._t is None or t_s < self._t:
            if self._t is not None:     # time went back (a replay looped): the body frame
                self._filter.reset()    # starts over where the travel is, without a jump
                self._body = None
            dt = 0.0
        else:
            dt = t_s - self._t
            dt = dt if dt < MAX_DT_S else MAX_DT_S
        self._t = t_s

        # 1. The body frame, and how far it moved and turned this frame.
        if dt != self._k_dt:    # frames come at one rate: the low-pass's factor is kept
            self._k_dt = dt
            self._k = 1.0 - math.exp(-dt / p.body_smoothing_s) if p.body_smoothing_s > 0 else 1.0
        k = self._k
        bx, bz, bh = self._filter.update(t_s, dt, travel_x, travel_z, heading_deg,
                                         p.body_window_s, k)
        prev = self._body
        if prev is None:
            prev = (bx, bz, bh)
        mx, mz = bx - prev[0], bz - prev[1]
        moved = math.hypot(mx, mz)
        top = p.hip_speed_m_s * dt
        if moved > top:     # the body frame itself keeps to the hip's top speed
            mx, mz, moved = mx * top / moved, mz * top / moved, top
            bx, bz = prev[0] + mx, prev[1] + mz
            flt = self._filter.out
            assert flt is not None
            flt[0], flt[1] = bx, bz
        turned = bh - prev[2]
        self._body = (bx, bz, bh)
        # into the body's heading: rotate_xz(-bh, x, z) is (x * hc - z * hs, x * hs + z * hc)
        a = math.radians(bh)
        hc, hs = math.cos(a), math.sin(a)
        # a point fixed in the world, in the new body frame: turned back, and moved back
        turn_rad = math.radians(turned)
        if turn_rad:
            ca, sa = math.cos(turn_rad), -math.sin(turn_rad)
            turn_rad = abs(turn_rad)
        else:
            ca, sa = 1.0, 0.0
        back_x, back_z = mx * hc - mz * hs, mx * hs + mz * hc

        # 2. The hip: the waist's sway from the feet's midpoint, in the body's heading.
        dx, dz = wpos[0] - travel_x, wpos[2] - travel_z
        sx, sz = dx * hc - dz * hs, dx * hs + dz * hc
        want_w = [sx, wpos[1], sz]
        w = self._waist
        if w is None:
            w = self._waist = want_w
        else:
            budget = top - moved - turn_rad * math.hypot(w[0], w[2])
            _toward(w, want_w, budget)

        # 3. The feet: planted, or swinging by the estimate's step; the feet's centre kept on
        # the estimate's (the swing that lifts halves the error); then the gap and the reach.
        dx, dz = travel_x - bx, travel_z - bz
        err_x = dx * hc - dz * hs - (r.tx + left.tx) / 2.0
        err_z = dx * hs + dz * hc - (r.tz + left.tz) / 2.0
        r.follow(rpos[0], rpos[2], down_r, heading_deg, back_x, back_z, ca, sa, turned, err_x,
                 err_z)
        left.follow(lpos[0], lpos[2], down_l, heading_deg, back_x, back_z, ca, sa, turned, err_x,
                    err_z)
        gap = r.tx - left.tx
        if not p.min_gap_m <= gap <= p.max_gap_m:
            goal = p.max_gap_m if gap > p.max_gap_m else p.min_gap_m
            # the swinging foot gives way; both down, both do
            if not down_r and down_l:
                r.tx = left.tx + goal
            elif not down_l and down_r:
                left.tx = r.tx - goal
            else:
                mid = (r.tx + left.tx) / 2.0
                r.tx, left.tx = mid + goal / 2.0, mid - goal / 2.0
        first = self._last is None
        reach = p.max_reach_m
        for foot, est_y in ((r, rpos[1]), (left, lpos[1])):
            ox, oz = foot.tx - foot.home_x, foot.tz
            n = math.hypot(ox, oz)
            if n > reach:           # farther from home than a leg reaches: it slides
                foot.tx, foot.tz = foot.home_x + ox * reach / n, oz * reach / n
            want = [foot.tx, est_y, foot.tz]
            if first:
                foot.pos = want
                continue
            fx, fy, fz = old = foot.pos
            # where it is if it stays put in the world ...
            base = [fx * ca + fz * sa - back_x, fy, -fx * sa + fz * ca - back_z]
            # ... and what moving it there leaves of the frame's budget (on the wire in the body
            # frame, and carried by the body, neither over the top speed)
            carried = math.dist(old, base)
            foot.pos = base
            _toward(base, want, p.foot_speed_m_s * dt - carried)

        # 4. Yaws: each foot's own twist, and the waist's, relative to the body's heading.
        lim = p.max_yaw_deg
        if yaws is None:
            yaws = (quat_yaw_deg(waist.rotation), quat_yaw_deg(rfoot.rotation),
                    quat_yaw_deg(lfoot.rotation))
        # wrap_deg written out
        w_yaw = (yaws[0] - bh + 180.0) % 360.0 - 180.0
        r_yaw = (yaws[1] - bh + 180.0) % 360.0 - 180.0
        r_yaw = r_yaw if r_yaw < lim else lim
        r_yaw = r_yaw if r_yaw > -lim else -lim
        l_yaw = (yaws[2] - bh + 180.0) % 360.0 - 180.0
        l_yaw = l_yaw if l_yaw < lim else lim
        l_yaw = l_yaw if l_yaw > -lim else -lim
        rp, lp = r.pos, left.pos
        self._last = InPlace(
            Pose.from_yaw(bx, 0.0, bz, wrap_deg(bh)),
            Pose.from_yaw(w[0], w[1], w[2], w_yaw),
            Pose.from_yaw(rp[0], rp[1], rp[2], r_yaw),
            Pose.from_yaw(lp[0], lp[1], lp[2], l_yaw))
        return self._last


def _toward(pos: list[float], want: list[float], budget: float) -> None:
    """Move ``pos`` (in place) towards ``want`` by at most ``budget`` (none if it is not
    positive)."""
    d = math.dist(pos, want)
    if d <= budget:
        pos[:] = want
    elif budget > 0.0:
        f = budget / d
        for i in range(len(pos)):
            pos[i] += (want[i] - pos[i]) * f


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
    at its lift it takes half the difference between the feet's centre and the estimate's
    midpoint, so that drift (from the rules below, the speed limits and the body's lag)
    halves with every step;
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
                 "stood", "u")

    def __init__(self, home_x: float) -> None:
        self.home_x = home_x
        self.stood: tuple[float, float] | None = None      # world (x, z) while it carried
        self.lift_pos: tuple[float, float] | None = None   # ... when it last lifted
        # cos and sin of -(the heading when it lifted): the step in that heading's frame
        self.lift_cos, self.lift_sin = 1.0, 0.0
        self.step = (0.0, 0.0)          # the step so far, in that frame
        self.pos = [home_x, 0.0, 0.0]   # shown, in the body frame (x, y, z)
        # where it stands in the body frame with the body's turns since it landed taken out
        # (shown turned back by ``rho``): a swing undoes the turn, a planted foot keeps it
        self.u = [home_x, 0.0]
        self.rho = 0.0
        self.down = True

    def follow(self, x: float, z: float, down: bool, heading_deg: float, back: tuple[float, float],
               turned: float, centre_error: tuple[float, float]) -> None:
        """One frame of the foot (the estimate's foot at world x, z): ``u`` and ``rho``."""
        u = self.u
        if down:
            if not self.down:       # it lands where it is shown
                u[0], u[1] = self.pos[0], self.pos[2]
                self.rho = 0.0
            else:                   # planted: the body walks and turns over it
                self.rho += turned
                bx, bz = rotate_xz(self.rho, *back) if self.rho else back
                u[0] -= bx
                u[1] -= bz
            self.stood = (x, z)
            self.down = True
            return
        if self.down or self.lift_pos is None:
            # it lifts now: its step is measured from where it stood (the estimate may move it
            # in the frame it lifts), in the heading of now; it takes half the feet's centre
            # error with it (the body's drift from the estimate's feet), and its swing undoes
            # the body's turn since it landed
            self.lift_pos = self.stood if self.stood is not None else (x, z)
            a = math.radians(-heading_deg)
            self.lift_cos, self.lift_sin = math.cos(a), math.sin(a)
            self.step = (0.0, 0.0)
            u[0] += centre_error[0]
            u[1] += centre_error[1]
            self.rho = 0.0
        self.down = False
        c, s = self.lift_cos, self.lift_sin
        dx, dz = x - self.lift_pos[0], z - self.lift_pos[1]
        sx, sz = dx * c + dz * s, -dx * s + dz * c
        # the step's growth this frame, less the body's own motion
        u[0] += sx - self.step[0] - back[0]
        u[1] += sz - self.step[1] - back[1]
        self.step = (sx, sz)

    def target(self) -> list[float]:
        """Where it is to be shown (x, z in the body frame)."""
        u, rho = self.u, self.rho
        if rho == 0.0:
            return [u[0], u[1]]
        return list(rotate_xz(-rho, u[0], u[1]))

    def set_target(self, x: float, z: float) -> None:
        """A constraint moved the target: ``u`` follows."""
        self.u[0], self.u[1] = rotate_xz(self.rho, x, z) if self.rho else (x, z)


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
        mean = (sums[1] / n, sums[2] / n, sums[3] / n)
        out = self.out
        if out is None:
            out = self.out = [x, z, h]
        else:
            for i in range(3):
                out[i] += (mean[i] - out[i]) * k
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

    def update(self, t_s: float, heading_deg: float, travel_x: float, travel_z: float,
               waist: Pose, rfoot: Pose, lfoot: Pose, down_r: bool, down_l: bool) -> InPlace:
        """One frame: the estimate's world poses and travel (the feet's midpoint, the
        heading) in, the shown body out."""
        p = self.params
        r, left = self._r, self._l
        isfinite = math.isfinite
        rpos, lpos, wpos = rfoot.position, lfoot.position, waist.position
        if not (isfinite(t_s) and isfinite(heading_deg) and isfinite(travel_x)
                and isfinite(travel_z) and all(map(isfinite, rpos)) and all(map(isfinite, lpos))
                and all(map(isfinite, wpos))):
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
        k = 1.0 - math.exp(-dt / p.body_smoothing_s) if p.body_smoothing_s > 0 else 1.0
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
        # a point fixed in the world, in the new body frame: turned back, and moved back
        ca, sa = math.cos(math.radians(-turned)), math.sin(math.radians(-turned))
        back_x, back_z = rotate_xz(-bh, mx, mz)
        turn_rad = abs(math.radians(turned))

        # 2. The hip: the waist's sway from the feet's midpoint, in the body's heading.
        sx, sz = rotate_xz(-bh, wpos[0] - travel_x, wpos[2] - travel_z)
        want_w = [sx, wpos[1], sz]
        w = self._waist
        if w is None:
            w = self._waist = want_w
        else:
            budget = top - moved - turn_rad * math.hypot(w[0], w[2])
            _toward(w, want_w, budget)

        # 3. The feet: planted, or swinging by the estimate's step; the feet's centre kept on
        # the estimate's (the swing that lifts takes half the error); then the gap and the reach.
        back = (back_x, back_z)
        cx, cz = rotate_xz(-bh, travel_x - bx, travel_z - bz)
        err = (cx - (r.u[0] + left.u[0]) / 2.0, cz - (r.u[1] + left.u[1]) / 2.0)
        r.follow(rpos[0], rpos[2], down_r, heading_deg, back, turned, err)
        left.follow(lpos[0], lpos[2], down_l, heading_deg, back, turned, err)
        tr, tl = r.target(), left.target()
        gap = tr[0] - tl[0]
        if not p.min_gap_m <= gap <= p.max_gap_m:
            goal = min(p.max_gap_m, max(p.min_gap_m, gap))
            # the swinging foot gives way; both down, both do
            if not down_r and down_l:
                tr[0] = tl[0] + goal
            elif not down_l and down_r:
                tl[0] = tr[0] - goal
            else:
                mid = (tr[0] + tl[0]) / 2.0
                tr[0], tl[0] = mid + goal / 2.0, mid - goal / 2.0
        first = self._last is None
        for foot, t, est in ((r, tr, rpos), (left, tl, lpos)):
            ox, oz = _cap(t[0] - foot.home_x, t[1], p.max_reach_m)
            want = [foot.home_x + ox, est[1], oz]
            if (want[0], want[2]) != (t[0], t[1]) or gap != tr[0] - tl[0]:
                foot.set_target(want[0], want[2])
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
        r_yaw = max(-lim, min(lim, wrap_deg(quat_yaw_deg(rfoot.rotation) - bh)))
        l_yaw = max(-lim, min(lim, wrap_deg(quat_yaw_deg(lfoot.rotation) - bh)))
        w_yaw = wrap_deg(quat_yaw_deg(waist.rotation) - bh)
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


def _cap(x: float, z: float, limit: float) -> tuple[float, float]:
    """(x, z) shortened to ``limit`` when longer."""
    n = math.hypot(x, z)
    if n <= limit or n == 0.0:
        return (x, z)
    return (x * limit / n, z * limit / n)

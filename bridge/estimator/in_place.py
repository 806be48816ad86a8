"""Where the feet are under the body: the pose a foot tracker shows when the travel is taken out.

The estimate's feet (paper eqs 8-11) live in the world the avatar walks in: a turning foot
turns where it stands, and a step carries it a whole stride from where it lifted. Taking the
travel (feet midpoint, heading) out of those world poses does not give the user's real feet:

- in a turn the heading turns while the feet's line on the ground does not, so the line from
  the left to the right foot turns backwards in the heading's frame, by the whole turn, and
  the feet end crossed;
- in a side step the world feet are a whole stride apart, then crossed by the next one.

A semi-restrained user's feet never leave their place, so in the body's frame (the user's real
place, the heading taken out) each foot has a *home*, the standing width apart (x = +-half of
it, z = 0), and:

- a swinging foot is lifted as the estimate lifts it and displaced by half the step it is
  making (the step so far in the heading's frame; half, because relative to the body a foot
  travels the stride while the body travels half of it), capped at ``max_step_m``;
- a foot that lands keeps that displacement and eases back home while it carries weight, as
  a stance foot moves back under a walking body (a first-order ease of ``settle_s``);
- the right foot stays between ``min_gap_m`` and ``max_gap_m`` to the right of the left one
  (a capped side step never crosses the feet or spreads them wider than a person stands);
- each foot's yaw is its own twist relative to the heading (``max_yaw_deg`` at most), never
  the accumulated heading.

Deterministic: time is an argument; no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bridge.core.geometry import Pose, quat_yaw_deg, wrap_deg


@dataclass(frozen=True, slots=True)
class InPlaceParams:
    max_step_m: float = 0.25    # the farthest a foot is shown from its home
    min_gap_m: float = 0.10     # right foot at least this far right of the left one (two
                                # soles side by side, centre to centre) ...
    max_gap_m: float = 0.60     # ... and at most this far
    settle_s: float = 0.15      # a landed foot's ease back home
    max_yaw_deg: float = 45.0   # a foot's own twist relative to the body, at most


class _Foot:
    __slots__ = (
        "down",
        "home_x",
        "lift_cos",
        "lift_heading",
        "lift_offset",
        "lift_pos",
        "lift_sin",
        "offset",
        "stood",
    )

    def __init__(self, home_x: float) -> None:
        self.home_x = home_x
        self.stood: tuple[float, float] | None = None      # world (x, z) while it carried
        self.lift_pos: tuple[float, float] | None = None   # ... when it last lifted
        self.lift_heading = 0.0
        # cos and sin of -lift_heading (rotate_xz's, kept for the swing)
        self.lift_cos, self.lift_sin = 1.0, 0.0
        self.lift_offset = (0.0, 0.0)   # where it was shown when it lifted
        self.offset = (0.0, 0.0)    # body-frame displacement from home
        self.down = True

    def follow(self, x: float, z: float, down: bool, heading_deg: float, ease: float,
               max_step_m: float) -> None:
        """One frame of the foot at world (x, z): its body-frame offset from home."""
        if not down:
            if self.down or self.lift_pos is None:
                # it lifts now: its step is measured from where it stood (the estimate
                # may move it in the frame it lifts), in the heading of now
                self.lift_pos = self.stood if self.stood is not None else (x, z)
                self.lift_heading, self.lift_offset = heading_deg, self.offset
                a = math.radians(-heading_deg)
                self.lift_cos, self.lift_sin = math.cos(a), math.sin(a)
            # rotate_xz(-lift_heading, ...) of the step so far, its cos and sin kept
            c, s = self.lift_cos, self.lift_sin
            dx, dz = x - self.lift_pos[0], z - self.lift_pos[1]
            sx, sz = dx * c + dz * s, -dx * s + dz * c
            # half the step so far, from where the foot was shown when it lifted
            self.offset = _cap(self.lift_offset[0] + 0.5 * sx, self.lift_offset[1] + 0.5 * sz,
                               max_step_m)
        else:
            self.stood = (x, z)
            # carrying weight: back home, as a stance foot moves back under the body
            self.offset = (self.offset[0] * (1.0 - ease), self.offset[1] * (1.0 - ease))
        self.down = down


class InPlaceFeet:
    """Body-frame foot poses from the estimate's world feet (module docstring)."""

    def __init__(self, half_width_m: float, params: InPlaceParams | None = None) -> None:
        self.params = params or InPlaceParams()
        self._feet = {"r": _Foot(half_width_m), "l": _Foot(-half_width_m)}
        self._r, self._l = self._feet["r"], self._feet["l"]
        self._t: float | None = None
        self._last: tuple[Pose, Pose] | None = None

    def update(self, t_s: float, heading_deg: float, rfoot: Pose, lfoot: Pose,
               down_r: bool, down_l: bool) -> tuple[Pose, Pose]:
        """(right, left) foot in the body frame: the sole on or above the floor (y as the
        estimate lifts it), yaw relative to the heading."""
        p = self.params
        r, left = self._r, self._l
        isfinite = math.isfinite
        rpos, lpos = rfoot.position, lfoot.position
        if not (isfinite(t_s) and isfinite(heading_deg) and isfinite(rpos[0])
                and isfinite(rpos[2]) and isfinite(lpos[0]) and isfinite(lpos[2])):
            # nothing to learn from; the last answer stands (the sinks hold bad poses too)
            if self._last is not None:
                return self._last
            rfoot, lfoot = (Pose.from_yaw(r.home_x, 0.0, 0.0, 0.0),
                            Pose.from_yaw(left.home_x, 0.0, 0.0, 0.0))
            rpos, lpos = rfoot.position, lfoot.position
            heading_deg = 0.0
        if self._t is None:
            dt = 0.0
        else:
            # min(0.1, max(0.0, t_s - self._t)), without the two calls
            dt = t_s - self._t
            dt = dt if dt > 0.0 else 0.0
            dt = dt if dt < 0.1 else 0.1
        self._t = t_s
        ease = 1.0 - math.exp(-dt / p.settle_s) if p.settle_s > 0 else 1.0
        r.follow(rpos[0], rpos[2], down_r, heading_deg, ease, p.max_step_m)
        left.follow(lpos[0], lpos[2], down_l, heading_deg, ease, p.max_step_m)
        rx, lx = r.home_x + r.offset[0], left.home_x + left.offset[0]
        gap = rx - lx
        if not p.min_gap_m <= gap <= p.max_gap_m:
            want = min(p.max_gap_m, max(p.min_gap_m, gap))
            # the swinging foot gives way; both down, both do
            if not down_r and down_l:
                rx = lx + want
            elif not down_l and down_r:
                lx = rx - want
            else:
                mid = (rx + lx) / 2.0
                rx, lx = mid + want / 2.0, mid - want / 2.0
            r.offset = (rx - r.home_x, r.offset[1])
            left.offset = (lx - left.home_x, left.offset[1])
        lim = p.max_yaw_deg
        # each foot's own twist, max(-lim, min(lim, its yaw relative to the heading))
        r_yaw = wrap_deg(quat_yaw_deg(rfoot.rotation) - heading_deg)
        r_yaw = r_yaw if r_yaw < lim else lim
        r_yaw = r_yaw if r_yaw > -lim else -lim
        l_yaw = wrap_deg(quat_yaw_deg(lfoot.rotation) - heading_deg)
        l_yaw = l_yaw if l_yaw < lim else lim
        l_yaw = l_yaw if l_yaw > -lim else -lim
        self._last = (Pose.from_yaw(r.home_x + r.offset[0], rpos[1], r.offset[1], r_yaw),
                      Pose.from_yaw(left.home_x + left.offset[0], lpos[1], left.offset[1],
                                    l_yaw))
        return self._last


def _cap(x: float, z: float, limit: float) -> tuple[float, float]:
    """(x, z) shortened to ``limit`` when longer."""
    n = math.hypot(x, z)
    if n <= limit or n == 0.0:
        return (x, z)
    return (x * limit / n, z * limit / n)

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

from bridge.core.geometry import Pose, rotate_xz, wrap_deg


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
        "lift_heading",
        "lift_offset",
        "lift_pos",
        "offset",
        "stood",
    )

    def __init__(self, home_x: float) -> None:
        self.home_x = home_x
        self.stood: tuple[float, float] | None = None      # world (x, z) while it carried
        self.lift_pos: tuple[float, float] | None = None   # ... when it last lifted
        self.lift_heading = 0.0
        self.lift_offset = (0.0, 0.0)   # where it was shown when it lifted
        self.offset = (0.0, 0.0)    # body-frame displacement from home
        self.down = True


class InPlaceFeet:
    """Body-frame foot poses from the estimate's world feet (module docstring)."""

    def __init__(self, half_width_m: float, params: InPlaceParams | None = None) -> None:
        self.params = params or InPlaceParams()
        self._feet = {"r": _Foot(half_width_m), "l": _Foot(-half_width_m)}
        self._t: float | None = None
        self._last: tuple[Pose, Pose] | None = None

    def update(self, t_s: float, heading_deg: float, rfoot: Pose, lfoot: Pose,
               down_r: bool, down_l: bool) -> tuple[Pose, Pose]:
        """(right, left) foot in the body frame: the sole on or above the floor (y as the
        estimate lifts it), yaw relative to the heading."""
        p = self.params
        if not all(math.isfinite(v) for v in (t_s, heading_deg, rfoot.position[0],
                                               rfoot.position[2], lfoot.position[0],
                                               lfoot.position[2])):
            # nothing to learn from; the last answer stands (the sinks hold bad poses too)
            if self._last is not None:
                return self._last
            rfoot, lfoot = (Pose.from_yaw(self._feet["r"].home_x, 0.0, 0.0, 0.0),
                            Pose.from_yaw(self._feet["l"].home_x, 0.0, 0.0, 0.0))
            heading_deg = 0.0
        dt = 0.0 if self._t is None else min(0.1, max(0.0, t_s - self._t))
        self._t = t_s
        ease = 1.0 - math.exp(-dt / p.settle_s) if p.settle_s > 0 else 1.0
        for f, world, down in ((self._feet["r"], rfoot, down_r),
                               (self._feet["l"], lfoot, down_l)):
            x, z = world.position[0], world.position[2]
            if not down:
                if f.down or f.lift_pos is None:
                    # it lifts now: its step is measured from where it stood (the estimate
                    # may move it in the frame it lifts), in the heading of now
                    f.lift_pos = f.stood if f.stood is not None else (x, z)
                    f.lift_heading, f.lift_offset = heading_deg, f.offset
                sx, sz = rotate_xz(-f.lift_heading, x - f.lift_pos[0], z - f.lift_pos[1])
                # half the step so far, from where the foot was shown when it lifted
                f.offset = _cap((f.lift_offset[0] + 0.5 * sx, f.lift_offset[1] + 0.5 * sz),
                                p.max_step_m)
            else:
                f.stood = (x, z)
                # carrying weight: back home, as a stance foot moves back under the body
                f.offset = (f.offset[0] * (1.0 - ease), f.offset[1] * (1.0 - ease))
            f.down = down
        r, left = self._feet["r"], self._feet["l"]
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
        out = []
        for f, world in ((r, rfoot), (left, lfoot)):
            yaw = max(-p.max_yaw_deg, min(p.max_yaw_deg,
                                          wrap_deg(world.yaw_deg - heading_deg)))
            out.append(Pose.from_yaw(f.home_x + f.offset[0], world.position[1], f.offset[1],
                                     yaw))
        self._last = (out[0], out[1])
        return self._last


def _cap(v: tuple[float, float], limit: float) -> tuple[float, float]:
    n = math.hypot(*v)
    if n <= limit or n == 0.0:
        return v
    return (v[0] * limit / n, v[1] * limit / n)

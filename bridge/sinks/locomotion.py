"""Travel -> VRChat locomotion axes. The user stays in place, so the estimator's travel becomes
input: the travel velocity in the heading frame drives Vertical (forward +1) and Horizontal
(right +1), the yaw rate drives LookHorizontal (right +1).

Deterministic: time is an argument. Velocities are measured over a sliding window so the
stop-and-go of single steps becomes a steady walk, then smoothed (a first-order low-pass, so a
single jump of the travel cannot spike an axis). The walking pair (Vertical, Horizontal) has a
radial dead zone, rescaled so the axis still rises smoothly from 0 at its edge: stepping in
place, whose travel wobbles a few centimetres, sends exactly 0.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from bridge.core.geometry import rotate_xz, wrap_deg


@dataclass(frozen=True, slots=True)
class LocomotionParams:
    walk_speed_mps: float = 1.0     # travel speed that gives a full axis (+-1)
    turn_speed_dps: float = 90.0    # yaw rate that gives a full LookHorizontal
    dead_zone: float = 0.1          # |axis| below this is sent as 0 (radial for walking)
    window_s: float = 0.5           # velocity window (about one step)
    smoothing_s: float = 0.15       # time constant of the low-pass on the axes

    def __post_init__(self) -> None:
        if not (self.walk_speed_mps > 0 and self.turn_speed_dps > 0):
            raise ValueError("walk_speed_mps and turn_speed_dps must be positive")
        if not 0 <= self.dead_zone < 1:
            raise ValueError("dead_zone must be within [0, 1)")
        if self.window_s <= 0:
            raise ValueError("window_s must be positive")
        if self.smoothing_s < 0:
            raise ValueError("smoothing_s must not be negative")


@dataclass(frozen=True, slots=True)
class Axes:
    vertical: float = 0.0
    horizontal: float = 0.0
    look_horizontal: float = 0.0

    @property
    def moving(self) -> bool:
        return bool(self.vertical or self.horizontal or self.look_horizontal)


ZERO = Axes()


def _dead_zone_1d(v: float, dz: float) -> float:
    v = max(-1.0, min(1.0, v))
    if abs(v) <= dz:
        return 0.0
    return math.copysign((abs(v) - dz) / (1.0 - dz), v)


def _dead_zone_2d(a: float, b: float, dz: float) -> tuple[float, float]:
    mag = math.hypot(a, b)
    if mag <= dz:
        return 0.0, 0.0
    scale = min(1.0, (mag - dz) / (1.0 - dz)) / mag
    return max(-1.0, min(1.0, a * scale)), max(-1.0, min(1.0, b * scale))


class Locomotion:
    def __init__(self, params: LocomotionParams | None = None) -> None:
        self.params = params or LocomotionParams()
        self._hist: deque[tuple[float, float, float, float]] = deque()
        self._smooth: tuple[float, ...] = (0.0, 0.0, 0.0)
        self._t_last: float | None = None

    def reset(self) -> None:
        self._hist.clear()
        self._smooth = (0.0, 0.0, 0.0)
        self._t_last = None

    def update(self, t_s: float, x: float, z: float, heading_deg: float) -> Axes:
        p = self.params
        h = self._hist
        if h and t_s < h[-1][0]:
            self.reset()   # time went backwards (a replay looped): start over
        elif h and t_s == h[-1][0]:
            h.pop()        # a repeated timestamp replaces the sample, it does not restart
        h.append((t_s, x, z, heading_deg))
        while len(h) > 2 and t_s - h[1][0] >= p.window_s:
            h.popleft()
        t0, x0, z0, a0 = h[0]
        dt = t_s - t0
        if dt < p.window_s * 0.5:
            return ZERO
        vx, vz = (x - x0) / dt, (z - z0) / dt
        # world velocity -> the heading frame: rotate by -heading
        right, forward = rotate_xz(-heading_deg, vx, vz)
        yaw_rate = wrap_deg(heading_deg - a0) / dt
        raw = (forward / p.walk_speed_mps, right / p.walk_speed_mps, yaw_rate / p.turn_speed_dps)
        if not all(math.isfinite(v) for v in raw):
            self.reset()
            return ZERO
        step = 0.0 if self._t_last is None else t_s - self._t_last
        self._t_last = t_s
        k = 1.0 if p.smoothing_s == 0 else 1.0 - math.exp(-max(0.0, step) / p.smoothing_s)
        s = tuple(old + (new - old) * k for old, new in zip(self._smooth, raw, strict=True))
        self._smooth = s
        v, hz = _dead_zone_2d(s[0], s[1], p.dead_zone)
        return Axes(v, hz, _dead_zone_1d(s[2], p.dead_zone))

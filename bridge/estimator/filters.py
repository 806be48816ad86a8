"""Small deterministic filters for the estimator (no clocks, no I/O)."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence


class MovingAverage3:
    """Moving average of 3-vectors over the last ``window`` pushes (eq. 7's MA).

    Keeps running sums so a push costs O(1); the sums are recomputed from the buffer every
    ``window`` pushes so floating-point error cannot accumulate over hours.
    """

    def __init__(self, window: int) -> None:
        if window < 1:
            raise ValueError("moving-average window must be at least 1 frame")
        self.window = window
        self._buf: deque[tuple[float, float, float]] = deque()
        self._sx = self._sy = self._sz = 0.0
        self._pushes = 0

    def push(self, v: tuple[float, float, float]) -> None:
        buf = self._buf
        buf.append(v)
        self._sx += v[0]
        self._sy += v[1]
        self._sz += v[2]
        if len(buf) > self.window:
            old = buf.popleft()
            self._sx -= old[0]
            self._sy -= old[1]
            self._sz -= old[2]
        self._pushes += 1
        if self._pushes % self.window == 0:
            self._sx = sum(p[0] for p in buf)
            self._sy = sum(p[1] for p in buf)
            self._sz = sum(p[2] for p in buf)

    def __len__(self) -> int:
        return len(self._buf)

    def value(self) -> tuple[float, float, float]:
        n = len(self._buf)
        if n == 0:
            return (0.0, 0.0, 0.0)
        return (self._sx / n, self._sy / n, self._sz / n)


class LowPass2:
    """Two cascaded first-order low-passes with time constant ``tau_s`` each (critically damped,
    no overshoot), exact for any sample interval: the same response at 80 Hz and at 100 Hz."""

    def __init__(self, tau_s: float) -> None:
        if tau_s < 0:
            raise ValueError("low-pass time constant must be >= 0")
        self.tau_s = tau_s
        self._a: float | None = None     # None: the next sample starts the filter
        self._b = 0.0
        self._t = 0.0

    def reset(self) -> None:
        self._a = None

    def update(self, x: float, t_s: float) -> float:
        if self._a is None or self.tau_s == 0:
            self._a = self._b = x
            self._t = t_s
            return x
        dt = max(0.0, t_s - self._t)
        self._t = t_s
        k = 1.0 - math.exp(-dt / self.tau_s)
        self._a += (x - self._a) * k
        self._b += (self._a - self._b) * k
        return self._b

    @property
    def value(self) -> float:
        return self._b


class LowPass2Bank:
    """``LowPass2`` filters of one time constant that always take their samples together (a
    foot's four cells, the waist's three axes): each channel gives exactly what a LowPass2 of
    its own would, for one ``exp`` per update instead of one per channel."""

    def __init__(self, tau_s: float, channels: int) -> None:
        if tau_s < 0:
            raise ValueError("low-pass time constant must be >= 0")
        self.tau_s = tau_s
        self._a: list[float] | None = None     # None: the next samples start the filters
        self._b = [0.0] * channels
        self._t = 0.0

    def reset(self) -> None:
        self._a = None

    def update(self, xs: Sequence[float], t_s: float) -> list[float]:
        """Take one sample per channel; returns the outputs (``values``)."""
        a = self._a
        if a is None or self.tau_s == 0:
            self._a = list(xs)
            self._b = list(xs)
            self._t = t_s
            return self._b
        dt = max(0.0, t_s - self._t)
        self._t = t_s
        k = 1.0 - math.exp(-dt / self.tau_s)
        b = self._b
        for i, x in enumerate(xs):
            ai = a[i] = a[i] + (x - a[i]) * k
            b[i] += (ai - b[i]) * k
        return b

    @property
    def values(self) -> list[float]:
        """The channels' outputs (the filter's own list: read it, do not change it)."""
        return self._b

"""A foot's own roll-over pattern: what its twist and centre of pressure do over a normal stance.

A real foot takes its load on the outer heel and leaves on the inner forefoot. Over one stance the
centre of pressure sweeps heel -> toe and the diagonal load difference of eq. 12 runs a
pattern of its own (of opposite sign on the two feet), although the foot does not twist at
all. ``StancePattern`` learns that pattern per foot, as the mean of (twist, u, v) in
``BINS`` slices of the stance (time since landing over the usual stance duration), so the
estimator can subtract it and keep what the user adds: a deliberate twist, a lean.

Everything is per foot and normalised by the foot's own load, so it does not depend on body mass
or on how the weight is shared. Deterministic: time is an argument.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

BINS = 4
CHANNELS = 3            # twist fraction d/F, centre of pressure u (right), v (forward)
TWIST, COP_U, COP_V = 0, 1, 2
# A stance longer than this many usual stances is standing, not stepping: no pattern applies.
STANDING_FACTOR = 1.6
DEFAULT_STANCE_S = 0.6
MIN_STANCE_S = 0.25
MAX_STANCE_S = 1.5


def foot_signals(cells: Sequence[float]) -> tuple[float, float, float] | None:
    """(d/F, u, v) of one foot's cells (toe-right, heel-right, heel-left, toe-left): eq. 12's
    twist over the foot's load and its centre of pressure in half-foot units. None when the foot
    carries (almost) nothing."""
    tr, hr, hl, tl = cells
    f = tr + hr + hl + tl
    if f <= 1e-6:
        return None
    return (((tr + hl) - (hr + tl)) / 2.0 / f, ((tr + hr) - (hl + tl)) / f,
            ((tr + tl) - (hr + hl)) / f)


class StancePattern:
    """Learns and looks up one foot's usual (d/F, u, v) over its stance."""

    def __init__(self, rate_per_step: float = 0.15,
                 table: Sequence[Sequence[float]] | None = None,
                 stance_s: float = DEFAULT_STANCE_S, steps_learned: int = 0) -> None:
        if not 0.0 <= rate_per_step <= 1.0:
            raise ValueError("rate_per_step must be within [0, 1]")
        self.rate_per_step = rate_per_step
        self.table = ([[float(x) for x in row] for row in table] if table is not None
                      else [[0.0] * CHANNELS for _ in range(BINS)])
        if len(self.table) != BINS or any(len(row) != CHANNELS for row in self.table):
            raise ValueError(f"a stance pattern has {BINS} rows of {CHANNELS} values")
        self.stance_s = min(MAX_STANCE_S, max(MIN_STANCE_S, stance_s))
        self.steps_learned = steps_learned if table is not None else 0
        self._landed_t: float | None = None
        self._sums = [[0.0] * CHANNELS for _ in range(BINS)]
        self._counts = [0] * BINS

    def landed(self, t_s: float) -> None:
        self._landed_t = t_s
        self._sums = [[0.0] * CHANNELS for _ in range(BINS)]
        self._counts = [0] * BINS

    def mean(self, channel: int) -> float:
        """The usual value of ``channel`` over a whole stance (the mean of the slices)."""
        return sum(row[channel] for row in self.table) / BINS

    def stance_twist_residual(self) -> float | None:
        """Mean of this stance's d/F minus the usual values so far (None: nothing to compare)."""
        num = 0.0
        n = 0
        for b in range(BINS):
            if self._counts[b]:
                num += self._sums[b][TWIST] - self._counts[b] * self.table[b][TWIST]
                n += self._counts[b]
        return num / n if n else None

    def lifted(self, t_s: float, twist_turn: float = 0.0) -> None:
        """The stance ended: fold it into the pattern if it was a step (not standing).
        ``twist_turn`` is the part of this stance's d/F that was a deliberate turn: it is not
        learned as roll-over."""
        if self._landed_t is None:
            return
        dur = t_s - self._landed_t
        self._landed_t = None
        if not MIN_STANCE_S <= dur <= MAX_STANCE_S or sum(self._counts) == 0:
            return
        # a plain mean of the first steps, then an exponential forgetting of old ones
        a = max(self.rate_per_step, 1.0 / (self.steps_learned + 1))
        self.stance_s += a * (dur - self.stance_s)
        for b in range(BINS):
            n = self._counts[b]
            if n == 0:      # a stance shorter than usual: its last slices stay as they were
                continue
            mean = [self._sums[b][c] / n for c in range(CHANNELS)]
            mean[TWIST] -= twist_turn
            for c in range(CHANNELS):
                self.table[b][c] += a * (mean[c] - self.table[b][c])
        self.steps_learned += 1

    def bin(self, t_s: float) -> int | None:
        """The stance slice at ``t_s``, None in swing or when the foot is standing."""
        if self._landed_t is None:
            return None
        x = (t_s - self._landed_t) / self.stance_s
        if x >= STANDING_FACTOR:
            return None
        return max(0, min(BINS - 1, int(x * BINS)))    # never before the landing

    def observe(self, t_s: float, signals: Sequence[float]
                ) -> tuple[float, float, float] | None:
        """Record this frame of the stance; return the usual values at this point (None when
        standing, in swing, or when nothing has been learned yet)."""
        b = self.bin(t_s)
        if b is None:
            return None
        for c in range(CHANNELS):
            self._sums[b][c] += signals[c]
        self._counts[b] += 1
        if not self.steps_learned:
            return None
        # between the slices' centres, linearly: the sweep is smooth, the slices are not
        assert self._landed_t is not None
        x = min(BINS - 0.5, (t_s - self._landed_t) / self.stance_s * BINS) - 0.5
        lo = max(0, min(BINS - 1, math.floor(x)))
        hi = min(BINS - 1, lo + 1)
        w = min(1.0, max(0.0, x - lo))
        a, c = self.table[lo], self.table[hi]
        return (a[0] + w * (c[0] - a[0]), a[1] + w * (c[1] - a[1]), a[2] + w * (c[2] - a[2]))

    @property
    def standing(self) -> bool:
        """Down for longer than a step takes (or never seen landing)."""
        return self._landed_t is None

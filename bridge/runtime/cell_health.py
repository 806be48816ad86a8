"""Which load cells to trust, and what to put in place of one that cannot be trusted.

A cell is **dead** when the device flags it (``faults``: no new reading; the firmware repeats
the last good value) for ``DEAD_AFTER`` frames in a row -- a single missed reading is normal
and its held value is fine. A cell is **saturated** while its raw HX711 code sits on the
converter's rail: a broken wire or a floating input, never a load (the rail is several times a
person's weight).

The estimator must not walk on a frozen or railed number: with a dead heel cell the foot would
never look lifted, and the avatar would stop stepping or slide. So a bad cell is replaced by
what the foot's other cells imply. With one cell missing, the three others fix the foot's load
and centre of pressure, and the fourth is set so that the foot's twist (its diagonal load
difference, eq. 12) stays what it was while the user stood still: a lifted foot still reads
zero, a lean still moves the centre of pressure, and only that foot's twist is lost, so turns
get weaker instead of appearing from nowhere. With two or three missing, each takes its
standing share scaled by what the good cells carry now. A foot with no good cell at all is held
at its standing loads: it stands, and takes no phantom steps.

Bits in ``LoadFrame.status``: 0-7 the device's no-reading faults, 8-15 its flags, 16-23 the
source's saturation mask (``SATURATED_SHIFT``).
"""

from __future__ import annotations

from collections.abc import Sequence

from bridge.core.frames import SATURATED_SHIFT
from bridge.core.i18n import _
from bridge.core.layout import SLIPPERS, SensorLayout

DEAD_AFTER = 5                      # frames in a row without a reading: ~60 ms at 80 Hz


class CellHealth:
    """Tracks the cells frame by frame. ``update`` returns the mask of cells not to trust."""

    def __init__(self, dead_after: int = DEAD_AFTER, layout: SensorLayout = SLIPPERS) -> None:
        self.dead_after = dead_after
        self.layout = layout
        self._missing = [0] * layout.n       # consecutive frames without a reading
        self.dead = 0
        self.saturated = 0

    @property
    def bad(self) -> int:
        return self.dead | self.saturated

    def update(self, status: int) -> int:
        if not status & 0xFF00FF and not self.dead and not any(self._missing):
            self.saturated = 0
            return 0
        faults = status & 0xFF
        dead = 0
        for k in range(self.layout.n):
            if faults & (1 << k):
                self._missing[k] += 1
                if self._missing[k] >= self.dead_after:
                    dead |= 1 << k
            else:
                self._missing[k] = 0
        self.dead = dead
        self.saturated = (status >> SATURATED_SHIFT) & 0xFF
        return self.dead | self.saturated

    def describe(self) -> str:
        """A few words for the status line, or "" when every cell is fine."""
        bad = self.bad
        if not bad:
            return ""
        return _("estimating {cells} from the foot's other cells").format(
            cells=self.layout.describe(bad))

    def fill(self, loads: Sequence[float], standing_kg: Sequence[float], bad: int
             ) -> tuple[float, ...]:
        """``loads`` with each bad cell replaced (see the module docstring)."""
        out = list(loads)
        layout = self.layout
        for cells in layout.feet:
            good = [k for k in cells if not bad & (1 << k)]
            if len(good) == len(cells):
                continue
            if not good:              # the whole foot (its cable): its standing loads, held
                for k in cells:
                    out[k] = standing_kg[k]
                continue
            g_now = sum(loads[k] for k in good)
            g_standing = sum(standing_kg[k] for k in good)
            scale = g_now / g_standing if g_standing > 0 else 0.0
            if layout.corners and len(good) == len(cells) - 1:
                # One cell missing: three cells fix the foot's load and centre of pressure; the
                # fourth is what leaves the twist (the diagonal difference) as it was standing.
                # So the fill follows a lean, and that foot only stops reporting twists. (A
                # layout without a cell at each corner has no twist to keep: the share below.)
                (k,) = (c for c in cells if bad & (1 << c))
                diagonal = [layout.cells[c].end * layout.cells[c].side for c in cells]
                sign = diagonal[cells.index(k)]
                d_stand = sum(diagonal[i] * standing_kg[c] for i, c in enumerate(cells))
                d_good = sum(diagonal[cells.index(c)] * loads[c] for c in good)
                out[k] = max(0.0, sign * (d_stand * scale - d_good))
                continue
            for k in cells:
                if bad & (1 << k):
                    out[k] = standing_kg[k] * scale
        return tuple(out)

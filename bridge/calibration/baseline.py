"""Standing baseline without a calibration file: the mean of the first seconds of standing.

Used by ``replay`` without ``--calibration`` and by live runs on simulated or recorded sources.
The twist maxima take the documented defaults (Calibration.from_standing). Live and offline use
this same class; it keeps the samples it consumed (``held``) so the estimator can be run over
them once the baseline is known, and a live run then matches a replay of its recording.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from bridge.core.calibration import Calibration
from bridge.core.errors import CalibrationError
from bridge.core.i18n import _
from bridge.core.layout import SLIPPERS, SensorLayout

BASELINE_S = 2.0
# The total may wobble this much (standard deviation, kg) for the window to count as standing still.
STILL_MAX_STD_KG = 3.0


class StandingBaseline:
    """Collects ``seconds`` of loads and returns a Calibration once the window is full.

    With ``require_still`` (live), a window that is not still or does not look like a person on
    both slippers is dropped and taken again; ``problem`` says why. Offline (``require_still``
    False) the first window is used as the format promises, and ``still_std_kg`` tells how still
    it was.
    """

    def __init__(self, seconds: float = BASELINE_S, require_still: bool = True,
                 layout: SensorLayout = SLIPPERS) -> None:
        self.seconds = seconds
        self.layout = layout
        self.require_still = require_still
        self.problem: str | None = None
        self.still_std_kg = 0.0
        self._restart()

    def _restart(self) -> None:
        self.held: list[tuple[float, Sequence[float]]] = []
        self._sums = [0.0] * self.layout.n
        self._total_sum = self._total_sq = 0.0
        self._t0: float | None = None
        self.progress = 0.0

    def feed(self, loads_kg: Sequence[float], t_s: float) -> Calibration | None:
        if self._t0 is None:
            self._t0 = t_s
        self.held.append((t_s, loads_kg))
        sums = self._sums
        for k in range(len(sums)):
            sums[k] += loads_kg[k]
        total = sum(loads_kg)
        self._total_sum += total
        self._total_sq += total * total
        elapsed = t_s - self._t0
        self.progress = min(1.0, elapsed / self.seconds) if self.seconds > 0 else 1.0
        if elapsed + 1e-9 < self.seconds:
            return None
        return self.finish()

    def finish(self) -> Calibration | None:
        """The baseline from what has been fed so far (offline: a recording shorter than the
        window). Raises CalibrationError offline when it is not a plausible person."""
        n = len(self.held)
        if n == 0:
            if self.require_still:
                return None
            raise CalibrationError(_("no rows to take a standing baseline from"))
        mean = [s / n for s in self._sums]
        m = self._total_sum / n
        self.still_std_kg = math.sqrt(max(0.0, self._total_sq / n - m * m))
        if self.require_still and self.still_std_kg > STILL_MAX_STD_KG:
            self.problem = (f"the load moved by {self.still_std_kg:.1f} kg while taking the "
                            "standing baseline; stand still")
            self._restart()
            return None
        try:
            return Calibration.from_standing(mean, note=f"baseline: mean of first "
                                                        f"{self.seconds:g} s",
                                             layout=self.layout)
        except CalibrationError as e:
            if not self.require_still:
                raise CalibrationError(
                    f"standing baseline from the first {self.seconds:g} s: {e} (pass "
                    "--calibration FILE if the recording does not start standing)") from None
            self.problem = str(e)
            self._restart()
            return None

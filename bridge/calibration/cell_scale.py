"""Each cell's scale from a reference mass put over each cell in turn (``calibrate
--cell-mass``).

A mass over one cell of a rigid sole loads the foot's other cells too. With one capture per
cell, each foot's captures are a square system: row ``k`` holds the codes every cell of the
foot read with the mass over cell ``k``, and the scales ``g`` that make each row weigh the mass
(``rows @ g = mass``) are its solution. A system that is near singular (the mass spread
evenly) cannot tell the cells apart, and a scale far from the nominal one is a wiring fault.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from bridge.core.errors import CalibrationError
from bridge.core.i18n import _
from bridge.core.layout import RIGHT, SensorLayout

MAX_CONDITION = 50.0          # of a foot's scale system; above it the cells are not separable
SCALE_NOMINAL_FACTOR = 3.0    # a solved scale must lie within 3x of the nominal one


def solve_scales(rows: dict[int, list[float]], layout: SensorLayout, scale: Sequence[float],
                 nominal_scale: float, cell_mass_kg: float) -> list[float]:
    """``scale`` with each cell's solved from ``rows`` (cell -> its foot's codes with the
    mass over it, in the order of ``layout.feet``), or a CalibrationError that says which."""
    import numpy as np

    out = list(scale)
    for f, cells in enumerate(layout.feet):
        a = np.array([rows[k] for k in cells])
        cond = float(np.linalg.cond(a))
        if not math.isfinite(cond) or cond > MAX_CONDITION:
            raise CalibrationError(
                _("the right slipper's cells could not be told apart (the mass spread "
                  "evenly); put it right over each cell, or calibrate each cell before "
                  "mounting it") if f == RIGHT else
                _("the left slipper's cells could not be told apart (the mass spread "
                  "evenly); put it right over each cell, or calibrate each cell before "
                  "mounting it"))
        g = np.linalg.solve(a, np.full(len(cells), cell_mass_kg))
        for i, gi in enumerate(g):
            ratio = abs(gi) / nominal_scale
            if not 1 / SCALE_NOMINAL_FACTOR <= ratio <= SCALE_NOMINAL_FACTOR:
                raise CalibrationError(_(
                    "{cell}: a scale of {scale:.3g} kg per code is {ratio:.1f}x the nominal "
                    "one; check that cell and its amplifier").format(
                        cell=layout.label(cells[i]), scale=gi, ratio=ratio))
            out[cells[i]] = float(gi)
    return out

"""Reader for PhysioNet gaitpdb walking records (8 force sensors per foot at 100 Hz).

Maps each foot's 8 sensors onto the slipper's four cells with a bilinear split over the corners
of the sensor box, which keeps each foot's total and centre of pressure exact, and rescales the
Newtons (over-scaled in this data set) so the record's mean total equals the subject's mass.
The data are not shipped with slipper-bridge; see ../shared/data/gaitpdb/ATTRIBUTION.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bridge.core.errors import BridgeError
from bridge.core.i18n import _

RATE_HZ = 100.0
# Sensor coordinates (X, Y) from the data set's format.txt; X < 0 is the left foot, +Y forward.
LEFT_XY = ((-500, -800), (-700, -400), (-300, -400), (-700, 0), (-300, 0), (-700, 400),
           (-300, 400), (-500, 800))
RIGHT_XY = tuple((-x, y) for x, y in LEFT_XY)
DEFAULT_MASS_KG = 70.0


def _corner_weights(xy: tuple[tuple[int, int], ...], x_left: float, x_right: float) -> np.ndarray:
    """(8 sensors x 4 cells) bilinear weights; cells: toe-right, heel-right, heel-left, toe-left."""
    w = np.zeros((8, 4))
    for i, (x, y) in enumerate(xy):
        u = (x - x_left) / (x_right - x_left)      # 0 = the foot's left edge, 1 = right edge
        v = (y + 800) / 1600.0                     # 0 = heel, 1 = toe
        w[i] = (u * v, u * (1 - v), (1 - u) * (1 - v), (1 - u) * v)
    return w


W_LEFT = _corner_weights(LEFT_XY, -700.0, -300.0)
W_RIGHT = _corner_weights(RIGHT_XY, 300.0, 700.0)


@dataclass(frozen=True)
class GaitRecord:
    name: str
    t_s: np.ndarray            # (n,)
    loads_kg: np.ndarray       # (n, 8) in the slipper's sensor map
    total_left_kg: np.ndarray  # the record's own per-foot totals, same scale
    total_right_kg: np.ndarray
    mass_kg: float

    def rows(self) -> list[tuple[float, list[float]]]:
        """(t_s, loads_kg) per sample: what ``estimate_rows`` takes."""
        return list(zip(self.t_s.tolist(), self.loads_kg.tolist(), strict=True))


def subject_mass_kg(path: Path) -> float | None:
    """The subject's weight from demographics.txt beside the record, if it gives one."""
    demo = path.with_name("demographics.txt")
    subject = path.name.split("_")[0]
    try:
        lines = demo.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return None
    header = lines[0].split("\t") if lines else []
    if "Weight" not in header:
        return None
    col = header.index("Weight")
    for line in lines[1:]:
        parts = line.split("\t")
        if parts and parts[0] == subject and len(parts) > col:
            try:
                m = float(parts[col])
            except ValueError:
                return None
            return m if m == m and m > 0 else None
    return None


def load_record(path: str | Path) -> GaitRecord:
    p = Path(path)
    if not p.is_file():
        raise BridgeError(f"{p}: " + (_("no such file") if not p.exists() else _("not a file")))
    try:
        data = np.loadtxt(p)
    except (OSError, ValueError) as e:
        raise BridgeError(f"{p}: " + _("not a gaitpdb record ({reason})").format(reason=e)
                          ) from None
    if data.ndim != 2 or data.shape[1] != 19:
        raise BridgeError(f"{p}: " + _("expected 19 columns, found {found}").format(
            found=data.shape[-1]))
    mass = subject_mass_kg(p) or DEFAULT_MASS_KG
    scale = mass / float(np.mean(data[:, 17] + data[:, 18]))
    left = data[:, 1:9] @ W_LEFT
    right = data[:, 9:17] @ W_RIGHT
    loads = np.hstack([right, left]) * scale
    return GaitRecord(p.stem, data[:, 0], loads, data[:, 17] * scale, data[:, 18] * scale, mass)


def write_load_csv(rec: GaitRecord, out: str | Path) -> None:
    """Write a record as a load recording (the replay input format), atomically."""
    from bridge.core.atomic import atomic_open
    from bridge.protocols.csv_formats import INPUT_COLUMNS

    with atomic_open(out) as f:
        f.write(",".join(INPUT_COLUMNS) + "\n")
        for t, row in zip(rec.t_s, rec.loads_kg, strict=True):
            f.write(f"{t:.4f}," + ",".join(f"{v:.4f}" for v in row) + "\n")

"""The real walking records in subject-disjoint folds: fit on one, report on the other.

Every gaitpdb record here is a different subject's usual walk (``*_01``). The 24 records of
``gaitpdb-more`` come four per study group (controls and patients of three studies); per group
the first two by name are the **tune** fold, the other two and the four records the tests read
(``gaitpdb``) the **report** fold. Anything fitted (the improved estimator's population prior,
its contact thresholds) is fitted on *tune* only, and every figure is given on both folds.
"""

from __future__ import annotations

import os
from pathlib import Path

TUNE, REPORT = "tune", "report"
FOLDS = (TUNE, REPORT)


def shared_data() -> Path:
    """../shared/data beside the checkout (SLIPPER_SHARED_DATA overrides it)."""
    env = os.environ.get("SLIPPER_SHARED_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[4] / "shared" / "data"


def records(data: Path | None = None) -> dict[str, list[Path]]:
    """The records of each fold that are present (empty lists when the data are absent)."""
    data = shared_data() if data is None else data
    out: dict[str, list[Path]] = {TUNE: [], REPORT: []}
    more = sorted((data / "gaitpdb-more").glob("*_01.txt"))
    groups: dict[str, list[Path]] = {}
    for p in more:
        groups.setdefault(p.name[:4], []).append(p)
    for members in groups.values():
        half = len(members) // 2
        out[TUNE] += members[:half]
        out[REPORT] += members[half:]
    out[REPORT] += sorted((data / "gaitpdb").glob("*_??.txt"))
    return out

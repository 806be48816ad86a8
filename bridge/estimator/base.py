"""The one interface every estimator mode implements, and what a mode's class offers.

The pipeline, the service, replay and the tools type against these, never against a mode's
class: a mode is any class whose instances are an ``Estimator`` and which says what it lacks in
a calibration (``EstimatorMode.missing``). Both built-in modes (``paper.PaperEstimator`` and
``improved.ImprovedEstimator``) are checked against them by mypy and by
tests/test_architecture.py.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

from bridge.core.calibration import Calibration
from bridge.core.frames import RigFrame, TrackedPoses
from bridge.estimator.params import EstimatorParams


@runtime_checkable
class Estimator(Protocol):
    """Deterministic per-frame estimator: loads (kg) + time (+ poses) -> RigFrame. No I/O,
    threads or globals, so it runs identically live, in replay and in tests."""

    @property
    def mode(self) -> str: ...

    calibration: Calibration
    params: EstimatorParams
    frames: int              # frames stepped

    def step(self, loads_kg: Sequence[float], t_s: float,
             poses: TrackedPoses | None = None) -> RigFrame:
        """One frame: a finite load in kg for each cell of the calibration's layout, and
        finite poses, as the edges leave them (a source, the recording reader, the room:
        docs/architecture.md, "One frame's path")."""
        ...

    def set_untrusted_cells(self, mask: int) -> None:
        """Bit k set: cell k's load is not a reading but a fill from its foot's other cells
        (runtime/cell_health.py). A mode that reads what a fill cannot give back stops using
        it; the default does nothing."""
        ...

    def observe(self) -> dict[str, Any]:
        """What the mode read in the last frame, for research and the tools (its readings,
        levels, whether it turns): a plain dict of numbers and flags, read-only."""
        ...


class EstimatorMode(Protocol):
    """A mode's class: builds an estimator from a calibration and parameters (and the mode's
    own parameters, ``mode_params``, as keywords of its own parameter class)."""

    mode: str
    params_type: type | None         # the class of its own parameters (None: it has none)
    unused_params: tuple[str, ...]   # the EstimatorParams it does not read

    def __call__(self, calibration: Calibration, params: EstimatorParams | None = None,
                 mode_params: Any = None, /) -> Estimator: ...

    def missing(self, calibration: Calibration | None,
                mode_params: dict[str, Any] | None = None) -> str | None: ...

"""The one path from loads to an estimate: standing baseline -> cell health -> estimator.

A cell's health is what the device flags (runtime/cell_health.py) and what the loads show
(runtime/load_checks.py); a failing cell is filled from its foot's other cells. While nobody
stands on the slippers the estimator is not stepped and the last estimate is held, marked
``occupied=False``, which no output sends.

The live ``Service`` feeds it one frame per tick; ``replay``, ``evaluate`` and the benchmarks
feed it the rows of a recording (``bridge.offline.replay.estimate_rows``). Both go through this
class, so a replay of a recording reproduces the live run by construction. It is pure: no
clock, no I/O, no threads, and no error policy (the service restarts a failed estimator with
``restart``; offline a failure is a bug that stops the run). The body poses the sinks take are
computed from each step's rig once per tick (``bridge.sinks.base.Tick.body``).

Without a calibration the first ``baseline_s`` of rows are held back until the standing baseline
(their mean) is known, then estimated like the rest: each row is estimated once, in order, with
its own poses and its own cell-health mask. Live (``require_still``) a window that was not still
is taken again, and the rows before the new window stay unestimated.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

from bridge.calibration.baseline import BASELINE_S, StandingBaseline
from bridge.core.calibration import Calibration
from bridge.core.errors import CalibrationError
from bridge.core.frames import RigFrame, TrackedPoses
from bridge.core.i18n import _
from bridge.core.layout import SLIPPERS, SensorLayout
from bridge.estimator import DEFAULT_MODE, check_mode, create_estimator
from bridge.estimator.base import Estimator
from bridge.estimator.params import DEFAULT_HEIGHT_M, EstimatorParams
from bridge.runtime.cell_health import CellHealth
from bridge.runtime.load_checks import LoadChecks

# builds the estimator instead of the mode's (tools that look inside one)
Factory = Callable[[Calibration, EstimatorParams], Estimator]
# a row held back for the baseline: t_s, loads (kg), the cells not to trust, poses
_Held = tuple[float, Sequence[float], int, TrackedPoses | None]


class Pipeline:
    """Loads in, RigFrames out. ``step`` returns the rigs its row completed: none while the
    baseline holds rows back, all of them when it is taken, one per row after that."""

    def __init__(self, calibration: Calibration | None = None, *, mode: str = DEFAULT_MODE,
                 params: EstimatorParams | None = None, height_m: float = DEFAULT_HEIGHT_M,
                 param_overrides: dict[str, Any] | None = None,
                 mode_params: dict[str, dict[str, Any]] | None = None,
                 baseline_s: float | None = BASELINE_S, require_still: bool = True,
                 factory: Factory | None = None, layout: SensorLayout = SLIPPERS) -> None:
        """``baseline_s`` None: no standing baseline, the pipeline waits for ``set_calibration``
        (raw HX711 codes need a tare first). ``params`` fixes the estimator's parameters;
        otherwise they are the defaults for the user's standing loads, ``height_m`` and the
        config's ``param_overrides``. ``layout``: the cells of the rows (the source's)."""
        check_mode(mode)
        self.layout = layout
        self.mode = mode
        self.params = params
        self.height_m = height_m
        self.param_overrides = dict(param_overrides or {})
        # each mode's own parameters by mode name (the config's [improved] for "improved")
        self.mode_params = dict(mode_params or {})
        self.factory = factory
        self.health = CellHealth(layout=layout)
        # the cells the loads show failing, and whether anybody stands (from a calibration on)
        self.checks: LoadChecks | None = None
        self._told_bad = 0        # the untrusted cells the estimator was last told of
        self._last: RigFrame | None = None   # the last estimate, held while nobody stands
        self.calibration: Calibration | None = None
        self.estimator: Estimator | None = None
        self.baseline = (StandingBaseline(baseline_s, require_still, layout)
                         if calibration is None and baseline_s is not None else None)
        self._held: list[_Held] = []
        if calibration is not None:
            self.set_calibration(calibration)

    def settings(self) -> dict[str, Any]:
        """What the estimator is built from besides the calibration, as JSON values: the mode,
        the body height, the config's parameter keys and each mode's own (a recording's sidecar
        keeps them, so that its replay builds the same estimator: ``offline/replay.py``'s
        ``recorded_setup``). ``params`` fixed by a caller are not among them (no entry point of
        the command line fixes them)."""
        return {"mode": self.mode, "height_m": self.height_m,
                "params": {k: list(v) if isinstance(v, tuple) else v
                           for k, v in self.param_overrides.items()},
                "mode_params": {m: dict(v) for m, v in self.mode_params.items()}}

    @property
    def ready(self) -> bool:
        """An estimator runs (a calibration was given, or the baseline was taken)."""
        return self.estimator is not None

    def params_for(self, calibration: Calibration) -> EstimatorParams:
        return self.params or EstimatorParams.defaults_for(
            calibration.sensor_layout.to_feet(calibration.standing_kg), self.height_m,
            **self.param_overrides)

    def _build(self, calibration: Calibration) -> Estimator:
        params = self.params_for(calibration)
        if self.factory is not None:
            return self.factory(calibration, params)
        return create_estimator(calibration, self.mode, params,
                                self.mode_params.get(self.mode))

    # -- changes from outside (the service applies them in its tick) ---------------------------
    def set_calibration(self, calibration: Calibration) -> None:
        """Estimate from ``calibration`` on (a new one, captured live): the estimator restarts
        with the feet at rest, and a baseline still being taken is dropped. A calibration of
        another layout than the rows' is refused."""
        if calibration.layout != self.layout.name:
            raise CalibrationError(_(
                "this calibration is of {theirs} ({their_title}), but the source gives "
                "{ours} ({our_title}); calibrate this device").format(
                    theirs=calibration.layout, their_title=_(calibration.sensor_layout.title),
                    ours=self.layout.name, our_title=_(self.layout.title)))
        self.calibration = calibration
        self.estimator = self._build(calibration)
        self._started(calibration)
        self.baseline = None
        self._held.clear()

    def _started(self, calibration: Calibration) -> None:
        self._told_bad = 0
        self._last = None
        self.checks = LoadChecks(calibration.standing_kg, calibration.sensor_layout)

    def restart(self) -> None:
        """A fresh estimator from the calibration in use (after a failure)."""
        if self.calibration is not None:
            self.estimator = self._build(self.calibration)
            self._told_bad = 0

    def retune(self, mode: str, param_overrides: dict[str, Any], rebuild: bool = True) -> None:
        """A new mode and gains (the config's [estimator] keys); with ``rebuild`` a running
        estimator restarts with them now, otherwise they apply from the next calibration."""
        check_mode(mode)
        before = (self.mode, self.param_overrides)
        self.mode = mode
        self.param_overrides = dict(param_overrides)
        if rebuild and self.estimator is not None:
            try:
                self.restart()
            except Exception:
                # the estimator in use goes on, and the pipeline says so
                self.mode, self.param_overrides = before
                raise

    # -- the step -----------------------------------------------------------------------------
    def step(self, loads_kg: Sequence[float], t_s: float, status: int = 0,
             poses: TrackedPoses | None = None) -> tuple[RigFrame, ...]:
        """One row: its cells' health, then the estimate (or the baseline's wait)."""
        bad = self.health.update(status)
        if self.estimator is not None:
            return (self._estimate(loads_kg, t_s, bad, poses),)
        if self.baseline is None:
            return ()                 # waiting for a calibration
        self._held.append((t_s, loads_kg, bad, poses))
        calibration = self.baseline.feed(loads_kg, t_s)
        if calibration is None:
            # a live window that was not still starts again: keep only the rows it holds now
            del self._held[:len(self._held) - len(self.baseline.held)]
            return ()
        return self._took(calibration)

    def finish(self) -> tuple[RigFrame, ...]:
        """At the end of a recording shorter than the baseline's window: the baseline from the
        rows so far (raises CalibrationError offline when they are not a plausible person)."""
        if self.estimator is not None or self.baseline is None:
            return ()
        calibration = self.baseline.finish()
        return self._took(calibration) if calibration is not None else ()

    def _took(self, calibration: Calibration) -> tuple[RigFrame, ...]:
        self.calibration = calibration
        self.estimator = self._build(calibration)
        self._started(calibration)
        held, self._held = self._held, []
        return tuple(self._estimate(loads, t, bad, poses) for t, loads, bad, poses in held)

    @property
    def occupied(self) -> bool:
        """Somebody stands on the slippers (runtime/load_checks.py; True before a
        calibration)."""
        return self.checks is None or self.checks.occupied

    def describe_cells(self) -> str:
        """The cells not trusted and why, in a few words for the status ("" if none)."""
        failing = self.checks.describe() if self.checks is not None else ""
        flagged = self.health.describe()
        if failing:
            return _("{cells}: estimated from the foot's other cells, no turns").format(
                cells=failing) + ("; " + flagged if flagged else "")
        return flagged

    def _estimate(self, loads_kg: Sequence[float], t_s: float, bad: int,
                  poses: TrackedPoses | None) -> RigFrame:
        assert self.estimator is not None and self.calibration is not None
        checks = self.checks
        assert checks is not None
        bad |= checks.update(loads_kg, t_s, bad)
        if checks.held:
            return self._nobody(t_s, checks.occupied)
        if bad:   # a failing cell, from its foot's other cells (runtime/cell_health)
            loads_kg = self.health.fill(loads_kg, self.calibration.standing_kg, bad)
        if bad != self._told_bad:
            self.estimator.set_untrusted_cells(bad)
            self._told_bad = bad
        rig = self._last = self.estimator.step(loads_kg, t_s, poses)
        return rig

    def _nobody(self, t_s: float, occupied: bool) -> RigFrame:
        """Too little weight to stand on (runtime/load_checks.py): the estimator is not
        stepped (nothing it could read moves the avatar), and the last estimate is held at
        this row's time, marked when nobody stands; before any, the estimator's first frame on
        the standing loads."""
        assert self.estimator is not None and self.calibration is not None
        last = self._last
        if last is None:
            last = self._last = self.estimator.step(self.calibration.standing_kg, t_s, None)
        return dataclasses.replace(last, t_s=t_s, occupied=occupied)

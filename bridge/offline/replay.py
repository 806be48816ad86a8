"""``slipper-bridge replay``: the estimator over a load recording, offline, as fast as it goes."""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bridge.calibration.baseline import BASELINE_S, STILL_MAX_STD_KG, StandingBaseline
from bridge.core.atomic import atomic_open
from bridge.core.calibration import Calibration
from bridge.core.errors import BridgeError, CalibrationError, ConfigError, CsvFormatError
from bridge.core.frames import RigFrame, TrackedPoses
from bridge.core.i18n import _
from bridge.core.layout import MODEL_CELLS, SLIPPERS, SensorLayout
from bridge.estimator import DEFAULT_MODE, ESTIMATORS, check_mode
from bridge.estimator.params import DEFAULT_HEIGHT_M, NOMINAL_CELL_KG, EstimatorParams
from bridge.protocols.csv_formats import (
    OUTPUT_COLUMNS,
    OUTPUT_EXTRA_COLUMNS,
    output_row,
    read_load_csv,
    recording_layout,
)
from bridge.runtime.pipeline import Factory, Pipeline
from bridge.sinks.recorder import meta_path


@dataclass(frozen=True)
class ReplaySummary:
    rows: int
    duration_s: float
    travel_m: float
    heading_deg: float
    steps_r: int
    steps_l: int
    elapsed_s: float
    calibration: Calibration
    calibration_from: str = "baseline"
    warnings: list[str] = field(default_factory=list)

    @property
    def frames_per_s(self) -> float:
        return self.rows / self.elapsed_s if self.elapsed_s > 0 else math.inf

    def line(self) -> str:
        """One line for the user: what the replay estimated, how fast, from which calibration."""
        source = (_("the standing baseline of the first {seconds:g} s").format(
            seconds=BASELINE_S) if self.calibration_from == "baseline" else self.calibration_from)
        return _("{rows} rows ({seconds:.1f} s) -> travel {travel:.2f} m, heading {heading:+.1f} "
                 "deg, steps R {right} L {left}; {rate:,.0f} frames/s; calibration: "
                 "{source}").format(rows=self.rows, seconds=self.duration_s,
                                    travel=self.travel_m, heading=self.heading_deg,
                                    right=self.steps_r, left=self.steps_l,
                                    rate=self.frames_per_s, source=source)


# (t_s, loads_kg), optionally with the headset's and controllers' poses, and the status bits
Row = (tuple[float, Sequence[float]] | tuple[float, Sequence[float], TrackedPoses | None]
       | tuple[float, Sequence[float], TrackedPoses | None, int])


def estimate_rows(rows: Iterable[Row],
                  calibration: Calibration | None = None, mode: str = DEFAULT_MODE,
                  params: EstimatorParams | None = None,
                  on_calibration: Callable[[Calibration, StandingBaseline | None], None]
                  | None = None,
                  height_m: float | None = None,
                  factory: Factory | None = None,
                  param_overrides: dict[str, Any] | None = None,
                  mode_params: dict[str, dict[str, Any]] | None = None,
                  layout: SensorLayout = SLIPPERS,
                  ) -> Iterator[RigFrame]:
    """Estimate every (t_s, loads_kg) row, one RigFrame per row, in one pass, through the
    pipeline the live service runs (bridge.runtime.pipeline).

    Without ``calibration`` the rows of the first 2 s are held back until the standing baseline
    (their mean) is known, then estimated like the rest: no row is left without an estimate.
    A row may carry a third element, the headset and controller poses of that row, and a
    fourth, its status bits: a dead or saturated cell is then estimated from its foot's other
    cells, as the live service does (bridge.runtime.cell_health), so a replay gives the live
    estimate.
    ``factory`` builds the estimator instead of ``mode`` (tools that look inside one);
    ``param_overrides`` are the config's [estimator] keys (``EstimatorConfig.param_overrides``).
    ``layout``: the rows' cells (the slippers' eight, or a board recording's four).
    """
    pipe = Pipeline(calibration, mode=mode, params=params,
                    height_m=DEFAULT_HEIGHT_M if height_m is None else height_m,
                    param_overrides=param_overrides, mode_params=mode_params,
                    require_still=False, factory=factory, layout=layout)
    told = False

    def tell() -> None:
        nonlocal told
        told = True
        if on_calibration is not None:
            assert pipe.calibration is not None
            on_calibration(pipe.calibration, pipe.baseline)

    if pipe.ready:
        tell()
    for row in rows:
        rigs = pipe.step(row[1], row[0], row[3] if len(row) > 3 else 0,
                         row[2] if len(row) > 2 else None)
        if rigs and not told:
            tell()
        yield from rigs
    if not told:
        rigs = pipe.finish()
        tell()
        yield from rigs


def replay_file(in_path: str | os.PathLike[str], out_path: str | os.PathLike[str],
                calibration: Calibration | None = None, mode: str = DEFAULT_MODE,
                params: EstimatorParams | None = None,
                progress: Callable[[int, float], None] | None = None,
                height_m: float | None = None,
                param_overrides: dict[str, Any] | None = None,
                mode_params: dict[str, dict[str, Any]] | None = None,
                sidecar: bool = True) -> ReplaySummary:
    """Estimate every row of ``in_path`` into ``out_path`` (written atomically).

    Without ``calibration`` the one the recording's sidecar keeps (unless ``sidecar`` is
    False), else the standing baseline is the mean of the first 2 s and the twist maxima take
    their defaults. ``progress(rows, t_s)`` is called about once a second.
    """
    started = time.perf_counter()
    src, dst = Path(in_path), Path(out_path)
    if dst.exists() and src.exists() and dst.resolve() == src.resolve():
        raise BridgeError(f"{dst}: " + _("the output would overwrite the recording it is made "
                                         "from; choose another --out"))
    if next(read_load_csv(src), None) is None:
        raise CsvFormatError(f"{src}: " + _("has a header but no rows"))
    warnings: list[str] = []
    calibration_from = "--calibration" if calibration is not None else "baseline"
    if calibration is None and sidecar:
        calibration = recorded_calibration(src)
        if calibration is not None:
            calibration_from = meta_path(src).name
    used: list[Calibration] = []

    def took(cal: Calibration, baseline: StandingBaseline | None) -> None:
        used.append(cal)
        if baseline is not None and baseline.still_std_kg > STILL_MAX_STD_KG:
            warnings.append(_(
                "the first {seconds:g} s are not still (the total load moves by {kg:.1f} kg): "
                "the standing baseline may be off; pass --calibration FILE for a better "
                "one").format(seconds=BASELINE_S, kg=baseline.still_std_kg))

    rows = 0
    steps_r = steps_l = 0
    prev_r = prev_l = True
    rig = None
    t_first = 0.0
    next_progress = started + 1.0
    source_rows = ((r.t_s, r.loads_kg, r.poses, r.status) for r in read_load_csv(src))
    layout = recording_layout(src)
    with atomic_open(dst) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow([*OUTPUT_COLUMNS, *OUTPUT_EXTRA_COLUMNS])
        for rig in estimate_rows(source_rows, calibration, mode, params, took, height_m,
                                 param_overrides=param_overrides, mode_params=mode_params,
                                 layout=layout):
            w.writerow(output_row(rig))
            if rows == 0:
                t_first = rig.t_s
                prev_r, prev_l = rig.contact_r, rig.contact_l
            steps_r += rig.contact_r and not prev_r
            steps_l += rig.contact_l and not prev_l
            prev_r, prev_l = rig.contact_r, rig.contact_l
            rows += 1
            if progress is not None and (rows & 0xFF) == 0:
                now = time.perf_counter()
                if now >= next_progress:
                    progress(rows, rig.t_s)
                    next_progress = now + 1.0
    assert rig is not None
    travel = math.hypot(rig.travel.position[0], rig.travel.position[2])
    return ReplaySummary(rows, rig.t_s - t_first, travel, rig.heading_deg, steps_r, steps_l,
                         time.perf_counter() - started, used[0], calibration_from, warnings)


def _recorded_meta(recording: Path) -> dict[str, Any] | None:
    meta = meta_path(recording)
    if not meta.exists():
        return None
    try:
        data = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise BridgeError(f"{meta}: " + _(
            "unreadable recording metadata ({reason}); delete it or pass "
            "--calibration").format(reason=e)) from None
    return data if isinstance(data, dict) else None


@dataclass(frozen=True)
class EstimatorSetup:
    """What a replay builds its estimator from besides the calibration, and where it came
    from (a recording's sidecar, the defaults, or what the user gave)."""

    mode: str = DEFAULT_MODE
    height_m: float = DEFAULT_HEIGHT_M
    param_overrides: dict[str, Any] = field(default_factory=dict)
    mode_params: dict[str, dict[str, Any]] = field(default_factory=dict)
    origin: str = ""          # the sidecar's file name; "" for the defaults
    changes: int = 0          # live retunes during the recording (a replay uses the first)


def recorded_setup(recording: Path) -> EstimatorSetup | None:
    """The estimator settings a live run recorded in ``FILE.csv.meta.json`` (None for a
    recording without them: version 1, or no sidecar). Each is checked as the config's keys
    are: a sidecar edited by hand gets a clear line."""
    data = _recorded_meta(recording)
    est = data.get("estimator") if data is not None else None
    if est is None:
        return None
    meta = meta_path(recording)
    try:
        if not isinstance(est, dict):
            raise ConfigError(_("expected a table"))
        mode, height, params = est.get("mode"), est.get("height_m"), est.get("params", {})
        if not isinstance(mode, str):
            raise ConfigError(_("mode: expected a mode's name"))
        check_mode(mode)
        if (isinstance(height, bool) or not isinstance(height, (int, float))
                or not 0.5 <= height <= 2.5):
            raise ConfigError(_("height_m: expected a height in metres"))
        if not isinstance(params, dict):
            raise ConfigError(_("params: expected a table"))
        overrides: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                                     for k, v in params.items()}
        # what the estimator would refuse is refused here, with the sidecar's name
        EstimatorParams.defaults_for([NOMINAL_CELL_KG] * MODEL_CELLS, float(height), **overrides)
        own = est.get("mode_params", {})
        if not isinstance(own, dict) or not all(isinstance(v, dict) for v in own.values()):
            raise ConfigError(_("mode_params: expected a table of tables"))
        for name, values in own.items():
            # only the recording's own mode's are checked here; another mode's (or one this
            # version does not know) are kept for a --mode that names it, checked then
            kind = ESTIMATORS[name].params_type if name in ESTIMATORS else None
            if kind is not None and name == mode and values:
                kind(**values)
    except (ConfigError, TypeError, ValueError) as e:
        raise BridgeError(f"{meta}: estimator: {e}") from None
    changes = data.get("estimator_changes") if data is not None else None
    return EstimatorSetup(mode, float(height), overrides, own, meta.name,
                          len(changes) if isinstance(changes, list) else 0)


def recorded_calibration(recording: Path) -> Calibration | None:
    """The calibration a live run recorded in ``FILE.csv.meta.json`` (None if there is none)."""
    meta = meta_path(recording)
    data = _recorded_meta(recording)
    cal = data.get("calibration") if data is not None else None
    if cal is None:
        return None
    try:
        return Calibration.from_json_dict(cal)
    except CalibrationError as e:
        raise CalibrationError(f"{meta}: " + _("calibration: {problem}").format(problem=e)
                               ) from None

"""The status snapshot of a running service (runtime/status.py's ``Status``), assembled from its
parts: the source's link and counters, the pipeline's baseline, calibration and cells, a live
calibration's progress, the pose sources, the outputs and the VRChats discovery sees. Taken
once per tick and language, when a reader first asks (``Service.status``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Protocol

from bridge.calibration.baseline import StandingBaseline
from bridge.calibration.steps import PHASE_DONE
from bridge.core.calibration import Calibration
from bridge.core.i18n import _
from bridge.estimator import ESTIMATORS
from bridge.runtime.live_calibration import LiveCalibration
from bridge.runtime.pipeline import Pipeline
from bridge.runtime.room import RoomAnchor
from bridge.runtime.status import (
    BaselineStatus,
    CalibrationRun,
    Discovery,
    OutputStatus,
    ServiceStats,
    Status,
)
from bridge.sinks.base import Sink
from bridge.sources.base import Source
from bridge.sources.poses import PoseSource


class Service(Protocol):
    """What the snapshot reads of the running service (runtime/service.py), and nothing else."""

    source: Source
    stats: ServiceStats
    clock: Callable[[], float]
    tick_no: int
    pipeline: Pipeline
    calibrating: LiveCalibration | None
    pose_sources: list[PoseSource]
    discovery: Discovery | None
    needs_calibration: bool
    paused: bool
    room: RoomAnchor
    last_calibration: str
    last_calibration_ok: bool
    sinks: list[Sink]

    @property
    def baseline(self) -> StandingBaseline | None: ...

    @property
    def calibration(self) -> Calibration | None: ...

    @property
    def mode(self) -> str: ...

    @property
    def ready(self) -> bool: ...


def take_status(svc: Service) -> Status:
    """The state after the service's last tick, said in the current language: what
    ``Service.status()`` keeps for the tick (runtime/status.py has its fields)."""
    src, stats, now = svc.source, svc.stats, svc.clock()
    b = svc.baseline
    cal = svc.calibration
    live = svc.calibrating
    run = None
    if live is not None:
        st = live.status
        if st.phase != PHASE_DONE:   # said in this snapshot's language
            st = dataclasses.replace(st, instruction=live.capture.instruction(st.step))
        run = CalibrationRun(st, tuple(live.capture.steps), live.failed)
    poses = []
    for ps in svc.pose_sources:
        text = ps.status()
        if text:
            poses.append((ps.name, text))
    found = svc.discovery
    return Status(
        tick=svc.tick_no, wall_s=now, device=src.describe(),
        activity=src.current_activity, link=src.status(), state_reason=src.state_reason,
        device_ok=src.device_ok, finished=src.finished, error=src.error,
        dropped_frames=src.dropped_frames, bad_frames=src.bad_frames,
        crc_errors=src.crc_errors, frames=stats.frames, rate_in_hz=stats.rate_in_hz,
        last_frame_wall_s=stats.last_frame_wall_s, loads_kg=stats.last_loads,
        layout=src.layout,
        rig=stats.last_rig, mode=svc.mode, ready=svc.ready,
        needs_calibration=svc.needs_calibration,
        standing_kg=tuple(cal.standing_kg) if cal is not None else None,
        baseline=BaselineStatus(b.progress, b.seconds, b.problem) if b is not None else None,
        cells=svc.pipeline.describe_cells(), occupied=svc.pipeline.occupied,
        missing=_missing(svc, cal),
        paused=svc.paused,
        recenter_in_s=(max(0.0, svc.room.recenter_at - now)
                       if svc.room.recenter_at is not None else None),
        calibrating=run, last_calibration=svc.last_calibration,
        last_calibration_ok=svc.last_calibration_ok, poses=tuple(poses),
        outputs=tuple(OutputStatus(s.name, s.state(), s.health(), s.paused, s.axes)
                      for s in svc.sinks if s.is_output),
        vrchats=found.targets() if found is not None else (),
        vrchat_prefer=found.prefer if found is not None else None)


def _missing(svc: Service, cal: Calibration | None) -> str:
    """What the estimator mode lacks in the calibration in use, said in the snapshot's
    language ("" when nothing, or before there is one)."""
    if cal is None:
        return ""
    text = ESTIMATORS[svc.mode].missing(cal, svc.pipeline.mode_params.get(svc.mode))
    return _(text) if text else ""

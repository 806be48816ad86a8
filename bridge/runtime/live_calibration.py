"""A calibration captured from the running service's own frames (the tray, later the dashboard).

The command line's ``calibrate`` owns its source; a running service already holds the device, so
this feeds the service's frames into the same CalibrationCapture state machine, one per tick.
On success the file is written atomically (unless the slippers are simulated and no file was
named) and the service swaps to the new calibration without a restart.
"""

from __future__ import annotations

import logging
from pathlib import Path

from bridge.calibration.capture import CalibrationCapture, CaptureStatus
from bridge.core.calibration import Calibration, save_calibration
from bridge.core.frames import LoadFrame
from bridge.sources.base import Source

log = logging.getLogger(__name__)


class LiveCalibration:
    """One guided capture. ``feed`` it each frame; it returns the Calibration once complete."""

    def __init__(self, source: Source, save_to: Path | None, countdown_s: float = 3.0,
                 user_mass_kg: float | None = None, walk: bool = True) -> None:
        self.source = source
        self.save_to = save_to
        self.capture = CalibrationCapture(units=source.unit, user_mass_kg=user_mass_kg,
                                          countdown_s=countdown_s, walk=walk)
        self.status: CaptureStatus = self.capture.status
        self.result: Calibration | None = None
        self.saved_to: Path | None = None

    @property
    def failed(self) -> bool:
        return self.capture.failed

    def retry(self) -> None:
        self.capture.retry()
        self.status = self.capture.status

    def feed(self, frame: LoadFrame) -> Calibration | None:
        if self.result is not None or self.capture.failed:
            return None
        self.source.follow_calibration_step(self.capture.step)   # a simulated user does it
        self.status = self.capture.feed(frame.values, frame.t_s, frame.status & 0xFF)
        if not self.capture.done:
            return None
        result = self.capture.result
        assert result is not None
        if self.save_to is not None:
            self.save_to.parent.mkdir(parents=True, exist_ok=True)
            save_calibration(result, self.save_to)
            self.saved_to = self.save_to
            log.info("calibration written to %s", self.save_to)
        self.result = result
        self.end()
        return result

    def end(self) -> None:
        """Give the simulated user back to the scenario's script."""
        self.source.follow_calibration_step(None)

"""One guided calibration, driven from a source's frames: the one driver of the command line's
``calibrate`` (which owns its source) and of the tray's and the dashboard's Calibrate (which
feed the running service's frames, one per tick).

It checks its options once for every front end (``check_masses``: the body mass, the reference
mass that gives each cell its own scale, which only raw HX711 codes can use), tells a simulated
user which step to do, feeds the CalibrationCapture state machine, and on success writes the
file atomically (unless the slippers are simulated and no file was named). A file that cannot
be written is one line, and the previous calibration stays as it was.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

from bridge.calibration.capture import CalibrationCapture, CaptureStatus
from bridge.core.calibration import MAX_BODY_KG, MIN_BODY_KG, Calibration, save_calibration
from bridge.core.errors import CalibrationError, ConfigError
from bridge.core.frames import LoadFrame
from bridge.core.i18n import _
from bridge.sources.base import UNIT_COUNTS, Source

log = logging.getLogger(__name__)

CELL_MASS_KG = (0.2, 200.0)      # a reference mass one cell can carry and resolve


def check_masses(source: Source | None, user_mass_kg: float | None, cell_mass_kg: float | None,
                 names: tuple[str, str] = ("--mass", "--cell-mass")) -> None:
    """A ConfigError, naming the option as the front end calls it (``names``), for a body mass
    or a reference mass no calibration can use (with ``source``, also for a reference mass
    where the source gives kg already)."""
    mass_name, cell_name = names
    if user_mass_kg is not None and not (math.isfinite(user_mass_kg)
                                         and MIN_BODY_KG <= user_mass_kg <= MAX_BODY_KG):
        raise ConfigError(_("{name} {mass:g}: give your body mass in kg ({lo:g}-{hi:g})").format(
            name=mass_name, mass=user_mass_kg, lo=MIN_BODY_KG, hi=MAX_BODY_KG))
    if cell_mass_kg is None:
        return
    lo, hi = CELL_MASS_KG
    if not (math.isfinite(cell_mass_kg) and lo <= cell_mass_kg <= hi):
        raise ConfigError(_("{name} {mass:g}: give the reference mass in kg ({lo:g}-{hi:g})")
                          .format(name=cell_name, mass=cell_mass_kg, lo=lo, hi=hi))
    if source is not None and source.unit != UNIT_COUNTS:
        raise ConfigError(_("{name} needs a source of raw HX711 codes; {source} gives kg "
                            "already").format(name=cell_name, source=source.describe()))


class LiveCalibration:
    """One guided capture. ``begin`` it in the thread that reads the source, ``feed`` it each
    frame; it returns the Calibration once complete (saved to ``save_to`` when given)."""

    def __init__(self, source: Source, save_to: Path | None, countdown_s: float = 3.0,
                 user_mass_kg: float | None = None, walk: bool = True,
                 cell_mass_kg: float | None = None) -> None:
        self.source = source
        self.save_to = save_to
        self.cell_mass_kg = cell_mass_kg
        self.capture = CalibrationCapture(units=source.unit, user_mass_kg=user_mass_kg,
                                          countdown_s=countdown_s, cell_mass_kg=cell_mass_kg,
                                          walk=walk, layout=source.layout)
        self.status: CaptureStatus = self.capture.status
        self.result: Calibration | None = None
        self.saved_to: Path | None = None

    @property
    def failed(self) -> bool:
        return self.capture.failed

    @property
    def done(self) -> bool:
        return self.capture.done

    def begin(self) -> None:
        """A simulated user starts on the first step."""
        self._follow()

    def retry(self) -> None:
        self.capture.retry()
        self.status = self.capture.status
        self._follow()

    def feed(self, frame: LoadFrame) -> Calibration | None:
        if self.result is not None or self.capture.failed:
            return None
        self.status = self.capture.feed(frame.values, frame.t_s, frame.status & 0xFF)
        if not self.capture.done:
            self._follow()        # the step may have changed: a simulated user does it
            return None
        result = self.capture.result
        assert result is not None
        self.end()
        if self.save_to is not None:
            self._save(result, self.save_to)
        self.result = result
        return result

    def outcome(self) -> tuple[str, str]:
        """How a completed capture ended: for the user (their language), for the log."""
        assert self.result is not None
        kg = sum(self.result.standing_kg)
        # what the user should know of it (a board that hid the twist), after a semicolon
        notes = "".join("; " + n for n in self.capture.notes)
        if self.saved_to is not None:
            return (_("calibration complete: {kg:.1f} kg, saved to {file}").format(
                        kg=kg, file=self.saved_to) + notes,
                    f"calibration complete: {kg:.1f} kg, saved to {self.saved_to}" + notes)
        return (_("calibration complete: {kg:.1f} kg, in use until the bridge stops "
                  "(simulated slippers: not saved)").format(kg=kg) + notes,
                f"calibration complete: {kg:.1f} kg, in use until the bridge stops "
                "(simulated slippers: not saved)" + notes)

    def end(self) -> None:
        """Give the simulated user back to the scenario's script."""
        self.source.follow_calibration_step(None)

    def _follow(self) -> None:
        self.source.follow_calibration_step(self.capture.step, self.cell_mass_kg)

    def _save(self, result: Calibration, path: Path) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            save_calibration(result, path)
        except OSError as e:
            raise CalibrationError(_(
                "{file}: cannot write the calibration ({error}); the previous calibration, if "
                "any, is unchanged").format(file=path, error=e.strerror or e)) from None
        self.saved_to = path
        log.info("calibration written to %s", path)

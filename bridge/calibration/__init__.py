"""Calibration: the stored file (model), its capture flow (capture) and auto-baselines."""

from bridge.core.calibration import Calibration, load_calibration, save_calibration

__all__ = ["Calibration", "load_calibration", "save_calibration"]

"""Estimators: loads (kg) + time (+ poses) -> RigFrame. Select one by mode name."""

from __future__ import annotations

from bridge.core.calibration import Calibration
from bridge.core.errors import ConfigError
from bridge.core.i18n import _
from bridge.estimator.improved import ImprovedEstimator
from bridge.estimator.paper import PaperEstimator
from bridge.estimator.params import EstimatorParams

# mode name -> its estimator: a mode is a PaperEstimator subclass (overriding its hooks) and one
# entry here (docs/architecture.md, "Adding things")
ESTIMATORS: dict[str, type[PaperEstimator]] = {"paper": PaperEstimator,
                                               "improved": ImprovedEstimator}
MODES = tuple(ESTIMATORS)
# issue 30: improved measures better on every held-out case but one (docs/performance.md); a
# configuration of version 3 or older that names no mode got "paper" (config/migrate.py)
DEFAULT_MODE = "improved"


def check_mode(mode: str) -> None:
    """Raise ConfigError unless ``mode`` names an estimator."""
    if mode not in ESTIMATORS:
        raise ConfigError(_("unknown estimator mode {mode}; choose one of: {modes}").format(
            mode=repr(mode), modes=", ".join(ESTIMATORS)))


def create_estimator(calibration: Calibration, mode: str = DEFAULT_MODE,
                     params: EstimatorParams | None = None) -> PaperEstimator:
    """Build the estimator for ``mode`` ("paper" is the faithful baseline; "improved" reads each
    slipper's toe and heel pairs over stances, against false turns and drift:
    docs/algorithm.md)."""
    check_mode(mode)
    return ESTIMATORS[mode](calibration, params)


__all__ = ["DEFAULT_MODE", "ESTIMATORS", "MODES", "EstimatorParams", "ImprovedEstimator",
           "PaperEstimator", "check_mode", "create_estimator"]

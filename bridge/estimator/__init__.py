"""Estimators: loads (kg) + time (+ poses) -> RigFrame. Select one by mode name."""

from __future__ import annotations

from typing import Any

from bridge.core.calibration import Calibration
from bridge.core.errors import ConfigError
from bridge.core.i18n import _
from bridge.estimator.base import Estimator, EstimatorMode
from bridge.estimator.improved import ImprovedEstimator
from bridge.estimator.improved_params import ImprovedParams
from bridge.estimator.paper import PaperEstimator
from bridge.estimator.params import EstimatorParams

# mode name -> its estimator: a mode is a class whose instances are an ``Estimator``
# (estimator/base.py; both built-in ones subclass PaperEstimator and override its hooks) and one
# entry here (docs/architecture.md, "Adding things")
ESTIMATORS: dict[str, EstimatorMode] = {"paper": PaperEstimator,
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
                     params: EstimatorParams | None = None,
                     mode_params: dict[str, Any] | None = None) -> Estimator:
    """Build the estimator for ``mode`` ("improved", the default, reads each slipper's toe and
    heel pairs over stances, against false turns and drift; "paper" is the faithful baseline:
    docs/algorithm.md). ``mode_params`` are keywords of the mode's own parameter class (the
    config's [improved] keys for that mode); a mode without one refuses them."""
    check_mode(mode)
    cls = ESTIMATORS[mode]
    if mode_params and cls.params_type is None:
        raise ConfigError(_("the {mode} mode has no parameters of its own").format(mode=mode))
    try:
        if not mode_params:
            return cls(calibration, params)
        return cls(calibration, params, cls.params_type(**mode_params))  # type: ignore[misc]
    except ValueError as e:
        # a level set on one side only, against the other side's from the walk or the prior
        raise ConfigError(_("[{section}]: {problem}").format(section=mode, problem=e)) from None


__all__ = ["DEFAULT_MODE", "ESTIMATORS", "MODES", "Estimator", "EstimatorMode",
           "EstimatorParams", "ImprovedEstimator", "ImprovedParams", "PaperEstimator",
           "check_mode", "create_estimator"]

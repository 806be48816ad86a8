"""Where slipper-bridge keeps its files on each platform (via platformdirs).

``SLIPPER_BRIDGE_CONFIG_DIR`` and ``SLIPPER_BRIDGE_LOG_DIR`` override the folders (tests and
portable installs use them).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import platformdirs

APP_NAME = "slipper-bridge"
CALIBRATION_FILE = "calibration.json"


def _folder(env_var: str, platform_dir: Callable[..., str]) -> Path:
    override = os.environ.get(env_var)
    if override:
        return Path(override)
    return Path(platform_dir(APP_NAME, appauthor=False))


def config_dir() -> Path:
    return _folder("SLIPPER_BRIDGE_CONFIG_DIR", platformdirs.user_config_dir)


def log_dir() -> Path:
    return _folder("SLIPPER_BRIDGE_LOG_DIR", platformdirs.user_log_dir)


def default_calibration_path(layout: str = "slippers") -> Path:
    """The user's calibration of a device of ``layout`` (core/layout.py's name): the
    slippers' ``calibration.json``, another's ``calibration-NAME.json`` (a board and the
    slippers each keep their own)."""
    if layout == "slippers":
        return config_dir() / CALIBRATION_FILE
    return config_dir() / f"calibration-{layout}.json"

"""The dashboard's tuning controls: which config keys it offers, applying them live, saving them.

A change is checked like the config file's keys (same limits, same one-line errors), applied to
the running service at its next tick (``Service.retune``), and written to the config file only
when the user presses save (``config.save_values``: atomic, the old file kept as ``.bak``).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bridge.config import Config, save_values, set_values
from bridge.core.i18n import _

if TYPE_CHECKING:
    from bridge.runtime.service import Service

# (section, key): what the page offers
TUNABLE: tuple[tuple[str, str], ...] = (
    ("estimator", "mode"),
    ("estimator", "cog_xz_m_per_cell"),
    ("estimator", "cog_y_m_per_cell"),
    ("estimator", "waist_gain"),
    ("estimator", "foot_step_gain"),
    ("estimator", "theta_max_deg"),
    ("estimator", "ma_window_frames"),
    ("locomotion", "walk_speed_mps"),
    ("locomotion", "turn_speed_dps"),
    ("locomotion", "dead_zone"),
    ("locomotion", "smoothing_s"),
    ("oscquery", "prefer"),     # the page's list of VRChats found sets it
)


class Settings:
    """The tunable part of the running configuration. Thread-safe."""

    def __init__(self, service: Service, cfg: Config, config_path: Path) -> None:
        self.service = service
        self.cfg = cfg
        self.config_path = config_path
        self.unsaved: dict[str, dict[str, Any]] = {}
        self._lock = threading.Lock()

    def current(self) -> dict[str, Any]:
        with self._lock:
            cfg, unsaved = self.cfg, {s: dict(v) for s, v in self.unsaved.items()}
        values: dict[str, dict[str, Any]] = {}
        for section, key in TUNABLE:
            values.setdefault(section, {})[key] = getattr(cfg.section(section), key)
        return {"values": values, "unsaved": unsaved, "config_path": str(self.config_path)}

    def apply(self, changes: Any) -> dict[str, Any]:
        """Check and apply ``{section: {key: value}}`` live. Raises ConfigError (one line)."""
        if not isinstance(changes, dict):
            raise ValueError("expected an object of {section: {key: value}}")
        allowed = set(TUNABLE)
        for section, values in changes.items():
            if not isinstance(values, dict):
                raise ValueError(f"{section}: expected an object of key: value")
            for key in values:
                if (section, key) not in allowed:
                    raise ValueError(f"{section}.{key}: not a setting the dashboard changes")
        with self._lock:
            new = set_values(self.cfg, changes)       # ConfigError names section.key
            # the VRChat chosen (the browser hands a changed target to the tick), first: a
            # change that cannot apply changes nothing
            if "oscquery" in changes and not self.service.choose_vrchat(new.oscquery.prefer):
                raise ValueError(_("no VRChat to choose: OSCQuery is off, or the target is "
                                   "given"))
            self.cfg = new
            for section, values in changes.items():
                self.unsaved.setdefault(section, {}).update(values)
            # queued under the lock: two changes at once reach the tick in the order applied
            if changes.get("estimator") or changes.get("locomotion"):
                self.service.retune(
                    new.estimator.mode, new.estimator.param_overrides(),
                    new.locomotion.params() if changes.get("locomotion") else None,
                    estimator=bool(changes.get("estimator")))
        return self.current()

    def save(self) -> dict[str, Any]:
        """Write the changes made so far into the config file (atomically)."""
        with self._lock:
            changes = {s: dict(v) for s, v in self.unsaved.items()}
            backup = save_values(self.config_path, changes) if changes else None
            self.unsaved = {}
        out = self.current()
        out["saved"] = sorted(f"{s}.{k}" for s, v in changes.items() for k in v)
        out["backup"] = str(backup) if backup is not None else ""
        return out

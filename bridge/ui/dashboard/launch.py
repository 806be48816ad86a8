"""Serving the dashboard of a built session, when the config asks for it."""

from __future__ import annotations

from pathlib import Path

from bridge.config import Config
from bridge.core.i18n import _, warning_line
from bridge.runtime.app import Session
from bridge.ui.dashboard.server import Dashboard, DashboardError


def start_dashboard(session: Session, cfg: Config, *, config_path: Path,
                    calibration_path: Path | None, countdown_s: float = 3.0) -> str | None:
    """Serve the dashboard of ``session`` when the config enables it. Returns its URL, or None;
    a port that is taken is a warning in the notes, not a failed start."""
    if not cfg.dashboard.enabled:
        return None
    try:
        dash = Dashboard(session.service, cfg, config_path, calibration_path,
                         cfg.dashboard.port, countdown_s=countdown_s).start()
    except DashboardError as e:
        session.notes.append(warning_line(str(e)))
        return None
    session.dashboard = dash
    session.on_close(dash.close)
    session.notes.append(_("Dashboard: {url}").format(url=dash.url))
    return dash.url

"""The live dashboard in the browser (docs/dashboard.md): served by the running bridge on
127.0.0.1, fed by a Service observer, with the calibration wizard and live tuning."""

from bridge.ui.dashboard.server import Dashboard, DashboardError

__all__ = ["Dashboard", "DashboardError"]

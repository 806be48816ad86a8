"""What the user sees and types: the command line, the tray, the terminal's live view and status
line, and the dashboard (docs/architecture.md)."""

from bridge.ui.cli import entry

entry()

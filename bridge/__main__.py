from bridge.ui.launch import entry

entry()

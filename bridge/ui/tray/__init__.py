"""The tray service: the bridge running in the background with an icon and a menu.

``TrayApp`` holds everything the tray does, independent of any toolkit: the health snapshot
(taken in the tick thread), the menu as plain entries, and the actions, which reach the service
only through its command queue. ``run_tray`` puts it behind a pystray icon (extra ``tray``:
pystray + Pillow). pystray's backends: win32 on Windows and darwin on macOS show the whole menu;
on Linux appindicator/gtk do, and the plain xorg backend (no GTK needed) shows the icon and runs
the menu's default entry, Pause/Resume, on a click.
"""

from bridge.ui.tray.app import SEPARATOR, MenuEntry, TrayApp
from bridge.ui.tray.icon import create_icon, drive_icon, import_pystray, run_tray

__all__ = ["SEPARATOR", "MenuEntry", "TrayApp", "create_icon", "drive_icon", "import_pystray",
           "run_tray"]

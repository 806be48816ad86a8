"""Open a file or folder the way the desktop would (Explorer, Finder, the Linux file manager)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from bridge.core.errors import BridgeError
from bridge.core.i18n import _

_children: list[subprocess.Popen[bytes]] = []   # openers still running; reaped on the next call


def open_path(path: Path) -> None:
    """Show ``path`` in the user's default application; a clear error if there is none."""
    if sys.platform == "win32":
        try:
            os.startfile(path)  # type: ignore[attr-defined]
        except OSError:
            # no application is associated with .toml on a stock Windows (WinError 1155)
            if not path.is_file():
                raise BridgeError(_("cannot open {file}").format(file=path)) from None
            _children.append(subprocess.Popen(["notepad.exe", str(path)]))
        return
    opener = "open" if sys.platform == "darwin" else "xdg-open"
    exe = shutil.which(opener)
    if exe is None:
        raise BridgeError(_("cannot open {file}: '{opener}' is not installed (open it "
                            "yourself, or install xdg-utils)").format(file=path, opener=opener))
    _children[:] = [c for c in _children if c.poll() is None]
    # the opener may wait for the application; never hold the tray's thread for it
    _children.append(subprocess.Popen(
        [exe, str(path)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL, start_new_session=True))

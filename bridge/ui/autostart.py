"""Start with SteamVR: an OpenVR application manifest (.vrmanifest), registered through the
openvr package's applications interface with auto-launch on, as SteamVR companion apps do.

SteamVR starts auto-launch applications when it starts. The manifest starts the tray service
(``python -m bridge tray``; on Windows through pythonw.exe, so no console window opens), or
``run``, the service without an icon, where the tray's packages are not installed.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from bridge.core.atomic import atomic_write_text
from bridge.core.errors import BridgeError
from bridge.core.i18n import N_, _
from bridge.core.paths import config_dir

APP_KEY = "slipperbridge.service"
MANIFEST_FILE = "slipper-bridge.vrmanifest"
LAUNCH_TRAY = "-m bridge tray"
LAUNCH_RUN = "-m bridge run"

MANUAL_STEPS = N_("SteamVR is needed to register it: start SteamVR and run "
                  "'slipper-bridge steamvr install' again. (Or start 'slipper-bridge tray' "
                  "yourself; on Windows a shortcut in shell:startup starts it with the PC: "
                  "docs/configuration.md.)")


def tray_available() -> bool:
    return all(importlib.util.find_spec(m) is not None for m in ("pystray", "PIL"))


def windowless(exe: str) -> str:
    """pythonw.exe beside python.exe (Windows), so SteamVR's launch opens no console."""
    p = Path(exe)
    if p.name.lower() == "python.exe" and (p.parent / "pythonw.exe").exists():
        return str(p.parent / "pythonw.exe")
    return exe


def manifest(executable: str | None = None, tray: bool = True) -> dict[str, Any]:
    """The manifest SteamVR reads: one application, ``python -m bridge tray`` (or ``run``)."""
    exe = executable or sys.executable
    return {
        "source": "builtin",
        "applications": [{
            "app_key": APP_KEY,
            "launch_type": "binary",
            "binary_path_windows": windowless(exe),
            "binary_path_linux": exe,
            "binary_path_osx": exe,
            "arguments": LAUNCH_TRAY if tray else LAUNCH_RUN,
            # SteamVR auto-launches overlay applications; this one draws nothing
            "is_dashboard_overlay": True,
            "strings": {"en_us": {
                "name": "slipper-bridge",
                "description": "Full-body tracking and walking from load-sensing slippers",
            }},
        }],
    }


def manifest_path() -> Path:
    return config_dir() / MANIFEST_FILE


def _openvr(openvr: ModuleType | None) -> ModuleType | None:
    if openvr is not None:
        return openvr
    try:
        import openvr as module
    except ImportError:
        return None
    found: ModuleType = module
    return found


def install(openvr: ModuleType | None = None, executable: str | None = None) -> str:
    """Write the manifest and register it with auto-launch. Returns what was done, one line;
    raises BridgeError with the manual steps when SteamVR cannot be reached."""
    path = manifest_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    tray = tray_available()
    atomic_write_text(path, json.dumps(manifest(executable, tray), indent=2) + "\n")
    vr = _openvr(openvr)
    if vr is None:
        raise BridgeError(_("wrote {file}, but the openvr package is not installed (pip "
                            "install 'slipper-bridge[openvr]'); {steps}").format(
                                file=path, steps=_(MANUAL_STEPS)))
    try:
        vr.init(vr.VRApplication_Utility)
    except Exception as e:
        raise BridgeError(_("wrote {file}, but SteamVR could not be reached ({error}); "
                            "{steps}").format(file=path, error=type(e).__name__,
                                              steps=_(MANUAL_STEPS))) from None
    try:
        apps = vr.VRApplications()
        apps.addApplicationManifest(str(path), False)
        apps.setApplicationAutoLaunch(APP_KEY, True)
    finally:
        vr.shutdown()
    if tray:
        return _("registered {file} with SteamVR; the tray service now starts with SteamVR"
                 ).format(file=path)
    return _("registered {file} with SteamVR; the service without a tray icon (pip install "
             "'slipper-bridge[tray]' and install again for it) now starts with SteamVR").format(
                 file=path)


def uninstall(openvr: ModuleType | None = None) -> str:
    path = manifest_path()
    vr = _openvr(openvr)
    note = ""
    if vr is not None:
        try:
            vr.init(vr.VRApplication_Utility)
            try:
                apps = vr.VRApplications()
                apps.setApplicationAutoLaunch(APP_KEY, False)
                apps.removeApplicationManifest(str(path))
            finally:
                vr.shutdown()
        except Exception as e:
            note = " " + _("(SteamVR could not be reached: {error}; it forgets the app when "
                           "the manifest is gone)").format(error=type(e).__name__)
    existed = path.exists()
    if existed:
        path.unlink()
    return (_("removed {file}").format(file=path) if existed
            else _("no manifest at {file}").format(file=path)) + note

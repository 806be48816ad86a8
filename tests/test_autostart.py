"""Starting with SteamVR: the manifest's content, and its registration through openvr's
applications interface (a fake openvr: SteamVR cannot run here; the real package is used for
its "not installed" path)."""

from __future__ import annotations

import json
import subprocess
import sys
import types

import pytest

from bridge.core.errors import BridgeError
from bridge.ui import autostart


def test_manifest_content():
    m = autostart.manifest("/opt/py/bin/python3")
    (app,) = m["applications"]
    assert m["source"] == "builtin"
    assert app["app_key"] == autostart.APP_KEY and app["launch_type"] == "binary"
    assert app["binary_path_windows"] == app["binary_path_linux"] == "/opt/py/bin/python3"
    assert app["arguments"] == "-m bridge tray"
    assert app["is_dashboard_overlay"] is True           # what SteamVR auto-launches
    assert app["strings"]["en_us"]["name"] == "slipper-bridge"
    assert autostart.manifest("/py", tray=False)["applications"][0]["arguments"] == (
        "-m bridge run")                                  # without the tray's packages


def test_windows_launch_opens_no_console(tmp_path):
    (tmp_path / "python.exe").write_bytes(b"")
    (tmp_path / "pythonw.exe").write_bytes(b"")
    app = autostart.manifest(str(tmp_path / "python.exe"))["applications"][0]
    assert app["binary_path_windows"] == str(tmp_path / "pythonw.exe")
    assert app["binary_path_linux"] == str(tmp_path / "python.exe")
    (tmp_path / "pythonw.exe").unlink()                  # no pythonw: python.exe it is
    assert autostart.manifest(str(tmp_path / "python.exe"))["applications"][0][
        "binary_path_windows"] == str(tmp_path / "python.exe")


def test_the_manifest_command_line_starts_the_tray():
    """What SteamVR will run parses as the tray command (not just any string)."""
    from bridge.ui.cli import build_parser

    args = build_parser().parse_args(autostart.LAUNCH_TRAY.split()[2:])
    assert args.command == "tray"


def fake_openvr(calls, reachable=True):
    class Apps:
        def addApplicationManifest(self, path, temporary=False):
            calls.append(("add", path, temporary))

        def setApplicationAutoLaunch(self, key, on):
            calls.append(("autolaunch", key, on))

        def removeApplicationManifest(self, path):
            calls.append(("remove", path))

    def init(app_type, info=None):
        if not reachable:
            raise RuntimeError("no server")
        calls.append(("init", app_type))

    return types.SimpleNamespace(VRApplication_Utility=4, init=init,
                                 shutdown=lambda: calls.append(("shutdown",)),
                                 VRApplications=Apps)


def test_install_registers_with_auto_launch_and_uninstall_removes(isolated_config):
    calls = []
    msg = autostart.install(fake_openvr(calls), executable="/usr/bin/python3")
    path = isolated_config / autostart.MANIFEST_FILE
    assert "registered" in msg and path.exists()
    assert json.loads(path.read_text())["applications"][0]["app_key"] == autostart.APP_KEY
    assert calls == [("init", 4), ("add", str(path), False),
                     ("autolaunch", autostart.APP_KEY, True), ("shutdown",)]
    calls.clear()
    assert "removed" in autostart.uninstall(fake_openvr(calls))
    assert not path.exists()
    assert ("autolaunch", autostart.APP_KEY, False) in calls and ("remove", str(path)) in calls


def test_without_steamvr_the_manual_steps_are_given(isolated_config):
    with pytest.raises(BridgeError, match="start SteamVR and run 'slipper-bridge steamvr"):
        autostart.install(fake_openvr([], reachable=False))
    assert (isolated_config / autostart.MANIFEST_FILE).exists()     # written for next time


def test_steamvr_install_command_with_the_real_package(isolated_config):
    r = subprocess.run([sys.executable, "-m", "bridge", "steamvr", "install"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "could not be reached" in r.stderr
    assert len(r.stderr.strip().splitlines()[-1]) > 20
    # no config yet: the default source is the simulator, which SteamVR should not start
    assert "warning: the configured source is sim://tour, not your slippers" in r.stderr
    (isolated_config / "config.toml").write_text('version = 2\n[source]\nurl = "COM3"\n')
    r = subprocess.run([sys.executable, "-m", "bridge", "steamvr", "install"],
                       capture_output=True, text=True, timeout=60)
    assert "warning" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "bridge", "steamvr", "uninstall"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "removed" in r.stdout

"""The tray icon on a real X server: Xvfb, trayer as the system tray (XEmbed), pystray's xorg
backend, clicks from xdotool (XTEST), the icon's pixels read back from the server.

What pystray's xorg backend cannot show is the popup menu (it has none; pystray documents this),
so the menu's entries are invoked the way a backend invokes them: the pystray MenuItem, called
with the running icon. The default entry is also reached by a real click on the icon.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from bridge.devtools.mock_vrchat import MockVRChat
from bridge.protocols.csv_formats import read_load_csv
from bridge.ui.tray_icons import COLOURS, dominant_colour
from tests.helpers import free_tcp_port, free_udp_port, vrchat_at
from tests.helpers import wait_for as _wait

# (not imported here: pystray's xorg backend connects to $DISPLAY as it is imported)
if importlib.util.find_spec("pystray") is None:
    pytest.skip("the tray extra is not installed", allow_module_level=True)
pytest.importorskip("Xlib", reason="python-xlib comes with pystray on Linux")
import Xlib.display
import Xlib.error
import Xlib.X

VERTICAL = "/input/Vertical"
TITLE = "slipper-bridge: "


class XProbe:
    """Looks at the X server from outside, as a user's eyes would: the tray's child windows,
    their names (the tooltip) and their pixels."""

    def __init__(self, display: str) -> None:
        self.d = Xlib.display.Display(display)
        self.root = self.d.screen().root

    def close(self) -> None:
        self.d.close()

    def _walk(self, w):
        yield w
        try:
            children = w.query_tree().children
        except Xlib.error.BadWindow:        # it went away while we looked
            return
        for c in children:
            yield from self._walk(c)

    def find_icon(self):
        """Our icon window, once it is docked in the tray (reparented away from the root)."""
        for w in self._walk(self.root):
            try:
                name = w.get_wm_name()
                if isinstance(name, str) and name.startswith(TITLE) and (
                        w.query_tree().parent.id != self.root.id):
                    return w
            except Exception:   # a window that went away meanwhile
                continue
        return None

    def title(self, w) -> str:
        """The name a desktop shows: _NET_WM_NAME (UTF-8), else WM_NAME (Latin-1)."""
        try:
            prop = w.get_full_property(self.d.intern_atom("_NET_WM_NAME"),
                                       self.d.intern_atom("UTF8_STRING"))
        except Xlib.error.BadWindow:
            return ""
        if prop is not None and prop.value:
            v = prop.value
            return v.decode("utf-8") if isinstance(v, bytes) else str(v)
        return w.get_wm_name() or ""

    def colour(self, w) -> tuple[int, int, int]:
        from PIL import Image

        try:
            g = w.get_geometry()
            img = w.get_image(0, 0, g.width, g.height, Xlib.X.ZPixmap, 0xFFFFFFFF)
        except (Xlib.error.BadMatch, Xlib.error.BadDrawable):    # being re-embedded
            return (0, 0, 0)
        return dominant_colour(Image.frombytes("RGB", (g.width, g.height), img.data, "raw",
                                               "BGRX"))


def _click(display: str, probe: XProbe, w) -> None:
    """A left click in the middle of the docked icon, once a user could make it: the tray has
    mapped the window, given it its size and the icon has painted itself.

    A tray that has just embedded the icon still shows it at pystray's 1x1 start size for a
    moment, longer on a busy machine: a click then lands on the tray beside it and is lost
    (seen once in the suite under load). The pointer is checked to be over the icon before
    the button goes down."""
    def ready() -> tuple[int, int] | None:
        try:
            g = w.get_geometry()
            viewable = w.get_attributes().map_state == Xlib.X.IsViewable
        except (Xlib.error.BadWindow, Xlib.error.BadDrawable):
            return None
        if not viewable or g.width < 8 or g.height < 8 or probe.colour(w) == (0, 0, 0):
            return None
        return g.width // 2, g.height // 2
    x, y = _wait(ready, 15, "the icon mapped, sized and painted")
    env = {**os.environ, "DISPLAY": display}
    subprocess.run(["xdotool", "mousemove", "--window", str(w.id), str(x), str(y)],
                   env=env, check=True, timeout=10)
    _wait(lambda: _pointer_window(probe) == w.id, 5, "the pointer over the icon")
    subprocess.run(["xdotool", "click", "1"], env=env, check=True, timeout=10)


def _pointer_window(probe: XProbe) -> int:
    """The deepest window under the pointer."""
    w = probe.root
    while True:
        child = w.query_pointer().child
        if not child:
            return int(w.id)
        w = child


@pytest.fixture
def xorg(x_tray_display: str, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("DISPLAY", x_tray_display)
    monkeypatch.setenv("PYSTRAY_BACKEND", "xorg")
    probe = XProbe(x_tray_display)
    yield probe
    probe.close()


def _menu_item(icon, text: str):
    for item in icon.menu.items:
        if str(item.text).startswith(text):
            return item
    raise AssertionError(f"no menu item {text!r}")


def test_tray_icon_shows_state_and_its_menu_drives_the_service(xorg: XProbe,
                                                              tmp_path: Path) -> None:
    from bridge.config import defaults, with_overrides
    from bridge.runtime.app import build_session
    from bridge.ui.tray import TrayApp, run_tray

    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        cfg = with_overrides(defaults(), source={"url": "sim://walk_forward"},
                             oscquery={"enabled": False}, poses={"openvr": "off",
                                                                 "vrchat": False})
        session = build_session(cfg, targets=vrchat_at(mock.port))
        app = TrayApp(session, config_path=tmp_path / "config.toml", log_folder=tmp_path / "l",
                      calibration_path=None, recenter_countdown_s=0.0)
        result: list[int] = []
        t = threading.Thread(target=lambda: result.append(run_tray(app)), name="tray test")
        t.start()
        try:
            icon_win = _wait(xorg.find_icon, what="the icon docked in the tray")
            _wait(lambda: "running" in xorg.title(icon_win), what="running")
            # a freshly docked icon may not be painted yet (it reads black): wait, as for the
            # other colours below
            _wait(lambda: xorg.colour(icon_win) == COLOURS["running"], 5, "the running colour")

            _menu_item(app.icon, "Pause")(app.icon)
            _wait(lambda: "paused" in xorg.title(icon_win), what="the paused tooltip")
            _wait(lambda: xorg.colour(icon_win) == COLOURS["paused"], 5, "the paused colour")
            _wait(lambda: mock.last(VERTICAL) == (0.0,), 2, "zeroed axes")

            _click(os.environ["DISPLAY"], xorg, icon_win)       # the default entry: resume
            _wait(lambda: "running" in xorg.title(icon_win), what="running after a click")
            _wait(lambda: xorg.colour(icon_win) == COLOURS["running"], 5, "the running colour")
            _wait(lambda: abs(mock.last(VERTICAL)[0]) > 0.0, 5, "walking input again")

            _menu_item(app.icon, "Recentre")(app.icon)
            _wait(lambda: app.service.room.last_recenter, 5, "a recentre")

            _menu_item(app.icon, "Quit")(app.icon)
            t.join(15)
            assert not t.is_alive(), "quit did not end the tray"
            assert result == [0]
            assert xorg.find_icon() is None               # the icon left the tray
            _wait(lambda: mock.last(VERTICAL) == (0.0,), 2, "zeroed axes on quit")
        finally:
            app.quit()          # the tray's own way out: its setup thread stops the icon
            t.join(15)


def test_slipper_bridge_tray_command(x_tray_display: str, tmp_path: Path) -> None:
    """The real command: docks, a click pauses the avatar, SIGTERM shuts it down cleanly."""
    probe = XProbe(x_tray_display)
    env = {**os.environ, "DISPLAY": x_tray_display, "PYSTRAY_BACKEND": "xorg"}
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        proc = subprocess.Popen(
            [sys.executable, "-m", "bridge", "tray", "--source", "sim://walk_forward",
             "--vrchat", f"127.0.0.1:{mock.port}", "--no-oscquery", "--vrchat-listen",
             str(free_udp_port()), "--no-openvr"],
            env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            icon_win = _wait(probe.find_icon, 30, "the icon docked in the tray")
            _wait(lambda: "running" in probe.title(icon_win), what="running")
            _wait(lambda: mock.values(VERTICAL), 10, "input from the tray's bridge")
            _click(x_tray_display, probe, icon_win)
            _wait(lambda: "paused" in probe.title(icon_win), what="paused by a click")
            _wait(lambda: probe.colour(icon_win) == COLOURS["paused"], 5, "the paused colour")
            _wait(lambda: mock.last(VERTICAL) == (0.0,), 2, "zeroed axes")
            proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=20)
        except AssertionError as e:
            tree = subprocess.run(["xwininfo", "-root", "-tree"], env=env, capture_output=True,
                                  text=True).stdout
            proc.kill()
            _, err = proc.communicate()
            raise AssertionError(f"{e}\n--- the tray's stderr:\n{err[-3000:]}\n--- windows:\n"
                                 f"{tree[-3000:]}") from None
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
            probe.close()
    assert proc.returncode == 0, err
    assert "stopped after" in out


def test_tray_without_a_desktop_says_so(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYSTRAY_BACKEND"] = "xorg"
    r = subprocess.run([sys.executable, "-m", "bridge", "tray", "--source", "sim://stand"],
                       env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "the tray needs a desktop session" in lines[0], r.stderr
    assert "slipper-bridge run" in lines[0]


def test_tray_seconds_stops_by_itself(x_tray_display: str, tmp_path: Path) -> None:
    env = {**os.environ, "DISPLAY": x_tray_display, "PYSTRAY_BACKEND": "xorg",
           "PYTHONFAULTHANDLER": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "bridge", "tray", "--source", "sim://stand", "--no-vrchat",
         "--no-oscquery", "--vrchat-listen", str(free_udp_port()), "--no-openvr",
         "--seconds", "2"], env=env, cwd=tmp_path, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)       # faulthandler: every thread's stack
        out, err = proc.communicate()
        pytest.fail(f"the tray did not stop by itself:\n{err[-6000:]}")
    assert proc.returncode == 0, err
    assert "stopped after" in out


def test_a_desktop_without_a_system_tray_runs_headless_and_says_where_to_look(
        x_display: str, tmp_path: Path) -> None:
    """Issue 18: a bare X server (like GNOME without the AppIndicator extension) has no system
    tray; pystray would leak 'Failed to dock icon' and a traceback and run with no icon."""
    import Xlib.display

    d = Xlib.display.Display(x_display)
    atom = d.intern_atom(f"_NET_SYSTEM_TRAY_S{d.get_default_screen()}")
    assert d.get_selection_owner(atom) == 0          # no trayer here
    d.close()
    env = {**os.environ, "DISPLAY": x_display, "PYSTRAY_BACKEND": "xorg",
           "SLIPPER_BRIDGE_DASHBOARD_ENABLED": "true",
           "SLIPPER_BRIDGE_DASHBOARD_PORT": str(free_tcp_port())}
    # the tray takes run's --record too (issue 32: it refused it, though the docs said so)
    r = subprocess.run([sys.executable, "-m", "bridge", "tray", "--source",
                        "sim://stand?seconds=30", "--seconds", "3", "--no-vrchat",
                        "--no-oscquery", "--no-openvr", "--record", "tray.csv"],
                       env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert len(list(read_load_csv(tmp_path / "tray.csv"))) > 100
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "no system tray on this desktop" in lines[0], r.stderr
    assert "the dashboard is at http://127.0.0.1:" in lines[0]
    assert "Traceback" not in r.stderr and "Failed to dock" not in r.stderr
    # ... and Ctrl-C quits it, as the line says (the handler only asks; the loop quits)
    proc = subprocess.Popen([sys.executable, "-m", "bridge", "tray", "--source",
                             "sim://stand?seconds=60", "--no-vrchat", "--no-oscquery",
                             "--no-openvr"], env=env, cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        _wait(lambda: _dashboard_answers(env["SLIPPER_BRIDGE_DASHBOARD_PORT"]), 30,
                 "the headless tray's dashboard")
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0 and "Traceback" not in err, err


def _dashboard_answers(port: str) -> bool:
    import urllib.request

    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=1):
            return True
    except OSError:
        return False


def test_the_tray_speaks_japanese_under_a_japanese_locale(x_tray_display: str,
                                                          tmp_path: Path) -> None:
    """Issue 20, on a real X server: the tooltip (the icon window's name, what a desktop shows)
    is Japanese, and the menu's entries too."""
    probe = XProbe(x_tray_display)
    env = {k: v for k, v in os.environ.items() if k not in ("LANGUAGE", "LC_ALL", "LANG")}
    env.update(DISPLAY=x_tray_display, PYSTRAY_BACKEND="xorg", LANG="ja_JP.UTF-8",
               SLIPPER_BRIDGE_CONFIG_DIR=str(tmp_path / "cfg"))
    with MockVRChat("127.0.0.1", 0) as mock:
        proc = subprocess.Popen(
            [sys.executable, "-m", "bridge", "tray", "--source", "sim://walk_forward",
             "--vrchat", f"127.0.0.1:{mock.port}", "--no-oscquery", "--vrchat-listen",
             str(free_udp_port()), "--no-openvr", "--seconds", "20"],
            env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            icon_win = _wait(probe.find_icon, 30, "the icon docked in the tray")
            _wait(lambda: "動作中" in probe.title(icon_win), what="running, in Japanese")
            _click(x_tray_display, probe, icon_win)         # the default entry: 一時停止 (pause)
            _wait(lambda: "一時停止中" in probe.title(icon_win), what="paused, in Japanese")
            assert "アバターは静止しています" in probe.title(icon_win)
        finally:
            proc.send_signal(signal.SIGTERM)
            _out, err = proc.communicate(timeout=20)
            probe.close()
    assert proc.returncode == 0, err

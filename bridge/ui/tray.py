"""The tray service: the bridge running in the background with an icon and a menu.

``TrayApp`` holds everything the tray does, independent of any toolkit: the health snapshot
(taken in the tick thread), the menu as plain entries, and the actions, which reach the service
only through its command queue. ``run_tray`` puts it behind a pystray icon (extra ``tray``:
pystray + Pillow). pystray's backends: win32 on Windows and darwin on macOS show the whole menu;
on Linux appindicator/gtk do, and the plain xorg backend (no GTK needed) shows the icon and runs
the menu's default entry, Pause/Resume, on a click.
"""

from __future__ import annotations

import functools
import logging
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bridge.core.errors import BridgeError, ConfigError
from bridge.core.i18n import N_, _
from bridge.runtime.health import STATE_ERROR, STATE_NO_DEVICE, Health, assess
from bridge.runtime.service import RECENTER_COUNTDOWN_S
from bridge.runtime.status import Status

if TYPE_CHECKING:
    from bridge.runtime.app import Session

log = logging.getLogger(__name__)

APP_NAME = "slipper-bridge"
SNAPSHOT_PERIOD_S = 0.25        # how often the tick thread refreshes the health snapshot
TITLE_MAX = 127                 # Windows cuts a tooltip at 128 characters
STOP_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class MenuEntry:
    text: str
    action: Callable[[], None] | None = None   # None: a status line (shown, not clickable)
    default: bool = False                      # the click action where a backend has one
    checked: bool | None = None                # a choice among several: whether it is made


SEPARATOR = MenuEntry("-")


def _open_url(url: str) -> bool:
    import webbrowser

    return webbrowser.open(url)


class TrayApp:
    """The tray's logic around a built Session. Thread-safe: actions only queue commands."""

    def __init__(self, session: Session, *, config_path: Path, log_folder: Path,
                 calibration_path: Path | None, countdown_s: float = 3.0,
                 recenter_countdown_s: float = RECENTER_COUNTDOWN_S,
                 opener: Callable[[Path], None] | None = None,
                 browser: Callable[[str], object] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        from bridge.ui.desktop import open_path

        self.session = session
        self.service = session.service
        self.config_path = config_path
        self.log_folder = log_folder
        self.calibration_path = calibration_path
        self.countdown_s = countdown_s
        self.recenter_countdown_s = recenter_countdown_s
        self.icon: Any = None                  # the pystray icon while run_tray runs
        self._opener = opener or open_path
        self._browser = browser or _open_url
        self.dashboard_url: str | None = (session.dashboard.url if session.dashboard is not None
                                          else None)
        self._clock = clock
        self.health = Health("running", _("starting"), (_("Starting..."),))
        self.notice = ""                       # the last action's problem, shown in the menu
        self.changed = threading.Event()       # set when the snapshot or the notice changes
        self.stopping = threading.Event()
        # Ctrl-C or SIGTERM asked to quit (``ask_quit``): a plain flag, since a signal handler
        # must take no lock (it runs in the main thread, which may hold one at that moment)
        self.quit_asked = False
        self.has_menu = True                   # False: the backend only runs the default entry
        self.service_error: str | None = None
        self.status: Status | None = None      # the last tick's, kept by _observe
        self._next_snapshot = 0.0
        self._thread: threading.Thread | None = None
        self.service.observers.append(self._observe)

    # -- status -------------------------------------------------------------------------------
    def _observe(self, status: Callable[[], Status]) -> None:
        """In the tick thread: keep the tick's status a few times a second."""
        now = self._clock()
        if now < self._next_snapshot:
            return
        self._next_snapshot = now + SNAPSHOT_PERIOD_S
        st = status()
        h = assess(st, now, self.has_menu)
        before, self.status = self.status, st
        # the menu shows the health and the VRChats found: either changing rebuilds it
        found = (st.vrchats, st.vrchat_prefer)
        if h != self.health or before is None or (before.vrchats, before.vrchat_prefer) != found:
            self.health = h
            self.changed.set()

    def current_health(self) -> Health:
        if self._thread is not None and not self._thread.is_alive() and not self.stopping.is_set():
            if self.service_error:
                return Health(STATE_ERROR,
                              _("stopped: {error}").format(error=self.service_error),
                              (_("Stopped: {error}").format(error=self.service_error),
                               _("Quit, fix it, start again")))
            return Health(STATE_NO_DEVICE, _("the source ended"),
                          (_("The source ended"), _("Quit")))
        return self.health

    # -- the menu -----------------------------------------------------------------------------
    def entries(self) -> list[MenuEntry]:
        h = self.current_health()
        out = [MenuEntry(line) for line in h.lines]
        if self.notice:
            out.append(MenuEntry(self.notice))
        out.append(SEPARATOR)
        st = self.status
        live = st.calibrating if st is not None else None
        if live is None:
            # the click action only where there is no menu (xorg): on Windows a left click on
            # the icon, to look at it, must not stop the avatar
            out.append(MenuEntry(_("Resume") if st is not None and st.paused else _("Pause"),
                                 self.toggle_pause, default=not self.has_menu))
        out.append(MenuEntry(_("Recentre (look straight ahead)"), self.recenter))
        out += self._vrchat_entries(st)
        if live is None:
            out.append(MenuEntry(_("Calibrate..."), self.calibrate))
        else:
            if live.failed:
                out.append(MenuEntry(_("Retry this calibration step"), self.retry_calibration))
            out.append(MenuEntry(_("Cancel calibration"), self.cancel_calibration))
        if self.dashboard_url:
            out.append(MenuEntry(_("Open dashboard"), self.open_dashboard))
        out += [MenuEntry(_("Open config file"), self.open_config),
                MenuEntry(_("Open log folder"), self.open_logs), SEPARATOR,
                MenuEntry(_("Quit"), self.quit)]
        return out

    def _vrchat_entries(self, st: Status | None) -> list[MenuEntry]:
        """The VRChats found, to choose from when there is a choice (two or more, or one
        chosen by name); one found is a line saying where the output goes."""
        if st is None or st.vrchat_prefer is None or not (st.vrchats or st.vrchat_prefer):
            return []

        def where(host: str, here: bool) -> str:
            return _("this PC") if here else host

        prefer = st.vrchat_prefer
        if len(st.vrchats) == 1 and not prefer:
            v = st.vrchats[0]
            return [MenuEntry(_("VRChat: {name} ({where})").format(
                name=v.name, where=where(v.host, v.here)))]
        out = [SEPARATOR, MenuEntry(_("Send to VRChat:")),
               MenuEntry(_("Automatic (this PC first)"), lambda: self.choose_vrchat(""),
                         checked=not prefer)]
        for v in st.vrchats:
            out.append(MenuEntry(f"{v.name} ({where(v.host, v.here)})",
                                 functools.partial(self.choose_vrchat, v.name),
                                 checked=prefer == v.name))
        if prefer and all(v.name != prefer for v in st.vrchats):
            out.append(MenuEntry(_("{name} (not seen)").format(name=prefer), checked=True))
        out.append(SEPARATOR)
        return out

    # -- actions (any thread) -----------------------------------------------------------------
    def choose_vrchat(self, name: str) -> None:
        """Send to the VRChat called ``name`` ("": this PC's, else the newest) for this run
        (``oscquery.prefer`` keeps it)."""
        if self.service.choose_vrchat(name):
            self.changed.set()

    def toggle_pause(self) -> None:
        self.service.toggle_pause()

    def recenter(self) -> None:
        self.service.recenter(self.recenter_countdown_s)

    def calibrate(self) -> None:
        self.service.calibrate(self.calibration_path, countdown_s=self.countdown_s)

    def retry_calibration(self) -> None:
        self.service.retry_calibration()

    def cancel_calibration(self) -> None:
        self.service.cancel_calibration()

    def open_config(self) -> None:
        """Open the config file, writing the defaults first if there is none yet."""
        from bridge.config import defaults, to_toml
        from bridge.core.atomic import atomic_write_text

        def go() -> None:
            if not self.config_path.exists():
                self.config_path.parent.mkdir(parents=True, exist_ok=True)
                atomic_write_text(self.config_path, to_toml(defaults()))
                log.info("wrote the defaults to %s", self.config_path)
            self._opener(self.config_path)
        self._act(go)

    def open_dashboard(self) -> None:
        def go() -> None:
            if self.dashboard_url and self._browser(self.dashboard_url) is False:
                raise BridgeError(_("no browser could be started; open {url}").format(
                    url=self.dashboard_url))
        self._act(go)

    def open_logs(self) -> None:
        def go() -> None:
            self.log_folder.mkdir(parents=True, exist_ok=True)
            self._opener(self.log_folder)
        self._act(go)

    def _act(self, fn: Callable[[], None]) -> None:
        try:
            fn()
            self.notice = ""
        except (BridgeError, OSError) as e:
            self.notice = str(e)
            log.error("%s", e)
        self.changed.set()

    def ask_quit(self) -> None:
        """Quit, from a signal handler: the loops that drive the tray see it within 0.5 s."""
        self.quit_asked = True

    def quit(self) -> None:
        """Stop the service (sinks zero VRChat's axes and disable VMT's trackers on close).
        The icon goes when the service has stopped (drive_icon)."""
        self.stopping.set()
        self.service.stop()
        self.changed.set()

    def structure(self) -> tuple[Any, ...]:
        """What changes the menu's entries (not its status lines, which change all the time:
        rebuilding a win32 menu while it is open closes it)."""
        st = self.status
        live = st.calibrating if st is not None else None
        return (self.current_health().state, self.notice, st is not None and st.paused,
                None if live is None else live.failed)

    # -- the service thread -------------------------------------------------------------------
    def start_service(self) -> None:
        # a daemon: a service that hangs while closing must not keep the process alive after
        # the icon is gone (join() logs it)
        self._thread = threading.Thread(target=self._run_service, name="bridge service",
                                        daemon=True)
        self._thread.start()

    @property
    def started(self) -> bool:
        return self._thread is not None

    def _run_service(self) -> None:
        try:
            self.session.run()
        except Exception as e:      # shown in the tray; the user quits and fixes it
            self.service_error = str(e) or type(e).__name__
            log.exception("the bridge stopped")
        finally:
            err = self.service.status().error     # the run has ended: no tick runs
            if err is not None and self.service_error is None:
                self.service_error = str(err)
            self.changed.set()

    def join(self, timeout_s: float = STOP_TIMEOUT_S) -> bool:
        """Wait for the service thread; True if it has ended."""
        if self._thread is None:
            return True
        self._thread.join(timeout_s)
        return not self._thread.is_alive()


# -- pystray ------------------------------------------------------------------------------------

def import_pystray() -> Any:
    """pystray, or a one-line error saying what is missing."""
    try:
        import PIL  # noqa: F401
        import pystray
    except ImportError as e:
        raise ConfigError(_("the tray needs the 'tray' extra ({module} is missing): pip install "
                            "'slipper-bridge[tray]'").format(module=e.name)) from None
    except Exception as e:   # Xlib.error.DisplayNameError and the like: no desktop session
        raise ConfigError(_("the tray needs a desktop session ({error}); without one use "
                            "'slipper-bridge run'").format(
                                error=f"{type(e).__name__}: {e}")) from None
    return pystray


def pystray_menu(pystray: Any, app: TrayApp) -> Any:
    """The entries as a pystray menu (pystray calls ``items`` on each update_menu, and gtk and
    appindicator when they show it; win32 gets a fresh build on each right click:
    _win32_fresh_menu)."""
    def items() -> Any:
        for e in app.entries():
            if e is SEPARATOR:
                yield pystray.Menu.SEPARATOR
            elif e.action is None:
                yield pystray.MenuItem(e.text, None, enabled=False,
                                       checked=_checked(e.checked))
            else:
                yield pystray.MenuItem(e.text, _call(e.action), default=e.default,
                                       checked=_checked(e.checked), radio=e.checked is not None)
    return pystray.Menu(items)


def _checked(flag: bool | None) -> Callable[[Any], bool] | None:
    """pystray's ``checked``: None for an entry that is no choice."""
    return None if flag is None else (lambda item: flag)


def _call(fn: Callable[[], None]) -> Callable[[Any, Any], None]:
    def action(icon: Any, item: Any) -> None:
        fn()
    return action


def create_icon(pystray: Any, app: TrayApp) -> Any:
    from bridge.ui.tray_icons import draw_icon

    h = app.current_health()
    app.has_menu = bool(getattr(pystray.Icon, "HAS_MENU", True))
    title = h.title()[:TITLE_MAX]
    xorg = getattr(pystray.Icon, "__module__", "") == "pystray._xorg"
    icon = pystray.Icon(APP_NAME, icon=draw_icon(h.state),
                        title=_latin1(title) if xorg else title,
                        menu=pystray_menu(pystray, app))
    _xorg_titles(icon, title)
    _xorg_clicks(icon)
    _win32_fresh_menu(icon)
    return icon


WM_USER = 0x400
WM_NOTIFY = WM_USER + 11      # pystray._util.win32: the tray icon's callback message
WM_RBUTTONUP = 0x0205


def _win32_fresh_menu(icon: Any) -> None:
    """pystray's win32 backend shows the menu it built at the last update_menu. Rebuild it
    in the window's own thread just before it opens, so the status lines are current without
    rebuilding (and closing) an open menu from another thread."""
    if _backend(icon) != "win32":
        return
    handlers = icon._message_handlers
    original = handlers[WM_NOTIFY]

    def on_notify(wparam: int, lparam: int) -> Any:
        if lparam == WM_RBUTTONUP:
            icon._update_menu()
        return original(wparam, lparam)
    handlers[WM_NOTIFY] = on_notify


def _latin1(text: str) -> str:
    return text.encode("latin-1", "replace").decode("latin-1")


def _xorg_titles(icon: Any, title: str) -> None:
    """pystray's xorg backend names its window with WM_NAME, which python-xlib encodes as
    Latin-1: a Japanese tooltip raised UnicodeEncodeError and took the icon down. Name it as
    X11 programs do for any language: _NET_WM_NAME in UTF-8 (what desktops and tray hosts
    show), WM_NAME as its Latin-1 approximation for old ones."""
    if _backend(icon) != "xorg":
        return

    def update_title() -> None:
        d, w = icon._display, icon._window
        w.change_property(d.intern_atom("_NET_WM_NAME"), d.intern_atom("UTF8_STRING"), 8,
                          icon.title.encode("utf-8"))
        w.set_wm_name(_latin1(icon.title))
        d.flush()

    icon._update_title = update_title       # what pystray calls when the title changes
    icon.title = title


def _xorg_clicks(icon: Any) -> None:
    """pystray 0.19's xorg backend handles ButtonPress but never asks X for it (its window's
    event mask lacks ButtonPressMask; pystray issue #151), so a click on the icon does nothing.
    Ask for it; the backend's own handler then runs the default entry."""
    if _backend(icon) != "xorg":
        return
    import Xlib.X

    icon._window.change_attributes(event_mask=Xlib.X.ExposureMask | Xlib.X.StructureNotifyMask
                                   | Xlib.X.ButtonPressMask)
    icon._display.flush()


def _backend(icon: Any) -> str:
    """pystray's backend of ``icon``: "xorg", "win32", "darwin", "gtk", "appindicator"."""
    return type(icon).__module__.removeprefix("pystray._")


class _Direct:
    """Icon updates called straight from the setup thread (win32, darwin, gtk)."""

    def __init__(self, icon: Any) -> None:
        self.icon = icon

    def call(self, fn: Callable[[], None]) -> None:
        fn()

    def tick(self) -> None:
        pass

    def close(self) -> None:
        pass


class _XorgPump:
    """Runs icon updates in pystray's own xorg event-loop thread.

    pystray's xorg backend makes any other thread's icon update send an X message to its loop
    over the loop's own X connection, then wait. python-xlib, shared by two threads, now and
    then loses the wake-up of the thread waiting for a reply (the loop stuck in
    get_selection_owner, seen in this project's tests a few times in ten runs), and the tray
    freezes for good. So this thread talks over an X connection of its own: it only posts a
    message to the icon's window; the loop, woken by it, runs the queued updates itself, where
    pystray calls its implementation directly."""

    def __init__(self, icon: Any) -> None:
        import queue

        import Xlib.display
        import Xlib.X

        self.icon = icon
        self._redock_at = time.monotonic() + REDOCK_S
        self._redocks_left = REDOCK_TRIES
        self._embedded = False
        self._queue: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._display = Xlib.display.Display()
        self._atom = self._display.intern_atom("_SLIPPER_BRIDGE_PUMP")
        self._window = self._display.create_resource_object("window", icon._window.id)
        handlers = icon._message_handlers
        original = handlers[Xlib.X.ClientMessage]

        def on_client_message(event: Any) -> None:
            if event.client_type == self._atom:
                self._run_queued()
            else:
                original(event)
        handlers[Xlib.X.ClientMessage] = on_client_message

    def call(self, fn: Callable[[], None]) -> None:
        import Xlib.protocol.event
        import Xlib.X

        self._queue.put(fn)
        self._window.send_event(Xlib.protocol.event.ClientMessage(
            window=self._window, client_type=self._atom, data=(32, [0, 0, 0, 0, 0])),
            event_mask=Xlib.X.NoEventMask)
        self._display.sync()     # a round trip: the server has the message before we go on

    def tick(self) -> None:
        """Called by the setup thread's loop: until the tray has embedded the icon, check
        (in the loop thread) once a second, REDOCK_TRIES times at most."""
        if self._embedded or self._redocks_left <= 0 or time.monotonic() < self._redock_at:
            return
        self._redocks_left -= 1
        self._redock_at = time.monotonic() + REDOCK_S

        def check() -> None:
            self._embedded = _xorg_redock(self.icon)
        self.call(check)

    def _run_queued(self) -> None:
        import queue

        while True:
            try:
                fn = self._queue.get_nowait()
            except queue.Empty:
                return
            try:
                fn()
            except Exception:
                log.exception("tray icon update failed")

    def close(self) -> None:
        import contextlib

        with contextlib.suppress(Exception):
            self._display.close()


REDOCK_S = 1.0        # xorg: how long the icon may wait to be embedded before asking again
REDOCK_TRIES = 10


def _xorg_redock(icon: Any) -> bool:
    """In pystray's xorg loop thread (through the pump): True once the tray has embedded the
    icon. A system tray that has just started (at log-in, say) can own the tray selection
    before it handles dock requests, and pystray asks only once; each icon update asks again."""
    try:
        embedded = bool(icon._window.query_tree().parent.id != icon._display.screen().root.id)
    except Exception as e:      # the window or the display went away
        log.debug("tray: cannot check the icon's embedding: %s", e)
        return True
    if not embedded:
        log.info("the system tray has not taken the icon yet; asking again")
        icon.icon = icon.icon
    return embedded


def _updater(icon: Any) -> _Direct | _XorgPump:
    return _XorgPump(icon) if _backend(icon) == "xorg" else _Direct(icon)


def drive_icon(app: TrayApp, icon: Any, seconds: float | None = None) -> None:
    """pystray's setup thread: show the icon, start the service, then keep the icon, its
    tooltip and its menu in step with the health snapshot until quit (or ``seconds``). Whatever
    goes wrong here is logged, and the service and the icon are stopped: a tray whose setup
    thread died silently could never be quit."""
    from bridge.ui.tray_icons import draw_icon

    deadline = None if seconds is None else time.monotonic() + seconds
    pump: _Direct | _XorgPump = _Direct(icon)
    try:
        pump = _updater(icon)
        pump.call(lambda: setattr(icon, "visible", True))
        app.start_service()
        state, title, structure = None, None, None
        while not app.stopping.is_set():
            pump.tick()
            if app.quit_asked:
                app.quit()
                break
            if deadline is not None and time.monotonic() >= deadline:
                app.quit()
                break
            h = app.current_health()
            if h.state != state:
                image = draw_icon(h.state)
                pump.call(functools.partial(setattr, icon, "icon", image))
                state = h.state
            if h.title()[:TITLE_MAX] != title:
                title = h.title()[:TITLE_MAX]
                pump.call(functools.partial(setattr, icon, "title", title))
            if app.structure() != structure:
                structure = app.structure()
                pump.call(icon.update_menu)
            app.changed.wait(0.5)
            app.changed.clear()
    except Exception:
        log.exception("the tray icon failed; stopping")
        app.service_error = app.service_error or "the tray icon failed (see the log)"
        app.quit()
    finally:
        if not app.join():
            log.error("the service did not stop within %.0f s", STOP_TIMEOUT_S)
        try:
            pump.call(icon.stop)
        except Exception:
            log.exception("stopping the tray icon")
            icon.stop()
        pump.close()


def _release_setup_thread(icon: Any) -> None:
    """pystray's xorg backend runs every icon update in its event loop and makes the caller
    wait for it (a queue). If the loop has ended (an X error, a closed display) while our setup
    thread waits there, that thread would wait for ever and keep the process alive: wake it."""
    setup = getattr(icon, "_setup_thread", None)
    if setup is None or _backend(icon) != "xorg":
        return
    setup.join(2.0)
    if setup.is_alive():
        log.warning("the tray's event loop ended under an icon update; releasing it")
        for _i in range(4):
            icon._queue.put(True)
        setup.join(2.0)


NO_TRAY = N_("no system tray on this desktop (GNOME needs the AppIndicator extension): the "
             "bridge runs without an icon")


def system_tray_present(pystray: Any) -> bool:
    """False when pystray's X11 backend would find nobody to dock with: no owner of the
    ``_NET_SYSTEM_TRAY_S<screen>`` selection (a bare X server, GNOME without the AppIndicator
    extension). pystray would then log "Failed to dock icon" with a traceback and run on with
    no icon. Other backends (Windows, macOS, AppIndicator) always have somewhere to show it."""
    if getattr(pystray.Icon, "__module__", "") != "pystray._xorg":
        return True
    try:
        import Xlib.display

        d = Xlib.display.Display()
    except Exception:
        return True            # pystray's own start gives the clearer message then
    try:
        atom = d.intern_atom(f"_NET_SYSTEM_TRAY_S{d.get_default_screen()}")
        return bool(d.get_selection_owner(atom))
    finally:
        d.close()


def _run_headless(app: TrayApp, seconds: float | None) -> int:
    """The tray's service with no icon: one line says so and where the dashboard is; it runs
    until SIGINT/SIGTERM, the dashboard's Quit or ``seconds``."""
    import contextlib
    import signal

    dash = app.session.dashboard
    where = (f"; the dashboard is at {dash.url}" if dash is not None else
             "; turn the dashboard on ([dashboard] enabled = true) to control it")
    log.warning("%s", NO_TRAY + where + " (Ctrl-C quits)", extra={"file_only": True})
    if dash is not None:
        line = _("{no_tray}; the dashboard is at {url} (Ctrl-C quits)").format(
            no_tray=_(NO_TRAY), url=dash.url)
    else:
        line = _("{no_tray}; turn the dashboard on ([dashboard] enabled = true) to control it "
                 "(Ctrl-C quits)").format(no_tray=_(NO_TRAY))
    if sys.stderr is not None:
        print(f"slipper-bridge: {line}", file=sys.stderr)
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError, OSError):
            previous[sig] = signal.signal(sig, lambda *_args: app.ask_quit())
    try:
        app.start_service()
        deadline = None if seconds is None else time.monotonic() + seconds
        while not (app.stopping.is_set() or app.quit_asked) and app.join(0.0) is False:
            if deadline is not None and time.monotonic() >= deadline:
                app.quit()
                break
            app.stopping.wait(0.2)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        app.quit()
        if app.started and not app.join():
            app.service_error = app.service_error or "the service did not stop"
        if not app.started:
            app.session.close()
    return 1 if app.service_error else 0


def run_tray(app: TrayApp, seconds: float | None = None) -> int:
    """Run until Quit, SIGINT/SIGTERM or ``seconds``. Must be called from the main thread
    (macOS). The session is closed whatever happens."""
    from bridge.ui.signals import stop_on_signals

    try:
        pystray = import_pystray()
        if not system_tray_present(pystray):
            return _run_headless(app, seconds)
        icon = app.icon = create_icon(pystray, app)
        # every stop signal (SIGINT, SIGTERM, SIGHUP; on Windows Ctrl-Break and the console's
        # close) quits the tray as its menu's Quit does
        with stop_on_signals(app.ask_quit):
            icon.run(setup=lambda i: drive_icon(app, i, seconds))
        _release_setup_thread(icon)
    finally:
        app.quit()
        if app.started:
            if not app.join():
                app.service_error = app.service_error or "the service did not stop"
        else:                  # the icon never came up: release the port, the sockets
            app.session.close()
    return 1 if app.service_error else 0

"""``run_tray``: a ``TrayApp`` behind a pystray icon (the ``tray`` extra: pystray + Pillow), its
menu, the setup thread that keeps icon, tooltip and menu in step with the health, and the
headless run on a desktop without a system tray."""

from __future__ import annotations

import functools
import logging
import sys
import time
from collections.abc import Callable
from typing import Any

from bridge.core.errors import ConfigError
from bridge.core.i18n import N_, _
from bridge.ui.tray.app import APP_NAME, SEPARATOR, STOP_TIMEOUT_S, TITLE_MAX, TrayApp
from bridge.ui.tray.platforms import (
    Direct,
    XorgPump,
    latin1,
    release_setup_thread,
    system_tray_present,
    updater,
    win32_fresh_menu,
    xorg_clicks,
    xorg_titles,
)

log = logging.getLogger("bridge.ui.tray")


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
    win32_fresh_menu)."""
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
                        title=latin1(title) if xorg else title,
                        menu=pystray_menu(pystray, app))
    xorg_titles(icon, title)
    xorg_clicks(icon)
    win32_fresh_menu(icon)
    return icon


def drive_icon(app: TrayApp, icon: Any, seconds: float | None = None) -> None:
    """pystray's setup thread: show the icon, start the service, then keep the icon, its
    tooltip and its menu in step with the health snapshot until quit (or ``seconds``). Whatever
    goes wrong here is logged, and the service and the icon are stopped: a tray whose setup
    thread died silently could never be quit."""
    from bridge.ui.tray_icons import draw_icon

    deadline = None if seconds is None else time.monotonic() + seconds
    pump: Direct | XorgPump = Direct(icon)
    try:
        pump = updater(icon)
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


NO_TRAY = N_("no system tray on this desktop (GNOME needs the AppIndicator extension): the "
             "bridge runs without an icon")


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
        release_setup_thread(icon)
    finally:
        app.quit()
        if app.started:
            if not app.join():
                app.service_error = app.service_error or "the service did not stop"
        else:                  # the icon never came up: release the port, the sockets
            app.session.close()
    return 1 if app.service_error else 0

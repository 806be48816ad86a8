"""pystray's backends, each mended where it falls short (win32: a menu rebuilt as it opens;
xorg: UTF-8 titles, clicks, re-docking, updates run in its own event loop), and whether this
desktop has a system tray at all."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

log = logging.getLogger("bridge.ui.tray")


WM_USER = 0x400


WM_NOTIFY = WM_USER + 11      # pystray._util.win32: the tray icon's callback message


WM_RBUTTONUP = 0x0205


def win32_fresh_menu(icon: Any) -> None:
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


def latin1(text: str) -> str:
    return text.encode("latin-1", "replace").decode("latin-1")


def xorg_titles(icon: Any, title: str) -> None:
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
        w.set_wm_name(latin1(icon.title))
        d.flush()

    icon._update_title = update_title       # what pystray calls when the title changes
    icon.title = title


def xorg_clicks(icon: Any) -> None:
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


class Direct:
    """Icon updates called straight from the setup thread (win32, darwin, gtk)."""

    def __init__(self, icon: Any) -> None:
        self.icon = icon

    def call(self, fn: Callable[[], None]) -> None:
        fn()

    def tick(self) -> None:
        pass

    def close(self) -> None:
        pass


class XorgPump:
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


def updater(icon: Any) -> Direct | XorgPump:
    return XorgPump(icon) if _backend(icon) == "xorg" else Direct(icon)


def release_setup_thread(icon: Any) -> None:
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

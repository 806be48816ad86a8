"""What the tray does, independent of any toolkit: ``TrayApp`` holds the health snapshot
(taken in the tick thread), the menu as plain entries (``MenuEntry``), and the actions, which
reach the service only through its command queue."""

from __future__ import annotations

import functools
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bridge.core.errors import BridgeError
from bridge.core.i18n import _
from bridge.runtime.health import STATE_ERROR, STATE_NO_DEVICE, Health, assess
from bridge.runtime.service import RECENTER_COUNTDOWN_S
from bridge.runtime.status import Status

if TYPE_CHECKING:
    from bridge.runtime.app import Session

log = logging.getLogger("bridge.ui.tray")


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
                 user_mass_kg: float | None = None, cell_mass_kg: float | None = None,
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
        # what the menu's Calibrate takes, as ``calibrate --mass`` and ``--cell-mass`` do
        self.user_mass_kg, self.cell_mass_kg = user_mass_kg, cell_mass_kg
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
        self.service.calibrate(self.calibration_path, countdown_s=self.countdown_s,
                               user_mass_kg=self.user_mass_kg, cell_mass_kg=self.cell_mass_kg)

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

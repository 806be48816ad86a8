"""The dashboard's HTTP server: the page, its assets, a JSON API and a live event stream.

Plain standard library (``http.server``), bound to 127.0.0.1 only. Every asset is in the
package (no CDN, works offline). The live channel is Server-Sent Events (``/api/stream``): one
JSON snapshot per event, at the feed's rate (60 Hz), which every browser reads with
``EventSource``, reconnecting by itself.

Endpoints:
- ``GET /`` and ``/static/...``: the page, its script and its style;
- ``GET /api/state``: the latest snapshot; ``GET /api/stream``: the live one;
- ``GET``/``POST /api/settings``: the tunable settings, applied live;
  ``POST /api/settings/save``: written to the config file;
- ``POST /api/calibration/start`` (``{"walk": false}`` leaves the walk out; ``"mass_kg"`` and
  ``"cell_mass_kg"`` are ``calibrate --mass`` and ``--cell-mass``), ``.../retry``,
  ``.../cancel``.

Another page in the browser must not drive the bridge: requests must name this host in
``Host`` (no DNS rebinding), and a POST must be JSON from this origin (a cross-site form cannot
send that).
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
import time
from http import HTTPStatus
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bridge.core import i18n
from bridge.core.errors import ConfigError
from bridge.core.i18n import N_, _
from bridge.net.http_limits import LimitedRequestHandler, LocalHTTPServer
from bridge.net.port_owner import bind_failure
from bridge.ui.dashboard.feed import DashboardFeed
from bridge.ui.dashboard.settings import Settings

if TYPE_CHECKING:
    from bridge.config import Config
    from bridge.runtime.service import Service

log = logging.getLogger(__name__)

HOST = "127.0.0.1"
MAX_BODY = 64 * 1024
KEEPALIVE_S = 1.0
WANTED_AFTER_ASK_S = 5.0   # keep snapshots coming this long after a /api/state
FRESH_S = 0.1              # /api/state answers with a snapshot no older than this ...
FRESH_WAIT_S = 0.5         # ... waiting this long for one at most
MAX_STREAMS = 8            # open live streams at once (a few tabs); more get 503
SAME_SITE = ("same-origin", "none")   # Sec-Fetch-Site of the page itself, or typed/bookmarked
ASSETS = {"/": ("index.html", "text/html; charset=utf-8"),
          "/static/dashboard.js": ("dashboard.js", "text/javascript; charset=utf-8"),
          "/static/dashboard.css": ("dashboard.css", "text/css; charset=utf-8")}


class DashboardError(Exception):
    """The dashboard cannot start (its port is taken, ...): one line for the user."""


class Dashboard:
    """Serve the dashboard of ``service`` on 127.0.0.1:``port`` in a thread of its own."""

    def request_language(self, request_path: str, accept_language: str) -> str:
        """The language a page speaks: its own switch (``?lang=``), else the config's
        [ui] language, else the browser's ``Accept-Language``, else English."""
        from urllib.parse import parse_qs, urlsplit

        asked = parse_qs(urlsplit(request_path).query).get("lang", [""])[0]
        if asked in i18n.LANGUAGES:
            return asked
        if self.language_setting != i18n.AUTO:
            return i18n.choose(self.language_setting)
        return i18n.choose(i18n.AUTO, i18n.accept_languages(accept_language))

    def page_language(self, request_path: str, accept_language: str) -> dict[str, Any]:
        """``GET /api/i18n[?lang=xx]``: the page's words in the language it speaks."""
        from bridge.ui.dashboard.page_text import PAGE_MESSAGES

        lang = self.request_language(request_path, accept_language)
        return {"language": lang, "languages": list(i18n.LANGUAGES),
                "messages": i18n.catalogue(lang, PAGE_MESSAGES)}

    def __init__(self, service: Service, cfg: Config, config_path: Path,
                 calibration_path: Path | None, port: int, countdown_s: float = 3.0) -> None:
        self.service = service
        self.feed = DashboardFeed(service)
        self.settings = Settings(service, cfg, config_path)
        self.calibration_path = calibration_path
        self.countdown_s = countdown_s
        self.language_setting = cfg.ui.language
        self.stopping = threading.Event()
        self._lock = threading.Lock()
        self._conns: set[Any] = set()           # every open connection, shut down on close
        self.streams = 0
        self._stream_languages: dict[str, int] = {}   # open streams per language
        self._asked_at = -1e9              # the last /api/state, monotonic
        self._asked_in: dict[str, float] = {}         # ... per language
        self.feed.wanted = self._wanted
        self.feed.languages = self._languages
        self._assets = {path: (_read_asset(name), ctype) for path, (name, ctype) in ASSETS.items()}
        handler = type("Handler", (_Handler,), {"dashboard": self})
        try:
            self.httpd = LocalHTTPServer((HOST, port), handler)
        except OSError as e:
            self.feed.close()
            raise DashboardError(bind_failure(
                HOST, port, "tcp", e,
                _("pass --dashboard-port PORT, or set [dashboard] port or enabled = false"),
                lead=N_("dashboard: cannot listen on {where}"))) from None
        self.httpd.daemon_threads = False      # server_close() waits for every handler
        self.port = self.httpd.server_address[1]
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="dashboard",
                                        kwargs={"poll_interval": 0.2}, daemon=True)

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/"

    def start(self) -> Dashboard:
        self._thread.start()
        log.info("dashboard on %s", self.url)
        return self

    def close(self) -> None:
        import socket

        self.stopping.set()
        self.feed.close()            # wakes every stream, which then ends
        self.httpd.shutdown()
        with self._lock:
            conns = list(self._conns)
        for c in conns:              # an idle or trickling client must not hold the exit
            with contextlib.suppress(OSError):
                c.shutdown(socket.SHUT_RDWR)
        self.httpd.server_close()    # joins the handlers, which all end now
        self._thread.join(timeout=5)

    def _wanted(self) -> bool:
        """Snapshots are built while a page streams, or shortly after a /api/state."""
        return self.streams > 0 or time.monotonic() - self._asked_at < WANTED_AFTER_ASK_S

    def _languages(self) -> list[str]:
        """The languages of the open streams and of the recent /api/state, else the user's."""
        now = time.monotonic()
        with self._lock:
            out = {lang for lang, n in self._stream_languages.items() if n > 0}
            out |= {lang for lang, t in self._asked_in.items() if now - t < WANTED_AFTER_ASK_S}
        return sorted(out) or [i18n.language()]

    def state(self, lang: str | None = None) -> bytes:
        self._asked_at = time.monotonic()
        if lang is not None:
            with self._lock:
                self._asked_in[lang] = self._asked_at
        return self.feed.fresh(FRESH_S, FRESH_WAIT_S, lang)

    def _track(self, conn: object, add: bool) -> None:
        with self._lock:
            if add:
                self._conns.add(conn)
            else:
                self._conns.discard(conn)

    def _stream_slot(self, take: bool, lang: str) -> bool:
        with self._lock:
            if take:
                if self.streams >= MAX_STREAMS:
                    return False
                self.streams += 1
                self._stream_languages[lang] = self._stream_languages.get(lang, 0) + 1
            else:
                self.streams -= 1
                self._stream_languages[lang] -= 1
            return True

    # -- actions ----------------------------------------------------------------------------------
    def start_calibration(self, walk: bool, mass_kg: float | None = None,
                          cell_mass_kg: float | None = None) -> None:
        """The wizard's Start: the masses as ``calibrate --mass`` and ``--cell-mass`` take
        them; one it cannot use is a ConfigError naming the page's field."""
        self.service.calibrate(self.calibration_path, countdown_s=self.countdown_s, walk=walk,
                               user_mass_kg=mass_kg, cell_mass_kg=cell_mass_kg,
                               names=(_("your body mass"), _("the reference mass")))


def _mass(options: dict[str, Any], key: str) -> float | None:
    """A mass of the calibration's options: a number of kg, or absent or null for none."""
    v = options.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"{key}: expected a number of kg, or null")
    return float(v)


def _read_asset(name: str) -> bytes:
    return resources.files("bridge.ui.dashboard").joinpath("static", name).read_bytes()


class _Handler(LimitedRequestHandler):
    """Request line and headers are limited (bridge/net/http_limits.py), a body to MAX_BODY."""

    dashboard: Dashboard
    server_version = "slipper-bridge-dashboard"
    timeout = 3.0

    def setup(self) -> None:
        super().setup()
        self.dashboard._track(self.connection, True)

    def finish(self) -> None:
        try:
            super().finish()
        except OSError:
            pass
        finally:
            self.dashboard._track(self.connection, False)

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("dashboard %s - %s", self.address_string(), format % args)

    # -- checks -----------------------------------------------------------------------------------
    def _own_names(self) -> set[str]:
        port = self.dashboard.port
        return {f"127.0.0.1:{port}", f"localhost:{port}"}

    def _host_ok(self) -> bool:
        if self.headers.get("Host", "") not in self._own_names():
            self._error(HTTPStatus.FORBIDDEN, "the dashboard answers only to 127.0.0.1")
            return False
        site = self.headers.get("Sec-Fetch-Site")
        if site is not None and site not in SAME_SITE and self.path.startswith("/api/"):
            # another web site's script or tag: it may not read or drive the bridge
            self._error(HTTPStatus.FORBIDDEN, "requests from other sites are not accepted")
            return False
        return True

    def _post_ok(self) -> bool:
        origin = self.headers.get("Origin")
        if origin is not None and origin.removeprefix("http://") not in self._own_names():
            self._error(HTTPStatus.FORBIDDEN, f"requests from {origin} are not accepted")
            return False
        ctype = self.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if ctype != "application/json":
            self._error(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "send JSON (application/json)")
            return False
        return True

    # -- replies ----------------------------------------------------------------------------------
    def _send(self, status: int, body: bytes, ctype: str, extra: dict[str, str] | None = None
              ) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, obj: Any, status: int = HTTPStatus.OK) -> None:
        self._send(status, json.dumps(obj).encode(), "application/json")

    def _error(self, status: int, message: str) -> None:
        self._json({"error": message}, status)

    # -- GET --------------------------------------------------------------------------------------
    def do_GET(self) -> None:
        if not self._host_ok():
            return
        path = self.path.split("?", 1)[0]
        d = self.dashboard
        if path in d._assets:
            body, ctype = d._assets[path]
            csp = {"Content-Security-Policy": "default-src 'self'; img-src 'self' data:"}
            self._send(HTTPStatus.OK, body, ctype, csp if path == "/" else None)
        elif path == "/api/state":
            self._send(HTTPStatus.OK, d.state(self._language()), "application/json")
        elif path == "/api/stream":
            lang = self._language()
            if not d._stream_slot(True, lang):
                self._error(HTTPStatus.SERVICE_UNAVAILABLE,
                            f"{MAX_STREAMS} live streams are open already; close a tab")
                return
            try:
                self._stream(lang)
            finally:
                d._stream_slot(False, lang)
        elif path == "/api/settings":
            self._json(d.settings.current())
        elif path == "/api/i18n":
            self._json(d.page_language(self.path, self.headers.get("Accept-Language", "")))
        elif path == "/favicon.ico":
            self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon")
        else:
            self._error(HTTPStatus.NOT_FOUND, f"{path}: no such page")

    def _language(self) -> str:
        return self.dashboard.request_language(self.path,
                                               self.headers.get("Accept-Language", ""))

    def _stream(self, lang: str) -> None:
        d = self.dashboard
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        seq = d.feed.latest(lang)[0]  # from the next snapshot on (one comes within 17 ms)
        try:
            self.wfile.write(b"retry: 1000\n\n")
            # the feed publishes at most 60 times a second: each event goes out at once
            while not d.stopping.is_set():
                new, data = d.feed.wait_newer(seq, KEEPALIVE_S, lang)
                if d.stopping.is_set():
                    break
                if new == seq:
                    self.wfile.write(b": keepalive\n\n")
                else:
                    self.wfile.write(b"data: " + data + b"\n\n")
                    seq = new
                self.wfile.flush()
        except OSError:     # the page went away (ConnectionAborted on Windows, reset, ...)
            return

    # -- POST -------------------------------------------------------------------------------------
    def do_POST(self) -> None:
        if not (self._host_ok() and self._post_ok()):
            return
        if self.headers.get("Transfer-Encoding"):
            # a chunked body is not read here: it was answered 200 as {} (issue 32)
            self.close_connection = True
            self._error(HTTPStatus.LENGTH_REQUIRED, "send the body with a Content-Length")
            return
        try:
            length = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            length = -1
        if not 0 <= length <= MAX_BODY:
            self._error(HTTPStatus.BAD_REQUEST, "a body of 0-64 KiB is expected")
            return
        try:
            raw = self.rfile.read(length) if length else b"{}"
            if len(raw) != length and length:
                raise ValueError(f"the body ended after {len(raw)} of {length} bytes")
            body = json.loads(raw or b"{}")
        except RecursionError:
            self._error(HTTPStatus.BAD_REQUEST, "not valid JSON (nested too deeply)")
            return
        except OSError:             # the client stopped sending (timeout) or went away
            return
        except ValueError as e:     # JSONDecodeError and UnicodeDecodeError are ValueErrors
            self._error(HTTPStatus.BAD_REQUEST, f"not valid JSON ({e})")
            return
        d = self.dashboard
        path = self.path.split("?", 1)[0]
        # a refused setting is said in the page's language
        with i18n.speaking(self._language()):
            self._act(d, path, body)

    def _act(self, d: Dashboard, path: str, body: Any) -> None:
        try:
            if path == "/api/settings":
                self._json(d.settings.apply(body))
            elif path == "/api/settings/save":
                self._json(d.settings.save())
            elif path == "/api/calibration/start":
                options = body if isinstance(body, dict) else {}
                walk = options.get("walk", True)
                if not isinstance(walk, bool):
                    raise ValueError("walk: expected true or false")
                d.start_calibration(walk, _mass(options, "mass_kg"),
                                    _mass(options, "cell_mass_kg"))
                self._json({"ok": True})
            elif path == "/api/calibration/retry":
                d.service.retry_calibration()
                self._json({"ok": True})
            elif path == "/api/calibration/cancel":
                d.service.cancel_calibration()
                self._json({"ok": True})
            else:
                self._error(HTTPStatus.NOT_FOUND, f"{path}: no such action")
        except (ConfigError, ValueError) as e:
            self._error(HTTPStatus.BAD_REQUEST, str(e))
        except OSError as e:          # the config file could not be written
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"could not save: {e}")

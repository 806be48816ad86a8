"""Our small HTTP servers (the OSCQuery tree, the dashboard): their limits and how they bind.

The standard library already refuses a request line over 64 KiB and more than 100 header lines
of 64 KiB each. What we serve needs far less: a short path, a browser's usual headers (cookies
for 127.0.0.1 included, which every local web app shares). A silent client is cut off after
REQUEST_TIMEOUT_S, and at most MAX_CONNECTIONS are served at once. The timeout is per read,
so a client that trickles a byte every few seconds would hold its thread as long as it liked:
a watchdog (one thread per server) shuts down a connection whose request line and headers are
not in within REQUEST_DEADLINE_S of its start. Request bodies are each server's business (the
dashboard's MAX_BODY; the OSCQuery server reads none).

On Windows the standard library's SO_REUSEADDR would let our server bind a port another program
listens on (and the reverse): there it binds with SO_EXCLUSIVEADDRUSE instead, so a taken port
fails at start like everywhere else.

Binding does not ask DNS: ``http.server.HTTPServer.server_bind`` sets ``server_name`` from
``socket.getfqdn`` of the bound address, a reverse lookup that waits out the resolver's timeouts
on a network whose DNS does not answer (9-13 s before anything was sent or announced, issue 31).
Nothing here uses ``server_name`` (it is for CGI), so it is the address as bound.
"""

from __future__ import annotations

import contextlib
import socket
import socketserver
import sys
import threading
import time
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

MAX_REQUEST_LINE = 8 * 1024
MAX_HEADER_BYTES = 64 * 1024
REQUEST_TIMEOUT_S = 3.0
REQUEST_DEADLINE_S = 10.0   # for a request line and its headers, however slowly they come
WATCH_PERIOD_S = 0.25
BACKLOG = 64                # connections the kernel queues (socketserver's default is 5)
MAX_CONNECTIONS = 32        # at once; more are closed at once (each holds a thread)


class LimitedRequestHandler(BaseHTTPRequestHandler):
    timeout = REQUEST_TIMEOUT_S
    raw_requestline: bytes      # set by handle_one_request before parse_request

    def handle_one_request(self) -> None:
        watch = getattr(self.server, "watch", None)
        if watch is not None:
            watch(self.connection)
        try:
            super().handle_one_request()
        finally:
            self._headers_in()

    def _headers_in(self) -> None:
        unwatch = getattr(self.server, "unwatch", None)
        if unwatch is not None:
            unwatch(self.connection)

    def parse_request(self) -> bool:
        ok = super().parse_request()     # reads the headers
        self._headers_in()               # they are in: no deadline now (a stream may last)
        if not ok:
            return False
        if len(self.raw_requestline) > MAX_REQUEST_LINE:
            self.close_connection = True
            self.send_error(HTTPStatus.REQUEST_URI_TOO_LONG,
                            f"the request line is over {MAX_REQUEST_LINE} bytes")
            return False
        size = sum(len(k) + len(v) + 4 for k, v in self.headers.items())
        if size > MAX_HEADER_BYTES:
            self.close_connection = True
            self.send_error(HTTPStatus.REQUEST_HEADER_FIELDS_TOO_LARGE,
                            f"the headers are over {MAX_HEADER_BYTES} bytes")
            return False
        return True


class LocalHTTPServer(ThreadingHTTPServer):
    """ThreadingHTTPServer that owns its port on Windows too (see the module's docstring),
    with a backlog for a burst of clients (issue 32: 1 s stalls with 200 at socketserver's 5)
    and at most MAX_CONNECTIONS served at once."""

    allow_reuse_address = sys.platform != "win32"
    request_queue_size = BACKLOG

    request_deadline_s = REQUEST_DEADLINE_S

    def __init__(self, *args: Any, **kw: Any) -> None:
        self._active = 0
        self._active_lock = threading.Lock()
        self.refused_busy = 0
        self.cut_slow = 0           # connections the watchdog shut down
        self._deadlines: dict[socket.socket, float] = {}
        self._watch_stop = threading.Event()
        self._watchdog: threading.Thread | None = None
        super().__init__(*args, **kw)

    # -- the watchdog: a deadline for each request's line and headers ---------------------------
    def watch(self, conn: socket.socket) -> None:
        with self._active_lock:
            self._deadlines[conn] = time.monotonic() + self.request_deadline_s
            if self._watchdog is None and not self._watch_stop.is_set():
                self._watchdog = threading.Thread(target=self._watch, name="http-watchdog",
                                                  daemon=True)
                self._watchdog.start()

    def unwatch(self, conn: socket.socket) -> None:
        with self._active_lock:
            self._deadlines.pop(conn, None)

    def _watch(self) -> None:
        while not self._watch_stop.wait(WATCH_PERIOD_S):
            now = time.monotonic()
            with self._active_lock:
                late = [c for c, t in self._deadlines.items() if now >= t]
                for c in late:
                    del self._deadlines[c]
            for c in late:
                self.cut_slow += 1
                with contextlib.suppress(OSError):
                    c.shutdown(socket.SHUT_RDWR)

    def server_close(self) -> None:
        self._watch_stop.set()
        if self._watchdog is not None:
            self._watchdog.join(timeout=2.0)
        super().server_close()

    def process_request(self, request: Any, client_address: Any) -> None:
        with self._active_lock:
            busy = self._active >= MAX_CONNECTIONS
            if not busy:
                self._active += 1
        if busy:
            self.refused_busy += 1
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:       # no thread started (out of threads): its slot is free
            with self._active_lock:
                self._active -= 1
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            with self._active_lock:
                self._active -= 1

    def server_bind(self) -> None:
        exclusive = getattr(socket, "SO_EXCLUSIVEADDRUSE", None)     # Windows only
        if exclusive is not None:
            with contextlib.suppress(OSError):
                self.socket.setsockopt(socket.SOL_SOCKET, exclusive, 1)
        # HTTPServer.server_bind without its socket.getfqdn (the module's docstring)
        socketserver.TCPServer.server_bind(self)
        host, port = self.server_address[:2]
        self.server_name, self.server_port = str(host), int(port)

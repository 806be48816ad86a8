"""Our small HTTP servers (the OSCQuery tree, the dashboard): their limits and how they bind.

The standard library already refuses a request line over 64 KiB and more than 100 header lines
of 64 KiB each. What we serve needs far less: a short path, a browser's usual headers (cookies
for 127.0.0.1 included, which every local web app shares). A silent client is cut off after
REQUEST_TIMEOUT_S, and at most MAX_CONNECTIONS are served at once. (A client that trickles a
byte every few seconds still holds its thread as long as it likes: the timeout is per read;
bounding the whole request needs a watchdog on the connections, not written yet.) Request
bodies are each server's business (the dashboard's MAX_BODY; the OSCQuery server reads none).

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
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

MAX_REQUEST_LINE = 8 * 1024
MAX_HEADER_BYTES = 64 * 1024
REQUEST_TIMEOUT_S = 3.0
BACKLOG = 64                # connections the kernel queues (socketserver's default is 5)
MAX_CONNECTIONS = 32        # at once; more are closed at once (each holds a thread)


class LimitedRequestHandler(BaseHTTPRequestHandler):
    timeout = REQUEST_TIMEOUT_S
    raw_requestline: bytes      # set by handle_one_request before parse_request

    def parse_request(self) -> bool:
        if not super().parse_request():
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

    def __init__(self, *args: Any, **kw: Any) -> None:
        self._active = 0
        self._active_lock = threading.Lock()
        self.refused_busy = 0
        super().__init__(*args, **kw)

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

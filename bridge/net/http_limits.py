"""Our small HTTP servers (the OSCQuery tree, the dashboard): their limits and how they bind.

The standard library already refuses a request line over 64 KiB and more than 100 header lines
of 64 KiB each. What we serve needs far less: a short path, a browser's usual headers (cookies
for 127.0.0.1 included, which every local web app shares). A slow or silent client is cut off
after REQUEST_TIMEOUT_S, so it cannot hold a thread. Request bodies are each server's business
(the dashboard's MAX_BODY; the OSCQuery server reads none).

On Windows the standard library's SO_REUSEADDR would let our server bind a port another program
listens on (and the reverse): there it binds with SO_EXCLUSIVEADDRUSE instead, so a taken port
fails at start like everywhere else.
"""

from __future__ import annotations

import contextlib
import socket
import sys
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

MAX_REQUEST_LINE = 8 * 1024
MAX_HEADER_BYTES = 64 * 1024
REQUEST_TIMEOUT_S = 3.0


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
    """ThreadingHTTPServer that owns its port on Windows too (see the module's docstring)."""

    allow_reuse_address = sys.platform != "win32"

    def server_bind(self) -> None:
        exclusive = getattr(socket, "SO_EXCLUSIVEADDRUSE", None)     # Windows only
        if exclusive is not None:
            with contextlib.suppress(OSError):
                self.socket.setsockopt(socket.SOL_SOCKET, exclusive, 1)
        super().server_bind()

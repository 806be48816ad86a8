"""A UDP socket with a thread that hands every datagram to a callback (our OSC receive port,
the mock VRChat). The callback runs in that thread; it must hand work to the tick through a
queue, never act on the service itself.

A datagram larger than ``max_datagram`` is counted and dropped before the callback sees it, so
is one from a sender ``allow`` refuses (a port on a local-network address that only this
machine may use), and a callback that raises is counted and logged: no datagram can stop the
thread.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import socket
import threading
import time
from collections.abc import Callable

from bridge.core.logs import THROTTLE_S, Every

log = logging.getLogger(__name__)

MAX_DATAGRAM = 65535
LOG_EVERY_S = THROTTLE_S   # a repeated drop is logged at most this often, with the count
WSAEMSGSIZE = 10040        # Windows: the datagram was larger than the buffer (and is lost)


class UdpListener:
    def __init__(self, host: str, port: int, handler: Callable[[bytes, float], None],
                 name: str, recv_buffer: int | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 max_datagram: int = MAX_DATAGRAM,
                 allow: Callable[[str], bool] | None = None) -> None:
        """Bind now (so a taken port fails at start-up); ``start()`` begins receiving.
        Raises OSError from bind unchanged: the caller words the message. ``allow(sender
        address)``: False drops the datagram unread (counted in ``refused``)."""
        self._handler = handler
        self._allow = allow
        self.refused = 0            # datagrams from a sender ``allow`` refused
        self._clock = clock
        self.name = name
        self.max_datagram = max_datagram
        self.oversized = 0          # datagrams above max_datagram, dropped unread
        self.handler_errors = 0     # datagrams whose handler raised
        self._log = Every(LOG_EVERY_S)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if recv_buffer:
            with contextlib.suppress(OSError):
                self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, recv_buffer)
        exclusive = getattr(socket, "SO_EXCLUSIVEADDRUSE", None)    # Windows only
        if exclusive is not None:
            # without it, another app binding with SO_REUSEADDR would share (steal) our port
            with contextlib.suppress(OSError):
                self._sock.setsockopt(socket.SOL_SOCKET, exclusive, 1)
        try:
            self._sock.bind((host, port))
        except OSError:
            self._sock.close()
            raise
        self._sock.settimeout(0.1)
        self.host, self.port = self._sock.getsockname()[:2]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _loop(self) -> None:
        # one byte more than the limit: a longer datagram arrives cut to limit + 1 (Linux,
        # macOS) or raises WSAEMSGSIZE (Windows), and either way is known to be too long
        bufsize = min(self.max_datagram + 1, MAX_DATAGRAM)
        while not self._stop.is_set():
            try:
                data, sender = self._sock.recvfrom(bufsize)
            except TimeoutError:
                continue
            except OSError as e:
                if self._stop.is_set():
                    return
                if e.errno in (errno.EMSGSIZE, WSAEMSGSIZE):
                    self._oversized()
                continue
            if self._allow is not None and not self._allow(sender[0]):
                self.refused += 1
                self._throttled("refused", "%s on %s:%d: dropped a datagram from %s, which "
                                "is not this machine; %d so far", sender[0], self.refused)
                continue
            if len(data) > self.max_datagram:
                self._oversized()
                continue
            try:
                self._handler(data, self._clock())
            except Exception as e:      # a bug in a handler must not end the receiving
                self.handler_errors += 1
                self._throttled("error", "%s on %s:%d: a datagram's handler failed (%s: %s); "
                                "%d so far", type(e).__name__, e, self.handler_errors)

    def _oversized(self) -> None:
        self.oversized += 1
        self._throttled("oversized", "%s on %s:%d: dropped a datagram longer than %d bytes; "
                        "%d so far", self.max_datagram, self.oversized)

    def _throttled(self, kind: str, fmt: str, *args: object) -> None:
        """Log the first of a kind of drop at once, then at most every LOG_EVERY_S."""
        if self._log.due(kind, self._clock()):
            log.warning(fmt, self.name, self.host, self.port, *args)

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        with contextlib.suppress(OSError):
            self._sock.close()

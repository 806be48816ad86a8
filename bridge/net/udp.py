"""A non-blocking, connected UDP sender.

Connecting the socket makes the kernel report "port unreachable" (ICMP) on Linux as an error on
the next send, so a receiver that is down is visible (counted) instead of silent. The socket is
non-blocking: a full send buffer drops the datagram (counted by the caller) rather than stall
the tick.
"""

from __future__ import annotations

import contextlib
import socket
import time
from typing import Any

from bridge.core.errors import ConfigError
from bridge.core.i18n import _


def resolve_udp(host: str, port: int) -> tuple[int, tuple[Any, ...]]:
    """(family, sockaddr) for host:port; ConfigError with one clear line if it cannot be."""
    if not 0 < port < 65536:
        raise ConfigError(_("{port} is not a UDP port (1-65535)").format(port=port))
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
    except socket.gaierror as e:
        raise ConfigError(_("cannot resolve host {host}: {reason}").format(
            host=repr(host), reason=e.strerror)) from None
    family, addr = infos[0][0], infos[0][4]
    return family, addr


def parse_host_port(text: str, default_port: int | None = None, *,
                    allow_any: bool = False) -> tuple[str, int]:
    """'HOST:PORT', '[v6]:PORT', 'HOST' (with a default port) or ':PORT' (localhost);
    ``allow_any``: port 0 (any free port, for a port we listen on) is one too."""
    t = text.strip()
    if t.startswith("["):
        host, _sep, rest = t[1:].partition("]")
        port_s = rest[1:] if rest.startswith(":") else ""
    elif t.count(":") == 1:
        host, port_s = t.split(":")
    else:
        host, port_s = t, ""
    host = host or "127.0.0.1"
    if not port_s:
        if default_port is None:
            raise ConfigError(f"{text!r}: " + _("expected HOST:PORT"))
        return host, default_port
    try:
        port = int(port_s)
    except ValueError:
        raise ConfigError(f"{text!r}: " + _("{port} is not a port number").format(
            port=repr(port_s))) from None
    if not (0 if allow_any else 1) <= port < 65536:
        raise ConfigError(f"{text!r}: " + (_("{port} is not a port (0-65535)") if allow_any else
                                          _("{port} is not a port (1-65535)")).format(port=port))
    return host, port


PROBE_EVERY_S = 0.1      # how often a send asks whether an earlier datagram was refused


class UdpSender:
    def __init__(self, host: str, port: int) -> None:
        self.host, self.port = host, port
        self._sock: socket.socket | None = None
        self._probe_at = 0.0
        self.sent = 0            # datagrams the kernel took
        self._open()

    def _open(self) -> None:
        family, addr = resolve_udp(self.host, self.port)
        sock = socket.socket(family, socket.SOCK_DGRAM)
        sock.setblocking(False)
        sock.connect(addr)
        self._sock = sock

    def retarget(self, host: str, port: int) -> None:
        if (host, port) == (self.host, self.port):
            return
        old = self._sock
        self.host, self.port = host, port
        self._open()
        self._probe_at = 0.0
        if old is not None:
            old.close()

    def clear_error(self) -> None:
        """Read and drop a pending socket error (an ICMP port-unreachable from an earlier send),
        so the next send is not refused for it."""
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)

    def send_repeated(self, data: bytes, repeats: int) -> None:
        """Send ``data`` ``repeats`` times, for messages that must arrive (UDP may lose one).

        A pending error from an earlier send is cleared first, and one failed send does not stop
        the others; the last error is raised only if none went out."""
        self.clear_error()
        error: OSError | None = None
        sent = 0
        for _k in range(repeats):
            try:
                self.send(data)
                sent += 1
            except OSError as e:
                error = e
        if not sent and error is not None:
            raise error

    def check_refused(self, now: float | None = None) -> None:
        """Raise ConnectionRefusedError if an earlier datagram was refused (ICMP port
        unreachable). Linux reports that to the next send as well; Windows only to a recv
        (WSAECONNRESET), so a non-blocking recv asks, the same on both. From ``send`` it asks
        at most every PROBE_EVERY_S (a syscall and an exception per send were 4 % of the
        bridge's CPU with three sinks at 100 frames/s)."""
        if self._sock is None:
            return
        if now is not None:
            if now < self._probe_at:
                return
            self._probe_at = now + PROBE_EVERY_S
        try:
            self._sock.recv(1)      # nothing is sent to this socket; a stray datagram is dropped
        except (BlockingIOError, InterruptedError):
            return
        except ConnectionError as e:     # refused (Linux, macOS) or reset (Windows)
            raise ConnectionRefusedError(e.errno, f"nobody listens at {self}") from None
        except OSError:
            return

    def send(self, data: bytes) -> None:
        """Send one datagram; raises OSError (refused, unreachable, buffer full)."""
        if self._sock is None:
            raise OSError("sender is closed")
        self.check_refused(time.monotonic())
        self._sock.send(data)
        self.sent += 1

    def close(self) -> None:
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.close()
            self._sock = None

    def __str__(self) -> str:
        return f"{self.host}:{self.port}"
